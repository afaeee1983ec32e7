"""The orbit estimator chosen in the scenario: `[fsw] orbit_filter = "ekf" | "ukf"`.

Half an hour of seed thesis 000's Phase II start (orbit fidelity, SGR-05U fixes at
1 Hz, the energy controller thrusting) flown once on the compiled EKF and once on
filterpy's unscented filter (firmware_sim.orbit.ukf), each run's estimate against the
truth. References: the GPS receiver's own noise (the filters must beat the fixes they
are fed by far: an orbit filter averages them through the dynamics), and the EKF's
error on the same fixes (the UKF carries the same model and noise, so it may not do
worse than the linearised filter in this nearly linear regime; Wan & van der Merwe
2000 show the UKF at least as accurate as the EKF to second order).
"""

import json
import math

import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, ScenarioError, load_scenario
from bench.validation.measures import steady_figures

pytestmark = pytest.mark.timeout(600)

PHASE2 = REPO_ROOT / "scenarios" / "seed000_phase2.toml"
DURATION_S = 1800.0
STEADY_FROM_S = 900.0   # the thesis's EKF is steady "after approximately half an orbital period"
ONE_HZ = ("output.plots=false", "run.tick_hz=1.0", "output.truth_rate_hz=1.0", "output.fsw_rate_hz=1.0")


def _fly(tmp_path, name: str) -> tuple[dict, dict, dict]:
    out = tmp_path / name
    scn = load_scenario(PHASE2, [*ONE_HZ, f"fsw.orbit_filter={name}"])
    summary = run_scenario(scn, RunOptions(out_dir=out, mode="direct", duration_s=DURATION_S, quiet=True,
                                           report=False))
    cfg = json.loads((out / "fsw_config.json").read_text())
    return summary, cfg, steady_figures(out, STEADY_FROM_S)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("orbit_filters")
    return {name: _fly(tmp, name) for name in ("ekf", "ukf")}


def test_unknown_orbit_filter_is_refused_with_the_list():
    with pytest.raises(ScenarioError) as err:
        load_scenario(PHASE2, ["fsw.orbit_filter=kalman"])
    text = str(err.value)
    assert "fsw.orbit_filter" in text and "'ekf'" in text and "'ukf'" in text


def test_the_key_reaches_the_flight_software(flown):
    for name, (summary, cfg, _) in flown.items():
        assert summary["end_reason"] == "completed"
        assert cfg["orbit_filter"] == name
    # the express loop composes the EKF's kernels: a UKF run takes the Python path, said so
    assert flown["ekf"][0]["express"] == "on"
    assert flown["ukf"][0]["express"].startswith("off: orbit filter 'ukf'")


def test_ukf_orbit_error_within_the_ekfs_and_far_below_the_gps_noise(flown):
    _, cfg, ekf = flown["ekf"]
    _, _, ukf = flown["ukf"]
    gps_r_m = cfg["gps_sigma_r_m"] * math.sqrt(3.0)        # the fixes' 3-D position noise (1 sigma)
    gps_v_mps = cfg["gps_sigma_v_mps"] * math.sqrt(3.0)
    for f in (ekf, ukf):
        # filtering the 1 Hz fixes through the dynamics: below a quarter of their noise
        assert f["ekf_pos_rms_steady_m"] < 0.25 * gps_r_m
        assert f["ekf_vel_rms_steady_mps"] < 0.25 * gps_v_mps
    # the same model and noise: the UKF no worse than the EKF, to 2 % of its error
    assert ukf["ekf_pos_rms_steady_m"] <= 1.02 * ekf["ekf_pos_rms_steady_m"]
    assert ukf["ekf_vel_rms_steady_mps"] <= 1.02 * ekf["ekf_vel_rms_steady_mps"]
