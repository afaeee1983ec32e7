"""A bench run's mavlink.tlog on the mission clock: `cubesat-bench run` of the quickstart
in hil for 30 s of sim time (a fraction of that in wall time), read back with stock
pymavlink: every message stamped at the scenario epoch + its sim time, so a log viewer
(MAVExplorer, mavgraph) plots the run over its 30 s; every project message decoded.

References: scenarios/quickstart.toml ([epoch] utc = 2025-03-20T12:00:00Z), pymavlink's
tlog format (big-endian uint64 Unix microseconds before each packet; mavlogfile's
``_timestamp``), MAVLink common.xml (ATTITUDE.time_boot_ms, here ms of sim time), issue
16 (a 300 s run graphed over the 8 s of wall time it took).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavutil

from bench.scenario import REPO_ROOT, load_scenario
from protocols.mavlink import cubesat as dialect

pytestmark = [pytest.mark.bus, pytest.mark.timeout(240)]
QUICKSTART = REPO_ROOT / "scenarios" / "quickstart.toml"
DURATION_S = 30.0


def _messages(tlog: Path) -> list:
    log = mavutil.mavlink_connection(str(tlog))
    log.mav = dialect.MAVLink(None)
    log.mav.robust_parsing = True
    log.first_byte = False
    out = []
    while (m := log.recv_match()) is not None:
        out.append(m)
    return out


def test_hil_run_tlog_is_stamped_on_the_mission_clock(tmp_path):
    cmd = [sys.executable, "-m", "bench", "run", str(QUICKSTART), "--duration", str(DURATION_S), "--out", str(tmp_path),
           "--quiet", "--set", "output.plots=false", "--mode", "hil"]
    res = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=200)
    assert res.returncode == 0, res.stderr[-3000:]
    epoch_unix_s = load_scenario(QUICKSTART).epoch.datetime_utc.timestamp()
    assert epoch_unix_s == 1742472000.0          # 2025-03-20T12:00:00Z
    msgs = _messages(tmp_path / "mavlink.tlog")
    stamps = [m._timestamp for m in msgs]
    assert stamps == sorted(stamps)
    # from the epoch to the end of the run's sim time, whatever the wall clock did
    assert stamps[0] >= epoch_unix_s - 1e-3
    assert stamps[-1] - stamps[0] == pytest.approx(DURATION_S, abs=1.5)
    timed = [m for m in msgs if m.get_type() in ("ATTITUDE", "GLOBAL_POSITION_INT") and m.get_srcSystem() != 255]
    assert len(timed) >= 2 * int(DURATION_S) - 4
    for m in timed:   # the epoch passes through a Julian date: ~50 us
        assert m._timestamp - epoch_unix_s == pytest.approx(m.time_boot_ms * 1e-3, abs=1e-3)
    kinds = {m.get_type() for m in msgs}
    assert not any(k.startswith("UNKNOWN") or k == "BAD_DATA" for k in kinds)
    assert {"CUBESAT_ORBIT_STATE", "CUBESAT_WHEELS", "CUBESAT_ENERGY", "GPS_RAW_INT", "CURRENT_MODE"} <= kinds
    # the wall time of the run stays in its summary
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["wall_time_s"] > 0 and summary["sim_time_s"] == pytest.approx(DURATION_S, abs=0.2)
