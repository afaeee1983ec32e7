"""Seed thesis 001, RAAN manoeuvre in the chemical mode: scenarios/seed001_raan_chemical.toml.

Reference: Watson 2019 (seed 001) §6.1.1.1, §6.1.3 and summary §6.1.4: a 0.25 N, 5 s
burn along the orbit normal centred on u = 90 deg, thrust determined from the RAAN
change with the J2 correction (Eq. 3.4) on perfect 1 Hz GPS: within 0.14 % with the
true attitude, within ±3 % with noisy QUEST (σ_mag 1667 nT, σ_sun 1°). The true value
is the orbit-normal component of the thrust the plant applied (thesis Eq. 6.1),
bench.outputs.metrics.seed001_thrust_figures, in the run's summary.

The thesis's 0.14 % is not reached by Eq. 3.4 in the thesis's own world (J2 only about
the GCRF pole, 5.0 kg): the bench gives +0.39 % (+0.32 % from the true states), and seed
extract 001 §9 finds +0.318 %
with an independent Gauss-VOP integration of the same burn (SciPy DOP853), so the test
holds Eq. 3.4 to that independent value and the thesis's bound to the bench's
coast-referenced RAAN estimator (firmware_sim.thrust.gve), which removes the J2
residual (measured +0.02 %). About 7 s of CPU per run.
"""

from __future__ import annotations

import math

import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import REPO, SEED001_KNOWLEDGE, alpha_override

SCN = REPO / "scenarios" / "seed001_raan_chemical.toml"


def _run(tmp_path, name, overrides=()):
    summary = run_scenario(load_scenario(SCN, list(overrides)), RunOptions(out_dir=tmp_path / name, quiet=True,
                                                                          report=False))
    assert summary["end_reason"] == "completed"
    return summary["metrics"]


def test_chemical_raan_burn_true_attitude(tmp_path):
    m = _run(tmp_path, "chem_a0")
    # the plant applied the whole 0.25 N x 5 s impulse along h: dV = 1.25 N s / 5.0 kg (analytic)
    assert m["delta_v_mps"] == pytest.approx(1.25 / 5.0, rel=2e-3)
    assert m["thrust_h_true_N"] == pytest.approx(0.25, rel=1e-6)
    # Eq. 3.4: extract-001 §9's independent integration, +0.318 % at 5.0 kg (the bench's
    # orbit EKF, following the quantised GPS through the burn, adds a few 0.01 %)
    assert m["thrust_error_final_pct"] == pytest.approx(0.318, abs=0.1)
    # the thesis's bound (§6.1.1.1: within 0.14 %) by the coast-referenced estimate
    assert abs(m["thrust_error_final_raan_coast_pct"]) <= 0.14


def test_chemical_raan_burn_alpha15_noisy_quest(tmp_path):
    """α = 15° (a thrust misalignment unknown to the flight software, seed 001 Eq. 5.9:
    thrust in LVLH F [0, sin α, cos α]) with the noisy-QUEST sensors: the burn fires
    (the flight software believes its thrust axis on h), F_h,true = F cos 15° (analytic),
    and the Eq. 3.4 error is within the thesis's ±3 % (§6.1.3)."""
    m = _run(tmp_path, "chem_a15_noisy", (alpha_override(15), *SEED001_KNOWLEDGE["noisy"]))
    assert m["thrust_h_true_N"] == pytest.approx(0.25 * math.cos(math.radians(15.0)), rel=1e-4)
    assert m["thrust_t_true_N"] == pytest.approx(0.25 * math.sin(math.radians(15.0)), rel=2e-3)
    assert abs(m["thrust_error_final_pct"]) <= 3.0
    assert abs(m["thrust_error_peak_pct"]) <= 3.0
