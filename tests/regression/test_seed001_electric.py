"""Seed thesis 001, RAAN manoeuvre in the electric mode: scenarios/seed001_raan_electric.toml.

Reference: Watson 2019 (seed 001) §6.1.1.2: 0.25 mN along the orbit normal for 1500 s
centred on u = 90 deg, Eq. 3.4 each second on perfect 1 Hz GPS: "the estimate for the
thrust increases to a maximum after 705 seconds ... 55.66 % for the α = 0° case and
57.62 % for the α = 15° case"; §6.1.3 with noisy QUEST: the error "varies up to 10 %
between time-steps" early at α = 15° and "by less than 2 %" at the end. Tolerances: ±2
percentage points on the peak (the error scales with the unstated mass, 5.0 kg here,
extract-001 §8 item 1) and ±50 s on its time: the peak is flat (within 0.1 points over
700-760 s); the bench centres the burn exactly on 90° and peaks near 735 s, as the
extract's independent integration does (734 s, §9), while the thesis's own start state
(its STK check, θ_i = 44.0°) puts it near 697 s. Measured: 54.62 % at 750 s (α = 0°),
56.75 % at 731 s (α = 15°, noisy). About 11 s of CPU per run (1 Hz ticks, the thesis's
own step).
"""

from __future__ import annotations

import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import REPO, SEED001_KNOWLEDGE, alpha_override

SCN = REPO / "scenarios" / "seed001_raan_electric.toml"


def _run(tmp_path, name, overrides=()):
    summary = run_scenario(load_scenario(SCN, list(overrides)), RunOptions(out_dir=tmp_path / name, quiet=True,
                                                                          report=False))
    assert summary["end_reason"] == "completed"
    return summary["metrics"]


def test_electric_raan_burn_peak_error_alpha0(tmp_path):
    m = _run(tmp_path, "elec_a0")
    # 0.25 mN x 1500 s on 5.0 kg: dV = 0.075 m/s (analytic)
    assert m["delta_v_mps"] == pytest.approx(0.375 / 5.0, rel=2e-3)
    assert m["thrust_error_peak_pct"] == pytest.approx(55.66, abs=2.0)
    assert m["thrust_error_peak_time_s"] == pytest.approx(705.0, abs=50.0)
    # the coast-referenced estimate removes the J2 residual: within the SERT II orbit-
    # change figure the thesis quotes (5 %), in fact a few 0.01 %
    assert abs(m["thrust_error_final_raan_coast_pct"]) < 0.5


def test_electric_raan_burn_alpha15_noisy_quest(tmp_path):
    m = _run(tmp_path, "elec_a15_noisy", (alpha_override(15), *SEED001_KNOWLEDGE["noisy"]))
    assert m["thrust_error_peak_pct"] == pytest.approx(57.62, abs=2.0)
    assert m["thrust_error_peak_time_s"] == pytest.approx(705.0, abs=50.0)
    assert m["thrust_error_step_max_early_pct"] <= 10.0
    assert m["thrust_error_step_max_late_pct"] <= 2.0
