"""FDIR's momentum budget and Sun-sensor plausibility in quick-start runs (direct mode): what trips them, and a clean window that does not.

References: firmware_sim.stages.fdir's bounds. A gyro returning garbage (random
counts) breaks the body's momentum budget by orders of magnitude (the clean run's
residual stays below 3e-5 N m s, the floor is MOMENTUM_FLOOR_NMS): isolated within
MOMENTUM_WINDOWS windows plus one window of phase and the log's 0.5 s rows. Three
coarse cells stuck at full scale sum to more light than the Sun and the albedo can
give (> 3 Suns against the bound 1.25 √3 + 0.4): isolated within SUN_SAMPLES samples
(1 s at 10 Hz) plus a log row. A clean 1200 s window (detumble, in and out of
sunlight) isolates nothing and its momentum residual and coarse sums stay well
inside the bounds. Direct mode stands for the three (test_faults_run.py: the same
flight-software outputs in hil, inprocess and direct with a plan).
"""

from __future__ import annotations

import numpy as np
import pytest

from bench.testing import run_bench
from firmware_sim.stages import fdir
from firmware_sim.stages.modes import STALE_BIT

QUICKSTART = "scenarios/quickstart.toml"


def _run(tmp_path, name, duration_s, plan):
    return run_bench(QUICKSTART, tmp_path / name, **{"run.mode": "direct", "run.duration_s": duration_s,
                                                      "faults": plan})


def _first_t(run, bit: int) -> float:
    f = run.fsw
    hit = f[(f["fdir_isolated_mask"].to_numpy(int) >> bit) & 1 == 1]
    return float(hit["t_s"].iloc[0]) if len(hit) else np.inf


def test_clean_window_isolates_nothing(tmp_path):
    run = _run(tmp_path, "clean", 1200.0, [])
    f = run.fsw
    assert (f["fdir_isolated_mask"] == 0).all() and run.summary["fsw"]["counters"]["fdir_isolations"] == 0
    res = f["fdir_momentum_residual_Nms"].to_numpy(float)
    assert np.isfinite(res[10:]).all() and np.nanmax(res) < fdir.MOMENTUM_FLOOR_NMS / 3
    css = f["fdir_css_sum"].to_numpy(float)
    css = css[np.isfinite(css)]
    assert len(css) > 0.5 * len(f)   # sunlit most of the window: the check ran
    assert css.max() < fdir.CSS_SUM_MARGIN * np.sqrt(3.0) + fdir.CSS_ALBEDO_MAX - 0.5


def test_gyro_garbage_isolated_by_the_momentum_budget(tmp_path):
    start = 60.0
    run = _run(tmp_path, "gyro", 100.0, [{"unit": "imu", "type": "garbage", "start_s": start,
                                          "parameters": {"axes": [0, 1, 2]}}])
    t = _first_t(run, STALE_BIT["gyro"])
    assert start < t <= start + (fdir.MOMENTUM_WINDOWS + 1) * fdir.MOMENTUM_WINDOW_S + 0.5, t
    assert not (run.fsw["fdir_isolated_mask"].to_numpy(int) >> STALE_BIT["tach"] & 1).any()
    row = run.fsw[run.fsw["t_s"] >= t].iloc[0]
    assert row["fdir_momentum_residual_Nms"] > 10 * fdir.MOMENTUM_FLOOR_NMS


def test_coarse_cells_stuck_bright_isolated(tmp_path):
    start, end = 30.0, 40.0
    run = _run(tmp_path, "css", 120.0, [{"unit": "css", "type": "stuck_max", "start_s": start, "end_s": end,
                                         "parameters": {"axes": [0, 2, 4]}}])
    t = _first_t(run, STALE_BIT["css"])
    assert start < t <= start + fdir.SUN_SAMPLES * 0.1 + 0.5, t
    row = run.fsw[run.fsw["t_s"] >= t].iloc[0]
    assert row["fdir_css_sum"] > 3.0
    # readmitted READMIT_S after the last suspicious sample (the fault's end)
    f = run.fsw
    back = f[(f["t_s"] > t) & ((f["fdir_isolated_mask"].to_numpy(int) >> STALE_BIT["css"]) & 1 == 0)]
    assert len(back) and back["t_s"].iloc[0] == pytest.approx(end + fdir.READMIT_S, abs=0.6)
