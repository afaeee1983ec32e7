"""Dispersion draws: the distributions they claim, physical vector draws, seeds per index.

References: the moments of the normal, uniform and log-uniform distributions; the mean
of a truncated normal from scipy.stats.truncnorm (an implementation the draw does not
use); the Maxwell distribution of |v| for v ~ N(0, sigma^2 I_3) (E|v|^2 = 3 sigma^2); the
mean cosine over a spherical cap of half-angle h, (1 + cos h) / 2; the principal
moments of a rigid body (positive, I_i <= I_j + I_k).
"""

import math

import numpy as np
import pytest
from scipy.stats import truncnorm

from bench.campaign.dispersions import (
    DispersionError,
    check_nominal,
    draw,
    draw_inertia,
    inertia_problem,
    parse_table,
    parse_text,
)
from bench.campaign.spec import draw_rng, parse_expectation, run_seed, toml_literal

N = 20_000
# seed 001's APEX inertia tensor (Watson 2019, Eq. 6.3), kg m^2
J_APEX = np.array([[0.091605676, -0.000149406, -0.002429061],
                   [-0.000149406, 0.119866405, -0.000205246],
                   [-0.002429061, -0.000205246, 0.047488116]])


def _draws(text, nominal, n=N, seed=7):
    d = parse_text(text)
    rng = np.random.default_rng(seed)
    return np.array([draw(d, nominal, rng) for _ in range(n)])


def test_normal_sigma_is_one_sigma_and_the_mean_counted_once():
    x = _draws("k=normal(sigma=0.5)", 45.0)       # mean from the scenario's nominal value
    # standard error of the mean 0.5/sqrt(2e4) = 0.0035: 5 sigma bounds
    assert abs(x.mean() - 45.0) < 0.018           # Basilisk PR #1402 added the mean twice: 90
    assert abs(x.std() - 0.5) < 0.5 * 5 / math.sqrt(2 * N)
    y = _draws("k=normal(10.0, 2.0)", 45.0)       # an explicit mean wins over the nominal
    assert abs(y.mean() - 10.0) < 5 * 2.0 / math.sqrt(N)


def test_truncated_normal_stays_inside_and_has_the_truncnorm_mean():
    x = _draws("k=normal(0.0, 1.0, low=-0.5, high=2.0)", 0.0)
    assert x.min() >= -0.5 and x.max() <= 2.0
    ref = truncnorm.mean(-0.5, 2.0)                # scipy's truncated normal, loc 0 scale 1
    assert abs(x.mean() - ref) < 5 * truncnorm.std(-0.5, 2.0) / math.sqrt(N)


def test_uniform_and_loguniform_moments():
    u = _draws("k=uniform(0, 15)", None)
    assert u.min() >= 0 and u.max() <= 15
    assert abs(u.mean() - 7.5) < 5 * 15 / math.sqrt(12 * N)
    lg = _draws("k=loguniform(1e-5, 1e-3)", None)
    assert lg.min() >= 1e-5 and lg.max() <= 1e-3
    # log10 uniform on [-5, -3]: mean -4, sd 2/sqrt(12)
    assert abs(np.log10(lg).mean() + 4.0) < 5 * (2 / math.sqrt(12)) / math.sqrt(N)


def test_choice_frequencies_follow_the_weights():
    c = _draws("k=choice('a', 'b', weights=[1, 3])", None)
    assert abs((c == "b").mean() - 0.75) < 5 * math.sqrt(0.75 * 0.25 / N)


def test_inertia_physical_over_ten_thousand_draws():
    # APEX's largest moment is 86 % of the sum of the two others: 10 % (1 sigma) draws
    # often break the triangle inequality and must be redrawn
    rng = np.random.default_rng(11)
    for _ in range(10_000):
        J = draw_inertia(J_APEX, 0.1, 5.0, rng)
        assert np.array_equal(J, J.T)
        lam = np.linalg.eigvalsh(J)
        assert lam[0] > 0.0
        assert lam[2] <= lam[0] + lam[1]
        assert inertia_problem(J) == ""


def test_inertia_moments_spread_by_sigma_frac_and_axes_by_angle():
    # well separated moments far from the triangle bound: no redraws, no reordering
    J0 = np.diag([0.02, 0.03, 0.04])
    rng = np.random.default_rng(12)
    rel, tilt = [], []
    for _ in range(5000):
        J = draw_inertia(J0, 0.02, 1.0, rng)
        lam, V = np.linalg.eigh(J)
        rel.append(lam / np.diag(J0) - 1.0)
        tilt.append(np.degrees(np.arccos(min(1.0, abs(V[2, 2])))))  # major axis off body z
    rel = np.array(rel)
    assert np.all(np.abs(rel.mean(axis=0)) < 5 * 0.02 / math.sqrt(5000))
    assert np.all(np.abs(rel.std(axis=0) - 0.02) < 0.02 * 5 / math.sqrt(2 * 5000))
    # the z axis tilts by the x-y part of a N(0, 1 deg) rotation vector: Rayleigh, mean sqrt(pi/2) deg
    assert abs(np.mean(tilt) - math.sqrt(math.pi / 2)) < 0.05


def test_inertia_refuses_what_is_not_a_body():
    assert "triangle" in inertia_problem(np.diag([1.0, 1.0, 3.0]))
    assert "positive-definite" in inertia_problem(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(DispersionError, match="bus.inertia_kgm2"):
        check_nominal(parse_text("spacecraft.overrides.bus.inertia_kgm2=inertia(0.05)"), None)


def test_rotation_of_given_angle_and_of_given_sigma():
    q0 = [1.0, 0.0, 0.0, 0.0]
    q = _draws("attitude.q_ib=rotation(angle_deg=2.0)", q0, n=2000)
    angle = np.degrees(2 * np.arccos(np.clip(np.abs(q[:, 0]), 0, 1)))
    np.testing.assert_allclose(angle, 2.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    v = _draws("attitude.pointing_error_rsw_deg=rotation(sigma_deg=1.0)", [0.0, 0.0, 0.0])
    # Maxwell: E|v|^2 = 3 sigma^2 (|v|^2 / sigma^2 is chi-square with 3 dof, sd sqrt(6))
    assert abs((np.linalg.norm(v, axis=1) ** 2).mean() - 3.0) < 5 * math.sqrt(6) / math.sqrt(N)


def test_cone_uniform_over_the_cap():
    d0 = np.array([1.0, 0.0, 0.0])
    d = _draws("k=cone(3.0)", d0.tolist())
    cos = d @ d0
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.degrees(np.arccos(cos.min())) <= 3.0 + 1e-9
    h = math.radians(3.0)
    # cos(theta) uniform on [cos h, 1]: mean (1 + cos h)/2, sd (1 - cos h)/sqrt(12)
    assert abs(cos.mean() - (1 + math.cos(h)) / 2) < 5 * (1 - math.cos(h)) / math.sqrt(12 * N)


def test_box_stays_in_the_box():
    c0 = [0.002, -0.001, 0.016]
    c = _draws("k=box([0.001, 0.002, 0.003])", c0)
    dev = np.abs(c - c0)
    assert np.all(dev <= np.array([0.001, 0.002, 0.003]) + 1e-15)
    np.testing.assert_allclose(c.mean(axis=0), c0, atol=5 * 0.003 / math.sqrt(3 * N))


@pytest.mark.parametrize("text, words", [
    ("k=normal(0, -1)", "sigma"),
    ("k=uniform(5, 1)", "above high"),
    ("k=loguniform(0, 1)", "0 < low"),
    ("k=grid('a', 'b')", "grid values must be numbers"),
    ("k=rotation()", "exactly one of"),
    ("k=cone(200)", "half_angle_deg"),
    ("k=box([1, 2])", "half"),
    ("k=gauss(1, 2)", "not a dispersion kind"),
    ("k=normal", "not KIND(args)"),
    ("k=normal(0, 1, low=2, high=1)", "truncation"),
])
def test_bad_dispersions_refused_with_the_key(text, words):
    with pytest.raises(DispersionError) as err:
        parse_text(text)
    assert str(err.value).startswith("k:") and words in str(err.value)


def test_grid_over_a_non_numeric_key_refused():
    with pytest.raises(DispersionError, match="environment.atmosphere: grid over a non-numeric key"):
        check_nominal(parse_table({"key": "environment.atmosphere", "dist": "grid", "values": [1, 2]}), "msis")


def test_seed_of_a_member_is_the_spawned_child_of_its_index():
    for i in (0, 1, 7, 123):
        child = np.random.SeedSequence(42).spawn(124)[i]
        assert run_seed(42, i) == int(child.generate_state(1, np.uint32)[0])
    assert len({run_seed(42, i) for i in range(1000)}) == 1000
    # the draws of one key do not depend on which other keys are dispersed
    a = draw_rng(5, 3, "orbit.raan_deg").random(4)
    b = draw_rng(5, 3, "orbit.raan_deg").random(4)
    assert np.array_equal(a, b) and not np.array_equal(a, draw_rng(5, 3, "orbit.argp_deg").random(4))


def test_toml_literal_round_trips_floats_exactly():
    import tomllib
    for v in (0.1, 1e-300, 45.08964882964724, -3, [1.5, 2.0], "conical", True, {"a": [1.0]}):
        assert tomllib.loads(f"v = {toml_literal(v)}")["v"] == v


def test_expectation_text():
    e = parse_expectation("pointing_error_rms_deg < 1 in 99 %")
    assert (e.metric, e.op, e.value, e.fraction) == ("pointing_error_rms_deg", "<", 1.0, 0.99)
    assert e.holds(0.5) and not e.holds(1.0) and not e.holds(float("nan"))
