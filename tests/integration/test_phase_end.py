"""A phase ended by the flight software on its own estimate (`fsw.end_on_target_energy`).

Seed thesis 000's Phase I (scenarios/seed000_phase1.toml: retrograde thrust, the energy
law lowering the orbit to the Phase II start's energy) started 6.5 km above its end, so
the target is reached in about 3.7 h of sim time. Checked:

- the flight software declares the end (fsw.parquet `target_reached`, the step to
  sun_point, no thrust after) and the run stops on that report
  (`fsw_target_reached`), not on the truth's energy;
- the declaration comes from the estimate: the EKF's energy is at or below the target
  at the declared cycle and was above it at the check 10 s before;
- the truth at the declared end lies within 3σ of the target, σ the EKF's own 1σ of
  its energy then (∂E/∂x = [μ r/|r|³, v] through its covariance): what a consistent
  estimate guarantees 99.7 % of the time;
- the express ticks (which compose the cycle's kernels and call the end check after
  them) end on the same tick with byte-identical logs as the Python path (DESIGN.md:
  one flight code, the same outputs however it is run).
"""

import math

import pandas as pd
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, ScenarioError, load_scenario
from bench.validation.measures import phase_end_figures

pytestmark = pytest.mark.timeout(600)

PHASE1 = REPO_ROOT / "scenarios" / "seed000_phase1.toml"
# 231.5 km circular: about 30 m²/s² per km above the 210 x 239 km target's energy
NEAR_END = ("output.plots=false", "orbit.altitude_km=231.5", "output.truth_rate_hz=0.1", "output.fsw_rate_hz=0.1")
CHECK_S = 10.0   # firmware_sim.config.FswConfig.end_check_period_s


def _fly(out, express: bool) -> dict:
    scn = load_scenario(PHASE1, list(NEAR_END))
    return run_scenario(scn, RunOptions(out_dir=out, mode="direct", duration_s=86400.0, quiet=True, report=False,
                                        express=express))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("phase_end")
    return {e: (_fly(tmp / str(e), e), tmp / str(e)) for e in (True, False)}


def test_the_run_ends_on_the_flight_softwares_report(runs):
    summary, out = runs[True]
    assert summary["express"] == "on"
    assert summary["end_reason"] == "fsw_target_reached"
    assert summary["sim_time_s"] < 86400.0          # well before the supervision timeout
    fsw = pd.read_parquet(out / "fsw.parquet")
    first = fsw.index[fsw["target_reached"]][0]
    assert fsw.loc[first, "mode_name"] == "sun_point"
    assert (fsw.loc[:first - 1, "mode_name"] == "nominal").all()
    assert fsw.loc[first, "thrust_cmd_N"] == 0.0
    # the end falls on a check and the run stops on that tick: one more plant step
    assert fsw.loc[first, "t_s"] % CHECK_S == 0.0
    assert summary["sim_time_s"] == pytest.approx(fsw.loc[first, "t_s"] + 1.0)


def test_the_end_comes_from_the_estimate(runs):
    _, out = runs[True]
    fsw = pd.read_parquet(out / "fsw.parquet")
    first = fsw.index[fsw["target_reached"]][0]
    # energy_error_m2ps2 is the estimate's E − E_t of that cycle (the law's)
    assert fsw.loc[first, "energy_error_m2ps2"] <= 0.0
    assert fsw.loc[first - 1, "energy_error_m2ps2"] > 0.0


def test_the_truth_at_the_declared_end_is_within_three_sigma_of_the_target(runs):
    _, out = runs[True]
    m = phase_end_figures(out)
    assert 0.0 < m["end_energy_sigma_m2ps2"] < 100.0      # a converged EKF (SGR-05U: tens of m²/s²)
    assert abs(m["end_energy_error_truth_sigmas"]) <= 3.0
    assert m["end_energy_error_truth_sigmas"] == pytest.approx(
        m["end_energy_error_truth_m2ps2"] / m["end_energy_sigma_m2ps2"])
    assert math.isfinite(m["end_energy_error_est_m2ps2"])


def test_express_and_python_paths_end_alike(runs):
    (s_e, out_e), (s_p, out_p) = runs[True], runs[False]
    assert s_p["express"].startswith("off")
    assert s_p["end_reason"] == s_e["end_reason"] and s_p["sim_time_s"] == s_e["sim_time_s"]
    for name in ("fsw.parquet", "truth.parquet"):
        pd.testing.assert_frame_equal(pd.read_parquet(out_e / name), pd.read_parquet(out_p / name),
                                      check_exact=True)


def test_an_end_without_a_mode_to_step_to_is_refused():
    with pytest.raises(ScenarioError) as err:
        load_scenario(PHASE1, ['fsw.mode_sequence=["nominal"]'])
    assert "mode_sequence" in str(err.value) and "end_on_target_energy" in str(err.value)
