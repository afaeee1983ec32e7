"""A run's records on the mission clock: can.log stamped from the scenario epoch, and
truth.parquet ending at the run's last instant.

References: scenarios/quickstart.toml's [epoch] utc = 2025-03-20T12:00:00Z, which is
Unix time 1 742 472 000 s (days from 1970-01-01 to 2025-03-20: 20 167, x 86 400 s, plus
12 h); python-can's own reader (`can.LogReader`) and converter (`python -m
can.logconvert`, whose ASC export writes the first frame's date in its "Begin
Triggerblock" line); the project DBC read by cantools, whose SYNC frame carries the sim
time t_us in its payload (docs/interface.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import can
import cantools
import pandas as pd
import pytest

from bench.outputs.records import can_log_sim_time_s
from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario
from protocols.can_codec import DBC_PATH

pytestmark = pytest.mark.timeout(300)

EPOCH_UNIX_S = 20167 * 86400 + 12 * 3600   # 2025-03-20T12:00:00Z
DURATION_S = 5.3                            # 53 ticks at 10 Hz: not a multiple of the 2 Hz truth rows


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clock")
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml", ["output.plots=false", "output.can_log=true"])
    summary = run_scenario(scn, RunOptions(out_dir=out, mode="direct", duration_s=DURATION_S, quiet=True,
                                           report=False))
    assert summary["end_reason"] == "completed"
    return out


def test_can_log_stamps_are_epoch_plus_sim_time(run_dir):
    """Every frame's stamp is the epoch + its tick's sim time; each SYNC's payload t_us
    (the sim clock on the wire) matches its stamp to the microsecond."""
    db = cantools.database.load_file(str(DBC_PATH))
    sync_id = db.get_message_by_name("SYNC").frame_id
    msgs = list(can.LogReader(str(run_dir / "can.log")))
    assert msgs[0].timestamp == pytest.approx(EPOCH_UNIX_S, abs=1e-6)
    assert msgs[-1].timestamp == pytest.approx(EPOCH_UNIX_S + DURATION_S - 0.1, abs=1e-6)  # last tick starts at 5.2 s
    syncs = [m for m in msgs if m.arbitration_id == sync_id]
    assert len(syncs) == 53
    for m in syncs:
        t_us = db.decode_message(m.arbitration_id, m.data, decode_choices=False, scaling=False)["t_us"]
        assert round((m.timestamp - EPOCH_UNIX_S) * 1e6) == t_us
    # how far a running run has got, read from outside (the robustness tests use it)
    assert can_log_sim_time_s(run_dir / "can.log") == pytest.approx(5.2, abs=1e-6)


def test_can_log_asc_export_starts_on_the_scenario_date(run_dir, tmp_path):
    """python-can's converter, as a user runs it: the ASC export's trigger block opens on
    the mission's date, not on 1970-01-01."""
    asc = tmp_path / "can.asc"
    res = subprocess.run([sys.executable, "-m", "can.logconvert", str(run_dir / "can.log"), str(asc)],
                         env=dict(os.environ, TZ="UTC"), capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    text = asc.read_text()
    assert "Begin Triggerblock Thu Mar 20 12:00:00.0 2025" in text
    assert "1970" not in text
    n_log = sum(1 for _ in can.LogReader(str(run_dir / "can.log")))
    assert sum(1 for _ in can.LogReader(str(asc))) == n_log


def test_truth_ends_at_the_last_instant(run_dir):
    """53 ticks: rows every 0.5 s (ticks 0, 5, .., 50) and one more at 5.3 s, the state
    after the last step, so that the run's duration read from truth is the run's."""
    truth = pd.read_parquet(run_dir / "truth.parquet")
    summary = json.loads((run_dir / "summary.json").read_text())
    assert truth["tick"].tolist() == list(range(0, 51, 5)) + [53]
    assert truth["t_s"].iloc[-1] == pytest.approx(DURATION_S, abs=1e-9) == summary["sim_time_s"]
    assert summary["metrics"]["duration_days"] == pytest.approx(DURATION_S / 86400.0, rel=1e-12)
    assert truth["t_s"].is_monotonic_increasing and truth["t_s"].is_unique
