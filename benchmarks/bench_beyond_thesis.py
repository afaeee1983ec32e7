"""Speed figures of the beyond-the-thesis cases: wall time per tick of the 6dof paths.

``run()`` measures, after a short warm-up run that loads the compiled kernels, a 120 s
slice of scenarios/seed000_phase2_6dof.toml (direct mode, 6dof, 10 Hz, every sensor,
the orbit EKF, the attitude filter, the wheel and energy loops) with what that tick
cost means for its one-day run, and the whole 150 -> 50 km fall of
scenarios/seed002_lift_6dof.toml (direct mode, 6dof, 20 Hz, no sensors, NRLMSIS every
10 s).
"""

from __future__ import annotations

import tempfile
from pathlib import Path


def run() -> dict:
    from bench.run.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario
    from bench.validation.cases import REPO, SEED000_6DOF, SEED002_6DOF

    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        s000 = load_scenario(REPO / SEED000_6DOF)
        run_scenario(s000, RunOptions(out_dir=tmp / "w0", duration_s=5.0, quiet=True, report=False))
        s = run_scenario(s000, RunOptions(out_dir=tmp / "a0", duration_s=120.0, quiet=True, report=False))
        us = s["loop_wall_s"] / s["ticks"] * 1e6          # the tick loop: start-up left out
        out["seed000_6dof_direct_tick_us"] = us
        out["seed000_6dof_day_estimate_min"] = us * 1e-6 * 864000 / 60
        out["seed000_6dof_direct_rtf"] = s["realtime_factor"]

        s002 = load_scenario(REPO / SEED002_6DOF)
        run_scenario(s002, RunOptions(out_dir=tmp / "w2", duration_s=5.0, quiet=True, report=False))
        s = run_scenario(s002, RunOptions(out_dir=tmp / "a2", quiet=True, report=False))
        out["seed002_6dof_direct_tick_us"] = s["loop_wall_s"] / s["ticks"] * 1e6
        out["seed002_6dof_fall_wall_s"] = s["wall_time_s"]
    return out
