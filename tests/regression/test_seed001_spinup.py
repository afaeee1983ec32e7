"""Seed thesis 001, attitude-change (spin-up) manoeuvre: scenarios/seed001_spinup.toml.

Reference: Watson 2019 (seed 001) Tables 6.1 (chemical, 0.25 N x 5 s) and 6.2
(electric, 0.25 mN x 1500 s): the Eq. 3.9 estimate's percent error for thruster offsets
0 to 0.10 m; tolerance 0.3 percentage points of each row (the reproduction issue). The
6-DOF plant spins the thesis's inertia up; the flight software's wheels keep the rate on
the torque axis and Eq. 3.9 runs on the momentum about it. The chemical rows at 0.01,
0.05 and 0.10 m are checked here (about 5 s of CPU each; from 0.05 m the rate passes
the gyro's ±0.328 rad/s range within the burn, and the estimate uses the unsaturated
part). Offset 0 is not reproduced: the bench gives -0.06 % against the table's -0.57 %,
as the extract's idealised rigid body (-0.071 %, §9) does; see docs/validation.md.
"""

from __future__ import annotations

import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import _T61, _T62, REPO, SEED001_ELEC_SPINUP

SCN = REPO / "scenarios" / "seed001_spinup.toml"


def _error_pct(tmp_path, offset_m, extra=()):
    scn = load_scenario(SCN, [f"actuators.thruster.position_m=[-0.1, 0.0, {offset_m:.2f}]", *extra])
    summary = run_scenario(scn, RunOptions(out_dir=tmp_path / f"o{offset_m:.2f}", quiet=True, report=False))
    assert summary["end_reason"] == "completed"
    return summary["metrics"]["thrust_error_final_pct"]


@pytest.mark.parametrize("offset_m", [0.01, 0.05, 0.10])
def test_chemical_spinup_table_6_1(tmp_path, offset_m):
    assert _error_pct(tmp_path, offset_m) == pytest.approx(_T61[offset_m], abs=0.3)


@pytest.mark.slow
def test_electric_spinup_table_6_2_offset_5cm(tmp_path):
    """Table 6.2, 0.05 m: -0.0111 %; about 60 s of CPU (15 000 ticks of 6-DOF)."""
    assert _error_pct(tmp_path, 0.05, SEED001_ELEC_SPINUP) == pytest.approx(_T62[0.05], abs=0.3)
