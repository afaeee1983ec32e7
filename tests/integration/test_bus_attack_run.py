"""The three bus attacks of issue 13 against a whole hil run, from a third node on the relay.

The bench runs the quick-start in hil on a relay this test started (protocols.can_hub,
`--transport remote:127.0.0.1:PORT`), and a third client on it sends, once the run
ticks: one WHEEL_SPEED_CMD_0 at 600 rad/s for no tick (issue 13: held by the plant for
the rest of the run, wheels at 600 rad/s), 20 SYNCs (with TICK_ENDs) of random ticks
(issue 13: 195 out-of-order rows in fsw.parquet) and a TICK_ACK echoing each of 20 real
SYNCs (issue 13: counted as acknowledged).  Expected: every one counted as a contract
violation at the end that sees it (the plant's in summary.json, the flight software's
in its exit line), the wheel never near 600 rad/s, fsw.parquet in tick order.
"""
import ast
import json
import os
import random
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

from bench.scenario import REPO_ROOT
from protocols.can_codec import CanCodec, fd_unpack
from protocols.transport import RemoteServer, open_bus

pytestmark = [pytest.mark.bus, pytest.mark.timeout(240)]
CODEC = CanCodec()


def test_spoofed_command_syncs_and_acks_are_counted_and_change_nothing(tmp_path):
    server = RemoteServer(start_timeout_s=15, impl="hub")
    server.start()
    proc = None
    attacker = None
    try:
        attacker = open_bus(server.spec)
        cmd = [sys.executable, "-m", "bench", "run", str(REPO_ROOT / "scenarios" / "quickstart.toml"),
               "--duration", "40", "--out", str(tmp_path / "run"), "--quiet", "--set", "output.plots=false",
               "--mode", "hil", "--transport", server.spec]
        proc = subprocess.Popen(cmd, cwd=REPO_ROOT, env=dict(os.environ, PYTHONPATH=str(REPO_ROOT)),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        rng = random.Random(13)
        syncs_seen = acks_sent = spoofed_syncs = 0
        speed_sent = False
        deadline = time.monotonic() + 120
        while acks_sent < 20 or spoofed_syncs < 20 or not speed_sent:
            assert time.monotonic() < deadline and proc.poll() is None, "the run ended before the attacks"
            m = attacker.recv(1.0)
            # the bench packs a tick's plant frames into CAN FD frames on this relay
            syncs = [d for d in map(CODEC.decode, fd_unpack(m) if m is not None else ())
                     if d is not None and d.name == "SYNC"]
            if not syncs:
                continue
            d = syncs[0]
            syncs_seen += 1
            if syncs_seen < 20:          # let the run settle first
                continue
            t_us, tick = d.signals["t_us"], d.signals["tick_mod"]
            if not speed_sent:
                attacker.send(CODEC.encode("WHEEL_SPEED_CMD_0", {"speed_0": 12000, "speed_1": 0, "speed_2": 0,
                                                                 "tick_mod": (tick + 100) % 256, "enable_mask": 7}))
                speed_sent = True
            elif acks_sent < 20:
                attacker.send(CODEC.encode("TICK_ACK", {"t_us": t_us, "fsw_mode": 0, "degraded": 0, "n_cmds": 0}))
                acks_sent += 1
            else:
                k = rng.randrange(65536)
                t = rng.randrange(1 << 40)
                attacker.send(CODEC.encode("SYNC", {"t_us": t, "tick_mod": k}))
                attacker.send(CODEC.encode("TICK_END", {"tick_mod": k, "n_frames": 0, "t_lo_us": t % (1 << 32)}))
                spoofed_syncs += 1
        out, err = proc.communicate(timeout=150)
        assert proc.returncode == 1, err   # a run with violations does not end as a clean one
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
        if attacker is not None:
            attacker.shutdown()
        server.stop()
    run = tmp_path / "run"
    summary = json.loads((run / "summary.json").read_text())
    plant = summary["lockstep"]
    exit_line = (run / "fsw_stderr.log").read_text().splitlines()[-1]
    fsw = ast.literal_eval(exit_line.split("lockstep ", 1)[1].split(", mavlink", 1)[0])
    # the flight software's end reaches the summary too (its fsw_stats.json), and the run
    # ends as contract_violations, saying what it would have ended as
    assert summary["fsw"]["lockstep"] == fsw
    assert summary["end_reason"] == "contract_violations"
    assert summary["end_detail"].startswith("the run would have ended as completed;")
    v = summary["contract_violations"]
    assert v["total"] == plant["contract_violations"] + fsw["contract_violations"]
    assert v["fsw"]["syncs_out_of_order"] == 20 and v["plant"]["acks_unsolicited"] == 20
    # the spoofed SYNCs and TICK_ENDs are on the plant's own ids: the plant sees them too
    assert v["plant"]["own_id_frames"] == 2 * spoofed_syncs
    assert plant["acks_unsolicited"] == acks_sent == 20            # two ACKs for one SYNC, 20 times
    # a spoofed ACK that wins the race closes its tick early: the fsw's commands for it
    # then arrive outside the window; every command sent is delivered or counted
    if plant.get("retries", 0) == 0:   # (a resent answer would add benign duplicates)
        assert plant["commands_received"] + plant["commands_outside_tick"] == fsw["commands_sent"] + 1
    assert plant["contract_violations"] >= 1 + 20
    assert fsw["syncs_out_of_order"] == spoofed_syncs == 20
    assert fsw["own_id_frames"] == 1 + acks_sent                   # the command and the ACKs are the fsw's ids
    truth = pq.read_table(run / "truth.parquet", columns=["wheel_speed_radps_0"]).column(0).to_numpy()
    assert np.max(np.abs(truth)) < 100.0                           # never commanded to 600 rad/s
    ticks = pq.read_table(run / "fsw.parquet", columns=["tick"]).column(0).to_pylist()
    assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)
