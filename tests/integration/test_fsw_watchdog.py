"""The bench's watchdog: a killed or hung flight software restarted, resuming from its persisted state.

A hil quick-start run with `fsw.watchdog_s` set. A thread of the test waits until the
flight software's non-volatile state (fsw_state.json, firmware_sim.nvm, written once
a second of sim time) has passed 12 s, keeps that state, and kills (SIGKILL) or
stops (SIGSTOP: hung) the flight-software process. References: the watchdog's
contract (bench.run.processes.Watchdog): a dead process is restarted on the first
tick it leaves unacknowledged, a hung one after the period; the restarted one
resumes from the file (firmware_sim.nvm), so its first logged cycle carries the
persisted mode and the attitude and orbit covariances as propagated over at most one
persistence period plus the ticks lost (not the initial ones of a start from
scratch), and its cycle counter goes on from the persisted one.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time

import numpy as np
import pandas as pd
import pytest

from bench.run.processes import children_of
from bench.testing import run_bench
from firmware_sim import nvm

QUICKSTART = "scenarios/quickstart.toml"
KILL_AFTER_S = 12.0
WATCHDOG_S = 4.0


def _fault_thread(out, sig, seen: dict, stop: threading.Event):
    def go():
        state_path = out / nvm.STATE_FILE
        while not stop.is_set():
            try:
                state = json.loads(state_path.read_text())
            except (OSError, ValueError):
                state = None
            if state is not None and state["t_s"] >= KILL_AFTER_S:
                kids = {pid: cmd for pid, cmd in children_of(os.getpid()).items() if "firmware_sim" in cmd}
                for pid in kids:
                    seen["state"] = state
                    os.kill(pid, sig)
                    seen["pid"] = pid
                return
            time.sleep(0.05)
    return threading.Thread(target=go, daemon=True)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "hung"])
def test_flight_software_restarted_and_resumed(tmp_path, sig):
    out = tmp_path / "run"
    out.mkdir()
    seen: dict = {}
    stop = threading.Event()
    t = _fault_thread(out, sig, seen, stop)
    t.start()
    try:
        run = run_bench(QUICKSTART, out, **{"run.mode": "hil", "run.duration_s": 25.0, "fsw.watchdog_s": WATCHDOG_S})
    finally:
        stop.set()
        t.join(timeout=5.0)
        if "pid" in seen:   # a stopped one the watchdog did not reach must not stay behind
            for s in (signal.SIGCONT, signal.SIGKILL):
                try:
                    os.kill(seen["pid"], s)
                except ProcessLookupError:
                    pass
    assert "state" in seen, "the flight software was never faulted"
    s = run.summary
    assert s["end_reason"] == "completed", s.get("end_detail")
    restarts = s["watchdog"]["restarts"]
    assert len(restarts) == 1 and restarts[0]["pid"] != seen["pid"]
    r = restarts[0]
    resumed = json.loads((out / "fsw_state.restart-1.json").read_text())
    assert resumed["t_s"] == r["resumed_from_t_s"] >= seen["state"]["t_s"]
    # restarted within a persistence period (1 s) of the state it resumes from, plus the
    # ticks a hang leaves unacknowledged before the period is over (4 s of 2 s each)
    assert 0.0 <= r["t_s"] - resumed["t_s"] <= 1.0 + 0.3 + 1e-9
    life1 = pd.read_parquet(out / "fsw.restart-1.parquet")
    first = life1.iloc[0]
    assert 0.0 < first["t_s"] - r["t_s"] <= 0.5 + 1e-9   # its first log row (2 Hz)
    assert first["mode_name"] == resumed["mode"]
    # from scratch the attitude filter would start at 0.2 rad per axis (a QUEST
    # initialisation); resumed, it goes on from the persisted covariance
    sd_att = math.sqrt(np.array(resumed["attitude"]["P"]).reshape(6, 6)[0, 0])
    assert sd_att < 0.02 and 0.5 * sd_att < first["att_sigma_rad_x"] < 2.0 * sd_att, (sd_att, first["att_sigma_rad_x"])
    # a start from scratch begins at the receiver's sigma, 12.35 / sqrt(3) = 7.13 m per axis
    p_x = math.sqrt(np.array(resumed["orbit"]["P"]).reshape(6, 6)[0, 0])
    assert first["pos_sigma_m_x"] == pytest.approx(p_x, rel=0.1)
    # the cycle counter goes on from the persisted one: both lives' cycles, less at most
    # the persistence period (10 ticks) and the ticks unanswered
    assert s["fsw"]["counters"]["cycles"] >= s["ticks"] - 10 - 5
    assert (out / "fsw.parquet").exists()   # the first life's log, recovered from its stream
