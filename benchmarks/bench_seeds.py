"""Speed figures of the seed reproductions: wall time per tick of each long-run path.

``run()`` measures, on short slices of the validation scenarios (after a warm-up
run that compiles the kernels): seed 002's fall through `run_scenario` in
direct/orbit mode without sensors (1 Hz tick), seed 000 Phase I's open-loop plant
driver (1 Hz tick, thruster on), and seed 000 Phase II through `run_scenario` in
direct/orbit mode with the GPS, attitude sensors, orbit EKF and energy controller
(10 Hz tick), with what that tick cost means for the 57.83-day mission.
"""

from __future__ import annotations

import tempfile
from pathlib import Path


def run() -> dict:
    from bench.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario
    from bench.validate import REPO, aoa_override, run_open_loop_burn

    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        s002 = load_scenario(REPO / "scenarios" / "seed002_lift.toml", [aoa_override(25.0)])
        run_scenario(s002, RunOptions(out_dir=tmp / "w", duration_s=20.0, quiet=True, report=False))
        s = run_scenario(s002, RunOptions(out_dir=tmp / "a", quiet=True, report=False))
        out["seed002_direct_orbit_tick_us"] = s["wall_time_s"] / s["ticks"] * 1e6
        out["seed002_fall_a25_wall_s"] = s["wall_time_s"]

        p1 = load_scenario(REPO / "scenarios" / "seed000_phase1.toml",
                           ["run.duration_s=20000.0", "fsw.burns.0.duration_s=20000.0"])
        run_open_loop_burn(p1, tmp / "p1w")
        s = run_open_loop_burn(p1, tmp / "p1")
        out["seed000_phase1_open_loop_tick_us"] = s["wall_per_tick_us"]
        out["seed000_phase1_full_estimate_min"] = s["wall_per_tick_us"] * 1e-6 * 25.21 * 86400 / 60

        p2 = load_scenario(REPO / "scenarios" / "seed000_phase2.toml")
        run_scenario(p2, RunOptions(out_dir=tmp / "p2w", duration_s=5.0, quiet=True, report=False))
        s = run_scenario(p2, RunOptions(out_dir=tmp / "p2", duration_s=60.0, quiet=True, report=False))
        us = s["wall_time_s"] / s["ticks"] * 1e6
        out["seed000_phase2_direct_orbit_tick_us"] = us
        out["seed000_phase2_full_estimate_h"] = us * 1e-6 * 57.83 * 864000 / 3600
    return out
