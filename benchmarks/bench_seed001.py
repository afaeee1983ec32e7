"""Speed figures of seed thesis 001's reproductions (scenarios/seed001_*.toml).

``run()`` times, after a short warm-up run that compiles the kernels: the electric RAAN
burn through `run_scenario` in direct/orbit mode at 1 Hz (the whole 2300 s scenario:
GPS, attitude sensors, QUEST and the attitude filter, orbit EKF, 1500 s of Eq. 3.4
estimates), and the chemical spin-up in direct/6-DOF mode at 10 Hz (220 s); per tick
and per run, which is what the validation sweep (`cubesat-bench validate --only
seed001`) pays for each of its cases.
"""

from __future__ import annotations

import tempfile
from pathlib import Path


def run() -> dict:
    from bench.run.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario
    from bench.validation.cases import REPO

    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        elec = load_scenario(REPO / "scenarios" / "seed001_raan_electric.toml")
        run_scenario(elec, RunOptions(out_dir=tmp / "w", duration_s=20.0, quiet=True, report=False))
        s = run_scenario(elec, RunOptions(out_dir=tmp / "e", quiet=True, report=False))
        out["seed001_electric_orbit_tick_us"] = s["wall_time_s"] / s["ticks"] * 1e6
        out["seed001_electric_run_wall_s"] = s["wall_time_s"]
        spin = load_scenario(REPO / "scenarios" / "seed001_spinup.toml")
        run_scenario(spin, RunOptions(out_dir=tmp / "w6", duration_s=5.0, quiet=True, report=False))
        s = run_scenario(spin, RunOptions(out_dir=tmp / "s", quiet=True, report=False))
        out["seed001_spinup_6dof_tick_us"] = s["wall_time_s"] / s["ticks"] * 1e6
        out["seed001_spinup_chemical_run_wall_s"] = s["wall_time_s"]
    return out
