"""The soak benchmark's measuring code on a 10-minute soak (benchmarks/bench_soak.py, not timed).

References: the soak's definitions (its module docstring): frames the bench's end of
the bus sent and received equal the lines of can.log; every tick acknowledged or
counted lost (the lockstep's timeouts); each planned fault a row of faults.parquet;
two watchdog restarts (the plan's crash and hang); a least-squares slope of a line
(rss_slopes on made-up samples: 2 MB per hour exactly, the warm-up left out).
"""

from __future__ import annotations

import os

import pytest

from bench.run.processes import kill_children
from benchmarks import bench_soak

SIM_S = 600.0


def test_rss_slope_of_a_known_line_leaving_out_the_warm_up():
    rows = [("fsw", 1, 0.0, 500.0)]   # a warm-up jump the fit must not see
    rows += [("fsw", 1, t, 100.0 + 2.0 * t / 3600.0) for t in range(600, 7200, 60)]
    rows += [("fsw", 2, t, 90.0) for t in (7300.0, 7400.0)]   # a short later life: too few samples
    assert bench_soak.rss_slopes(rows)["fsw"] == pytest.approx(2.0, rel=1e-9)


def test_ten_minute_soak_measured(tmp_path):
    out = tmp_path / "soak"
    try:
        fig = bench_soak.soak(out, SIM_S)
    finally:
        kill_children(os.getpid(), ("firmware_sim", "can_remote"))   # nothing the run started may stay
    assert fig["soak_end_reason_ok"] == 1 and fig["soak_sim_s"] == pytest.approx(SIM_S)
    assert fig["soak_frames_sent"] == fig["soak_frames_logged"] > 0
    assert fig["soak_ticks"] == 6000 and fig["soak_ticks_unaccounted"] == 0
    assert fig["soak_ticks_acked"] + fig["soak_ticks_lost"] == fig["soak_ticks"]
    assert fig["soak_faults_injected"] == len(bench_soak.soak_plan(SIM_S)) == fig["soak_faults_survived"]
    assert fig["soak_watchdog_restarts"] == 2
    assert fig["soak_fault_6"] == "fsw.crash at 150 s" and fig["soak_fault_6_detected_after_s"] == 0.0
    for kind in ("bench", "relay"):   # one life each, sampled (a slope, or NaN with under 3 samples)
        assert f"soak_rss_slope_{kind}_MB_per_h" in fig
    assert (out / "soak_rss.json").exists()
