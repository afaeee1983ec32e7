"""MAV_CMD_INJECT_FAILURE over the real ground link of a hil run: signed accepted, unsigned refused.

A ground station (pymavlink over UDP on 127.0.0.1) sends, once the run ticks, one
unsigned and one signed `MAV_CMD_INJECT_FAILURE` (magnetometer, FAILURE_TYPE_STUCK) to
the bench's endpoint (bench.run.inject: the flight software's ground port + 5). References: MAVLink
common.xml (MAV_CMD_INJECT_FAILURE = 420), the design's security rule (fault
injection MAVLink 2 signed with the run's key), the fault plan's records (a row of
faults.parquet per fault armed) and FDIR's frozen-data check (the stuck field, the
spacecraft tumbling, isolated within 2 s).
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pandas as pd

from bench.run.inject import INJECT_COMPONENT_ID, INJECT_PORT_OFFSET, MAV_CMD_INJECT_FAILURE
from bench.scenario.faults import px4_enum_values
from bench.testing import run_bench
from firmware_sim import nvm
from protocols.mavlink import cubesat as D
from protocols.mavlink_link import load_signing_key, signing_timestamp

INSTANCE = 60 + os.getpid() % 30      # pinned, so the test knows the ports; unlikely taken by another run


def _send(port: int, key: bytes | None, system_id: int) -> None:
    import socket
    v = px4_enum_values()
    tx = D.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        tx.signing.secret_key, tx.signing.sign_outgoing = key, True
        tx.signing.timestamp, tx.signing.link_id = signing_timestamp(), 1
    msg = tx.command_long_encode(system_id, INJECT_COMPONENT_ID, MAV_CMD_INJECT_FAILURE, 0,
                                 float(v["FAILURE_UNIT_SENSOR_MAG"]), float(v["FAILURE_TYPE_STUCK"]), 0, 0, 0, 0, 0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(bytes(msg.pack(tx)), ("127.0.0.1", port))


def test_injection_signed_accepted_unsigned_refused(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    port = 14550 + 10 * INSTANCE + INJECT_PORT_OFFSET
    sent: dict = {}
    stop = threading.Event()

    def ground():
        while not stop.is_set():
            if (out / nvm.STATE_FILE).exists():   # the run ticks (the state is written from the first second)
                key = load_signing_key(out / "signing_passphrase.txt", passphrase=True)
                _send(port, None, 1 + INSTANCE)
                _send(port, key, 1 + INSTANCE)
                sent["at"] = time.monotonic()
                return
            time.sleep(0.05)
    t = threading.Thread(target=ground, daemon=True)
    t.start()
    try:
        run = run_bench("scenarios/quickstart.toml", out, **{"run.mode": "hil", "run.duration_s": 60.0,
                                                             "fsw.mavlink_instance": INSTANCE})
    finally:
        stop.set()
        t.join(timeout=5.0)
    assert "at" in sent
    s = run.summary
    assert s["end_reason"] == "completed"
    assert s["mavlink"]["inject_url"] == f"udpin:127.0.0.1:{port}"
    inj = s["injection"]
    assert inj["accepted"] == 1 and inj["mavlink"]["cmd_unsigned"] == 1 and inj["mavlink"]["refused"] == 1
    rows = pd.read_parquet(out / "faults.parquet")
    assert list(rows["unit"]) == ["mag"] and list(rows["type"]) == ["stuck"]
    t0 = float(rows["t_start_s"].iloc[0])
    assert 0.0 <= t0 < 60.0 and round(t0 * 10) % 10 == 0   # armed at a whole second (polled every 10 ticks)
    fsw = run.fsw
    hit = fsw[(fsw["fdir_isolated_mask"].to_numpy(int) >> 1) & 1 == 1]
    if t0 < 57.0:   # time left to see FDIR's answer
        assert len(hit) and t0 <= hit["t_s"].iloc[0] <= t0 + 2.0
    assert np.isfinite(fsw["q_est_w"].iloc[-1])
