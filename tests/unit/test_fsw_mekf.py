"""Multiplicative EKF for attitude and gyro bias.

References: Markley & Crassidis 2014 ch. 6 (MEKF; Farrenkopf's gyro model):
the truth is simulated here with that exact gyro model (angle random
walk σ_v, bias random walk σ_u) and the QUEST measurement model (Shuster & Oh
1981); consistency is judged by χ² bounds on the NEES averaged over a Monte
Carlo (6 dof per run) and the time-averaged NIS (3 dof per update).  Sensor
noise: seed thesis 001 §6.1.3 (σ_sun = 1°, σ_mag = 1667 nT on 30 000 nT).
"""
import numpy as np
import pytest
from scipy.stats import chi2

from firmware_sim.attitude import quest, weights_from_sigma
from firmware_sim.attitude.mekf import (MekfSpec, MekfState, propagate, update_attitude,
                                        update_vector)
from firmware_sim.mathutil import (quat_error_body_rad, quat_from_rotvec, quat_mul,
                                   quat_normalize, quat_to_dcm, unit)

SPEC = MekfSpec(sigma_v_rad_sqrts=1e-4, sigma_u_rad_s1p5=1e-6)
SIG_SUN = np.radians(1.0)
SIG_MAG = 1667.0 / 30000.0
R_SUN = unit(np.array([0.3, 0.9, 0.2]))
R_MAG = unit(np.array([-0.5, 0.2, 0.8]))
DT = 0.1


def _vec_meas(q, r, sigma, rng):
    b = quat_to_dcm(q).T @ r
    n = rng.normal(size=3) * sigma
    return unit(b + n - (n @ b) * b)


def _run(rng, q0_err_rad, bias0_err, t_end, sun_until=None, use_quest=False):
    """Simulate truth + gyro + 1 Hz sun/mag and run the MEKF; returns the final
    errors, P, per-epoch NEES list and NIS list."""
    q_true = quat_normalize(rng.normal(size=4))
    w_true = np.radians([0.5, -0.3, 0.2])
    beta = np.radians([0.05, -0.08, 0.03])
    q_est = quat_mul(q_true, quat_from_rotvec(q0_err_rad))
    st = MekfState.initial(0.0, q_est, beta + bias0_err,
                           max(np.linalg.norm(q0_err_rad) / np.sqrt(3) * 1.5, 1e-3),
                           max(np.linalg.norm(bias0_err) / np.sqrt(3) * 1.5, 1e-5))
    nees, nis = [], []
    steps = int(round(t_end / DT))
    for k in range(1, steps + 1):
        # gyro sample over the step (Farrenkopf model, discrete form)
        beta_next = beta + SPEC.sigma_u_rad_s1p5 * np.sqrt(DT) * rng.normal(size=3)
        w_meas = (w_true + 0.5 * (beta + beta_next)
                  + np.sqrt(SPEC.sigma_v_rad_sqrts ** 2 / DT
                            + SPEC.sigma_u_rad_s1p5 ** 2 * DT / 12.0) * rng.normal(size=3))
        beta = beta_next
        q_true = quat_normalize(quat_mul(q_true, quat_from_rotvec(w_true * DT)))
        propagate(SPEC, st, w_meas, DT)
        if k % 10 == 0:
            sunlit = sun_until is None or k * DT <= sun_until
            b_mag = _vec_meas(q_true, R_MAG, SIG_MAG, rng)
            if use_quest and sunlit:
                b_sun = _vec_meas(q_true, R_SUN, SIG_SUN, rng)
                res = quest(np.array([b_mag, b_sun]), np.array([R_MAG, R_SUN]),
                            weights_from_sigma([SIG_MAG, SIG_SUN]))
                nis.append(update_attitude(st, res.q_ib, res.cov_rad2).nis)
            else:
                nis.append(update_vector(st, b_mag, R_MAG, SIG_MAG).nis)
                if sunlit:
                    nis.append(update_vector(st, _vec_meas(q_true, R_SUN, SIG_SUN, rng),
                                             R_SUN, SIG_SUN).nis)
            e = np.concatenate([quat_error_body_rad(st.q_ib, q_true), beta - st.bias_radps])
            nees.append(e @ np.linalg.solve(st.P, e))
    e_att = quat_error_body_rad(st.q_ib, q_true)
    return e_att, beta - st.bias_radps, st.P, np.array(nees), np.array(nis)


def test_mekf_nees_nis_monte_carlo():
    """25 runs × 200 s from small initial errors drawn from P₀: mean NEES at
    t = 100, 200 s within 99 % χ²(6·25)/25 bounds; NIS of all vector updates
    within its 99 % χ² bounds with 2 dof each: a unit-vector innovation lies in
    the plane ⊥ b, so R = σ²I₃ leaves one direction unexcited (Shuster 1990,
    "Kalman filtering of spacecraft attitude and the QUEST model")."""
    n_mc = 25
    nees_runs, nis_all = [], []
    for run in range(n_mc):
        rng = np.random.default_rng(500 + run)
        e0 = np.radians(0.5) * rng.normal(size=3) / 1.5
        b0 = np.radians(0.005) * rng.normal(size=3) / 1.5
        _, _, _, nees, nis = _run(rng, e0, b0, 200.0)
        nees_runs.append(nees)
        nis_all.append(nis)
    nees_runs = np.array(nees_runs)
    lo, hi = chi2.ppf([0.005, 0.995], 6 * n_mc) / n_mc
    # P₀ was inflated ×1.5 over the true spread: judge after the start-up
    for idx in (99, 199):
        assert lo < nees_runs[:, idx].mean() < hi, idx
    nis_all = np.concatenate(nis_all)
    m = nis_all.size
    lo, hi = chi2.ppf([0.005, 0.995], 2 * m) / m
    assert lo < nis_all.mean() < hi


def test_mekf_converges_from_25deg_and_wrong_bias_then_eclipse():
    """25° initial attitude error and a 0.1°/s bias error converge within 300 s
    to < 1.5° attitude and < 0.005°/s bias error; then 600 s of eclipse (gyro
    and magnetometer only) keep the error within 3σ of the filter covariance."""
    rng = np.random.default_rng(99)
    e0 = np.radians(25.0) * unit(np.array([1.0, -2.0, 0.5]))
    b0 = np.radians(0.1) * unit(np.array([-1.0, 0.3, 0.7]))
    e_att, e_b, P, _, _ = _run(rng, e0, b0, 300.0)
    assert np.degrees(np.linalg.norm(e_att)) < 1.5
    assert np.degrees(np.linalg.norm(e_b)) < 0.005
    rng = np.random.default_rng(100)
    e_att, e_b, P, nees, _ = _run(rng, e0, b0, 900.0, sun_until=300.0)
    sig = np.sqrt(np.diag(P))
    assert np.all(np.abs(e_att) < 3 * sig[:3])
    assert np.all(np.abs(e_b) < 3 * sig[3:])


def test_mekf_with_quest_measurements():
    """QUEST (q, P_θθ) as the measurement: converges from 20° and NEES of the
    last 100 s averages within 6 dof·[0.3, 2] (single run, correlated samples)."""
    rng = np.random.default_rng(7)
    e0 = np.radians(20.0) * unit(np.array([0.2, 1.0, -0.4]))
    e_att, e_b, P, nees, nis = _run(rng, e0, np.zeros(3), 400.0, use_quest=True)
    assert np.degrees(np.linalg.norm(e_att)) < 1.5
    assert 0.3 * 6 < nees[-100:].mean() < 2.0 * 6
