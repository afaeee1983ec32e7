"""A real-time run's start-up ends before its first deadline.

Reference: DESIGN.md, "Lockstep and real time" (absolute deadlines t0 + k dt / f from the
first SYNC) and the failure this guards against: the first call of the plant's compiled
6dof tick compiles it or loads it from the cache, about 3 s on this kind of machine;
when that fell inside the schedule, a quiet 15 s run at --realtime 1 answered ticks 1-11
1.2 s late and missed 5 (43 of 150 on a loaded machine). The assertion has a margin: a
shared 2-core machine may delay a tick past its 100 ms deadline now and then, so up to 3
of the 50 ticks may be late; a compile inside the schedule costs some 30 (3 s at 10 Hz).
The figure itself (missed ticks, jitter) is measured by benchmarks/bench_run.py.
"""

from __future__ import annotations

import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario

pytestmark = [pytest.mark.bus, pytest.mark.timeout(240)]

MARGIN_TICKS = 3


def test_realtime_start_up_is_done_before_tick_0(tmp_path):
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml", ["output.plots=false", "output.can_log=false"])
    summary = run_scenario(scn, RunOptions(out_dir=tmp_path / "rt", mode="inprocess", duration_s=5.0, realtime=1.0,
                                           quiet=True, report=False))
    assert summary["end_reason"] == "completed"
    assert summary["ticks"] == 50
    assert summary["missed_ticks"] <= MARGIN_TICKS, summary["lockstep"]
    assert summary["realtime"]["overruns"] <= MARGIN_TICKS, summary["realtime"]
