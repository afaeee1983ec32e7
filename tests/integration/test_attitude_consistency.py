"""The attitude filter's consistency in the closed loop: the quick-start's nominal flight.

scenarios/quickstart.toml started at rest in nominal flight (no detumble, the slew to
the velocity-aligned target in the first tens of seconds), 300 s in `direct` mode,
the MEKF's error against the truth from 100 s on (bench.validation.measures.
attitude_consistency: δθ = rotvec(q̂* ⊗ q) in the body frame against the filter's own
1σ). The emulated devices carry errors that are not white: the magnetometer's residual
bias, scale and misalignment (fixed in the body), the coarse Sun sensors' dark diodes
reading their noise clipped at zero (a bias of σ/√(2π) counts), and a gyro bias that
wanders as a Gauss–Markov process. Before the flight software's noise budget carried
them (bench.run.build.nominal_knowledge: mag_sys_nT, css_sys_rad, the bias instability
as gyro_rrw_rad_s1p5) its 3σ bound held the true error only 4–23 % of the time per axis
with a mean NEES of 205. References: a consistent Gaussian estimate keeps each axis
within ±3σ 99.7 % of the time (the test asks 97 %: a 200 s window of correlated
samples), and its NEES (3 degrees of freedom) inside the χ²(3) 95 % interval
[0.216, 9.35] (Bar-Shalom, Li & Kirubarajan 2001, §5.4).
"""

import pytest
from scipy.stats import chi2

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario
from bench.validation.measures import attitude_consistency

pytestmark = pytest.mark.timeout(900)

QUICKSTART = REPO_ROOT / "scenarios" / "quickstart.toml"
AT_REST_NOMINAL = ("output.plots=false", "attitude.w_body_degps=[0.0, 0.0, 0.0]", 'fsw.mode_sequence=["nominal"]')
DURATION_S = 300.0
FROM_S = 100.0     # after the slew to the target and the filter's first convergence


@pytest.fixture(scope="module")
def consistency(tmp_path_factory):
    out = tmp_path_factory.mktemp("att_consistency")
    scn = load_scenario(QUICKSTART, list(AT_REST_NOMINAL))
    summary = run_scenario(scn, RunOptions(out_dir=out, mode="direct", duration_s=DURATION_S, quiet=True,
                                           report=False))
    assert summary["end_reason"] == "completed"
    return attitude_consistency(out, t_from_s=FROM_S)


def test_three_sigma_holds_the_true_error_per_axis(consistency):
    m = consistency
    assert m["att_samples"] >= 300          # 2 Hz log over 200 s of nominal flight
    for a in "xyz":
        assert m[f"att_in_3sigma_frac_{a}"] >= 0.97, a
        # not the old overconfidence (median |error|/σ of 6-12)
        assert m[f"att_abs_over_sigma_median_{a}"] < 3.0, a


def test_mean_nees_within_its_chi_square_interval(consistency):
    lo, hi = chi2.ppf([0.025, 0.975], 3)
    assert lo <= consistency["att_nees_mean"] <= hi
