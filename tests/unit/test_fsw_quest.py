"""QUEST and TRIAD against the Davenport q-method and the QUEST covariance.

References: Davenport's q-method (the eigenvector of K for its largest
eigenvalue, seed thesis 001 Eqs. 4.2–4.13, here solved independently
by numpy.linalg.eigh); Shuster & Oh 1981 for the covariance P_θθ, checked by the
normalised estimation error squared (NEES) over a Monte Carlo, whose mean must
lie in the two-sided 95 % χ² bounds for 3·N degrees of freedom.  Noise levels
are seed thesis 001 §6.1.3 (σ_mag = 1667 nT, σ_sun = 1°) on a 30 000 nT field.
"""
import numpy as np
import pytest
from scipy.stats import chi2

from firmware_sim.attitude import quest, triad, weights_from_sigma
from firmware_sim.mathutil import quat_error_body_rad, quat_from_rotvec, quat_to_dcm, unit


def davenport_q(b, r, a):
    """Independent q-method solution as Hamilton q_ib."""
    B = sum(ai * np.outer(bi, ri) for bi, ri, ai in zip(b, r, a))
    z = sum(ai * np.cross(bi, ri) for bi, ri, ai in zip(b, r, a))
    K = np.zeros((4, 4))
    K[:3, :3] = B + B.T - np.trace(B) * np.eye(3)
    K[:3, 3] = z
    K[3, :3] = z
    K[3, 3] = np.trace(B)
    w, v = np.linalg.eigh(K)
    q = v[:, -1]
    return np.array([q[3], q[0], q[1], q[2]]), w[-1]


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def test_quest_equals_davenport_noise_free_random():
    """Random attitudes, 2–4 observations, noise free: QUEST = q-method = truth
    within 1e-9 rad, loss 0 to round-off."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        q_true = random_quat(rng)
        n = rng.integers(2, 5)
        r = unit(rng.normal(size=(n, 3)))
        b = r @ quat_to_dcm(q_true)          # b_i = C_ibᵀ r_i
        a = rng.uniform(0.1, 10.0, n)
        res = quest(b, r, a)
        q_dav, lam = davenport_q(b, r, a)
        assert np.linalg.norm(quat_error_body_rad(res.q_ib, q_dav)) < 1e-9
        assert np.linalg.norm(quat_error_body_rad(res.q_ib, q_true)) < 1e-9
        assert abs(res.lambda_max - lam) < 1e-9 * a.sum()
        assert abs(res.loss) < 1e-10 * a.sum()


@pytest.mark.parametrize("axis", range(3))
@pytest.mark.parametrize("angle", [np.pi - 1e-2, np.pi - 1e-6, np.pi - 1e-9, np.pi])
def test_quest_near_180_deg_each_axis(axis, angle):
    """Rotations at and near 180° about each axis (where the Gibbs vector is
    singular): the sequential-rotation QUEST still equals the q-method to 1e-9 rad."""
    rng = np.random.default_rng(axis)
    q_true = quat_from_rotvec(np.eye(3)[axis] * angle)
    r = unit(rng.normal(size=(3, 3)))
    b = r @ quat_to_dcm(q_true)
    a = np.array([1.0, 2.0, 0.5])
    res = quest(b, r, a)
    q_dav, _ = davenport_q(b, r, a)
    assert np.linalg.norm(quat_error_body_rad(res.q_ib, q_dav)) < 1e-9
    assert np.linalg.norm(quat_error_body_rad(res.q_ib, q_true)) < 1e-9


def test_quest_loss_matches_wahba_definition_with_noise():
    """loss = ½ Σ a_i |b_i − A r_i|² at the optimum (Wahba 1965; seed thesis 001 Eq. 4.1)."""
    rng = np.random.default_rng(3)
    q_true = random_quat(rng)
    r = unit(rng.normal(size=(3, 3)))
    b = unit(r @ quat_to_dcm(q_true) + 0.02 * rng.normal(size=(3, 3)))
    a = np.array([3.0, 1.0, 2.0])
    res = quest(b, r, a)
    A = quat_to_dcm(res.q_ib).T
    wahba = 0.5 * sum(ai * np.sum((bi - A @ ri) ** 2) for bi, ri, ai in zip(b, r, a))
    assert res.loss == pytest.approx(wahba, rel=1e-9, abs=1e-14)


def _perturb(b, sigma, rng):
    """Unit vector with isotropic perpendicular noise σ per axis [rad]."""
    n = rng.normal(size=3) * sigma
    n -= (n @ b) * b
    return unit(b + n)


def test_quest_covariance_nees_monte_carlo():
    """NEES over 600 cases (magnetometer σ 1667 nT on 30 000 nT, per-axis vector
    noise then normalised; sun σ 1°) lies within the 95 % χ²(3·600) bounds."""
    rng = np.random.default_rng(2026)
    n_mc = 600
    sig_mag = 1667.0 / 30000.0
    sig_sun = np.radians(1.0)
    w = weights_from_sigma([sig_mag, sig_sun])
    nees = []
    for _ in range(n_mc):
        q_true = random_quat(rng)
        r_mag, r_sun = unit(rng.normal(size=3)), unit(rng.normal(size=3))
        C = quat_to_dcm(q_true)
        b_mag = unit(30000.0 * (C.T @ r_mag) + rng.normal(size=3) * 1667.0)
        b_sun = _perturb(C.T @ r_sun, sig_sun, rng)
        res = quest(np.array([b_mag, b_sun]), np.array([r_mag, r_sun]), w)
        e = quat_error_body_rad(res.q_ib, q_true)
        nees.append(e @ np.linalg.solve(res.cov_rad2, e))
    lo, hi = chi2.ppf([0.025, 0.975], 3 * n_mc) / n_mc
    assert lo < np.mean(nees) < hi


def test_triad_exact_first_vector():
    """TRIAD maps b1 exactly onto r1 and recovers a noise-free attitude
    (Black 1964)."""
    rng = np.random.default_rng(5)
    q_true = random_quat(rng)
    r = unit(rng.normal(size=(2, 3)))
    b = r @ quat_to_dcm(q_true)
    q = triad(b[0], r[0], b[1], r[1])
    assert np.linalg.norm(quat_error_body_rad(q, q_true)) < 1e-12
    b2n = unit(b[1] + np.array([0.01, -0.02, 0.005]))
    q = triad(b[0], r[0], b2n, r[1])
    assert np.allclose(quat_to_dcm(q) @ b[0], r[0], atol=1e-12)
    with pytest.raises(ValueError):
        triad(b[0], r[0], 2 * b[0], r[1])
