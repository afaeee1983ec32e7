"""Seed thesis 001, RAAN manoeuvre in the chemical mode: scenarios/seed001_raan_chemical.toml.

Reference: Watson 2019 (seed 001) §6.1.1.1 and summary §6.1.4: a 0.25 N, 5 s burn
along the orbit normal centred on u = 90 deg, thrust determined from the RAAN change
with the J2 correction (Eq. 3.4) on perfect 1 Hz GPS: "for all of the initial α
angles considered the estimate for the thrust is expected to be within 0.14 % of the
true thrust". The true value is the orbit-normal component of the thrust the plant
applied (thesis Eq. 6.1), from the truth log (bench.validate.raan_thrust_figures).
Measured at alpha = 0: +0.108 % at the end of the estimate (about 23 s of wall time
for the 1300 s run on a shared machine).
"""

from __future__ import annotations

import pytest

from bench.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validate import REPO, raan_thrust_figures


def test_chemical_raan_burn_thrust_within_thesis_bound(tmp_path):
    out = tmp_path / "chem"
    summary = run_scenario(load_scenario(REPO / "scenarios" / "seed001_raan_chemical.toml"),
                           RunOptions(out_dir=out, quiet=True, report=False))
    assert summary["end_reason"] == "completed"
    # the plant applied the whole 0.25 N x 5 s impulse along h: dV = 1.25 N s / 5.0 kg (analytic)
    assert summary["metrics"]["delta_v_mps"] == pytest.approx(1.25 / 5.0, rel=2e-3)
    fig = raan_thrust_figures(out)
    assert fig["thrust_h_true_N"] == pytest.approx(0.25, rel=1e-6)
    assert abs(fig["thrust_error_final_pct"]) <= 0.14
