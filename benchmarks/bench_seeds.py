"""Speed figures of the seed reproductions: wall time per tick of each long-run path.

``run()`` measures, on short slices of the validation scenarios (after a warm-up
run that compiles the kernels): seed 002's fall through `run_scenario` in
direct/orbit mode without sensors (1 Hz tick); seed 000 Phase I's whole deorbit
flown by the flight software in direct mode (`seed000_phase1_wall_s`, target <= 5 min)
and on the open-loop plant driver; seed 000 Phase II through `run_scenario` in direct/orbit
mode (GPS, orbit EKF, energy controller at 10 Hz): a 600 s slice with express ticks
(bench.run.express) off and on side by side, then the whole mission until the
propellant is gone (`seed000_phase2_wall_s`, issue target <= 15 min).
"""

from __future__ import annotations

import tempfile
from pathlib import Path


def run() -> dict:
    from bench.run.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario
    from bench.validation.cases import REPO, aoa_override
    from bench.validation.measures import run_open_loop_burn, seed000_phase2_energy_m2ps2

    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        s002 = load_scenario(REPO / "scenarios" / "seed002_lift.toml", [aoa_override(25.0)])
        run_scenario(s002, RunOptions(out_dir=tmp / "w", duration_s=20.0, quiet=True, report=False))
        s = run_scenario(s002, RunOptions(out_dir=tmp / "a", quiet=True, report=False))
        out["seed002_direct_orbit_tick_us"] = s["wall_time_s"] / s["ticks"] * 1e6
        out["seed002_fall_a25_wall_s"] = s["wall_time_s"]

        # seed 000 Phase I: the whole deorbit (25 days) flown by the flight software in
        # direct mode (express ticks), and open loop on the plant
        p1 = load_scenario(REPO / "scenarios" / "seed000_phase1.toml")
        s = run_scenario(p1, RunOptions(out_dir=tmp / "p1", quiet=True, report=False))
        out["seed000_phase1_wall_s"] = s["wall_time_s"]
        out["seed000_phase1_sim_days"] = s["sim_time_s"] / 86400.0
        out["seed000_phase1_end_reason_target"] = float(s["end_reason"] == "target_energy")
        s = run_open_loop_burn(p1, tmp / "p1o", stop_energy_m2ps2=seed000_phase2_energy_m2ps2())
        out["seed000_phase1_open_loop_wall_s"] = s["wall_time_s"]
        out["seed000_phase1_open_loop_tick_us"] = s["wall_per_tick_us"]

        # seed 000 Phase II: a slice with express ticks off and on, side by side, then the
        # whole mission (until the propellant is gone) as `make validate` runs it
        p2 = load_scenario(REPO / "scenarios" / "seed000_phase2.toml")
        run_scenario(p2, RunOptions(out_dir=tmp / "p2w", duration_s=5.0, quiet=True, report=False))
        slow = run_scenario(p2, RunOptions(out_dir=tmp / "p2s", duration_s=600.0, quiet=True, report=False,
                                           express=False))
        fast = run_scenario(p2, RunOptions(out_dir=tmp / "p2f", duration_s=600.0, quiet=True, report=False))
        out["seed000_phase2_python_tick_us"] = slow["loop_wall_s"] / slow["ticks"] * 1e6
        out["seed000_phase2_express_tick_us"] = fast["loop_wall_s"] / fast["ticks"] * 1e6
        out["seed000_phase2_express_speedup"] = slow["loop_wall_s"] / fast["loop_wall_s"]
        s = run_scenario(p2, RunOptions(out_dir=tmp / "p2", quiet=True, report=False))
        out["seed000_phase2_wall_s"] = s["wall_time_s"]
        out["seed000_phase2_sim_days"] = s["sim_time_s"] / 86400.0
        out["seed000_phase2_rtf"] = s["sim_time_s"] / s["wall_time_s"]
        out["seed000_phase2_end_reason_propellant"] = float(s["end_reason"] == "propellant_exhausted")
    return out
