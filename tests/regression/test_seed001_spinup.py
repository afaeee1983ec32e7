"""Seed thesis 001, attitude-change (spin-up) manoeuvre: scenarios/seed001_spinup.toml.

Reference: Watson 2019 (seed 001) Tables 6.1 (chemical, 0.25 N x 5 s) and 6.2
(electric, 0.25 mN x 1500 s): the Eq. 3.9 estimate's percent error for thruster offsets
0 to 0.10 m. The 6-DOF plant spins the thesis's inertia up; the flight software's
wheels keep the rate on the torque axis and Eq. 3.9 runs on the momentum about it.
The tables' values are small (0.004-0.57 %), so the band is relative: half the value
(bench.validation.cases.SPINUP_TOL_REL, the scatter of the tables' own neighbouring
rows); most rows fall outside it. Each test pins the bench's documented value
(docs/validation.md, 1e-6 relative: a rerun is bit-identical) with the thesis figure
and the row's verdict beside it, so a change of either shows. The chemical rows at
0.01, 0.05 and 0.10 m run here (a few seconds each; from 0.05 m the rate passes the
gyro's ±0.328 rad/s range within the burn, and the estimate uses the unsaturated
part); every row runs in tests/regression/test_seed_rows.py.
"""

from __future__ import annotations

import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import _T61, _T62, CASES, REPO, SEED001_ELEC_SPINUP

SCN = REPO / "scenarios" / "seed001_spinup.toml"


def _error_pct(tmp_path, offset_m, extra=()):
    scn = load_scenario(SCN, [f"actuators.thruster.position_m=[-0.1, 0.0, {offset_m:.2f}]", *extra])
    summary = run_scenario(scn, RunOptions(out_dir=tmp_path / f"o{offset_m:.2f}", quiet=True, report=False))
    assert summary["end_reason"] == "completed"
    return summary["metrics"]["thrust_error_final_pct"]


# offset (m) -> (the bench's documented error %, within the thesis's band?)
CHEMICAL_DOCUMENTED = {0.01: (-0.0310622531, False), 0.05: (-0.0566400168, False), 0.10: (-0.00664257280, True)}
ELECTRIC_5CM_DOCUMENTED = (-0.181485, False)


def _row(mode, offset_m):
    return next(c.figures[0] for c in CASES if c.name == f"seed001_spinup_{mode}_o{round(offset_m * 100):02d}")


@pytest.mark.parametrize("offset_m", sorted(CHEMICAL_DOCUMENTED))
def test_chemical_spinup_table_6_1(tmp_path, offset_m):
    value, within = CHEMICAL_DOCUMENTED[offset_m]
    got = _error_pct(tmp_path, offset_m)
    assert got == pytest.approx(value, rel=1e-6), f"thesis Table 6.1: {_T61[offset_m]} %"
    assert _row("chem", offset_m).within(got) is within, f"thesis {_T61[offset_m]} %, bench {got:.6g} %"


def test_a_perfect_estimate_fails_the_band():
    """The band can fail: a 0 % error (the old ±0.3 point band passed it on 21 of 22 rows)."""
    assert all(_row("chem", o).within(0.0) is False for o in _T61)
    assert all(_row("elec", o).within(0.0) is False for o in _T62)


@pytest.mark.slow
def test_electric_spinup_table_6_2_offset_5cm(tmp_path):
    """Table 6.2, 0.05 m: thesis -0.0111 %; about 60 s of CPU (15 000 ticks of 6-DOF)."""
    value, within = ELECTRIC_5CM_DOCUMENTED
    got = _error_pct(tmp_path, 0.05, SEED001_ELEC_SPINUP)
    assert got == pytest.approx(value, rel=1e-6), f"thesis Table 6.2: {_T62[0.05]} %"
    assert _row("elec", 0.05).within(got) is within
