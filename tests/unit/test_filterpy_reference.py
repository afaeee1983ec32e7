"""The compiled orbit EKF and attitude MEKF checked step by step against filterpy, and the UKF against the EKF.

Reference: filterpy (Labbe), an independent implementation of the Kalman filter
algebra: its ExtendedKalmanFilter does the covariance propagation P ← Φ P Φᵀ + Q and
the Joseph-form update, given Φ, Q, H and R that this file builds on its own:

- orbit EKF (seed thesis 000 Eqs. 14–19): Φ = exp(F Δt) and the Van Loan Q_d
  computed exactly with scipy's matrix exponential, F = [[0, I], [A, 0]] with A the
  central-difference Jacobian of the two-body + J2 + J3 acceleration (not the
  filter's closed-form gradient), the state propagated with scipy's DOP853 at
  rtol 1e-13 (not the filter's RK4);
- MEKF (Markley & Crassidis 2014 ch. 6): Φ = exp(F Δt) by scipy, Farrenkopf's
  discrete Q_d, quaternions composed with scipy.spatial.transform.Rotation.

The compiled filters use second-order Φ and an O(Δt³) Q_d, so the tolerances are the
size of the terms they drop (stated at each assertion); an error in an index, a sign
or a transpose is orders of magnitude larger.
"""
import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from firmware_sim.attitude.mekf import MekfSpec, MekfState, propagate, update_vector
from firmware_sim.orbit import ekf
from firmware_sim.orbit.models import ForceModelSpec, gravity_accel, orbit_rhs
from firmware_sim.orbit.ukf import (OrbitUkfSpec, OrbitUkfState, predict as ukf_predict, select_orbit_filter,
                                    update_gps as ukf_update)

# seed 000's B5.3 start, roughly: 210 km, 51.6°
R0 = np.array([6588.0e3, 0.0, 0.0])
V0 = np.array([0.0, 4.80e3, 6.06e3])
# J2 + J3 only, no drag: the model whose gradient the EKF's A is (firmware_sim.orbit.models.gravity_gradient)
FORCE = ForceModelSpec(zonal_degree=3, drag=False)


def _assert_cov_close(P, P_ref, tol):
    """|ΔP_ij| ≤ tol √(P_ii P_jj): each element against the scale of its row and column,
    since a near-zero cross term carries no relative precision of its own."""
    d = np.sqrt(np.diag(P_ref))
    np.testing.assert_array_less(np.abs(P - P_ref), tol * np.outer(d, d) + 1e-300)


def _jacobian_fd(r, p, h_m=1.0):
    """∂a/∂r by central differences (error ~ h² ∂³a, 1e-17 s⁻² at h = 1 m)."""
    A = np.zeros((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h_m
        A[:, j] = (gravity_accel(r + e, p) - gravity_accel(r - e, p)) / (2 * h_m)
    return A


def _phi_q_exact(A, q, dt):
    """Φ = exp(F Δt) and Van Loan's Q_d = ∫ Φ G Q Gᵀ Φᵀ, exactly (scipy expm)."""
    F = np.zeros((6, 6))
    F[:3, 3:] = np.eye(3)
    F[3:, :3] = A
    GQG = np.zeros((6, 6))
    GQG[3:, 3:] = q * q * np.eye(3)
    M = np.zeros((12, 12))
    M[:6, :6] = -F
    M[:6, 6:] = GQG
    M[6:, 6:] = F.T
    E = expm(M * dt)
    Phi = E[6:, 6:].T
    return Phi, Phi @ E[:6, 6:]


def _propagate_exact(x, p, dt):
    sol = solve_ivp(lambda t, y: orbit_rhs(y, p, 0.0), (0.0, dt), x, method="DOP853", rtol=1e-13, atol=1e-9)
    return sol.y[:, -1]


def test_orbit_ekf_matches_filterpy_step_by_step():
    spec = ekf.OrbitEkfSpec(force=FORCE)
    p = FORCE.packed
    P0 = np.diag([5.0 ** 2] * 3 + [0.05 ** 2] * 3)
    st = ekf.OrbitEkfState(0.0, np.concatenate([R0, V0]), P0.copy())
    ref = ExtendedKalmanFilter(dim_x=6, dim_z=6)
    ref.x = st.x.copy()
    ref.P = P0.copy()
    ref.R = spec.R.copy()
    rng = np.random.default_rng(17)
    dt = 0.1
    truth = st.x.copy()
    for k in range(1, 301):
        A = _jacobian_fd(ref.x[:3], p)
        ref.F, ref.Q = _phi_q_exact(A, spec.q_sqrt_m_s1p5, dt)
        x_prev = ref.x.copy()
        ref.predict()                      # P ← Φ P Φᵀ + Q (filterpy); its linear x = Φ x is replaced:
        ref.x = _propagate_exact(x_prev, p, dt)
        ekf.predict(spec, st, dt)
        truth = _propagate_exact(truth, p, dt)
        # RK4 at 0.1 s against DOP853: local error ~ (Δt)^5 x^(5), below 1e-8 m after 300 steps
        np.testing.assert_allclose(st.x, ref.x, rtol=0, atol=1e-6)
        # the dropped terms: Φ's F³Δt³/6 ~ (1.2e-6 s⁻²)·Δt³ relative, Q_d's A q² Δt⁴: 1e-7 relative at most
        _assert_cov_close(st.P, ref.P, 1e-6)
        if k % 10 == 0:                    # a 1 Hz fix
            z = truth + rng.normal(size=6) * np.sqrt(np.diag(spec.R))
            upd = ekf.update_gps(spec, st, z[:3], z[3:])
            ref.update(z, HJacobian=lambda x: np.eye(6), Hx=lambda x: x, R=spec.R)
            np.testing.assert_allclose(upd.innovation, ref.y, rtol=0, atol=1e-6)
            _assert_cov_close(upd.S, ref.S, 1e-6)
            np.testing.assert_allclose(st.x, ref.x, rtol=0, atol=1e-6)
            _assert_cov_close(st.P, ref.P, 1e-6)
    # the filter did something: the covariance shrank from P0 to the steady GPS-driven size
    assert st.P[0, 0] < 0.5 * P0[0, 0]


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rot(q_wxyz):
    return Rotation.from_quat([q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]])


def _wxyz(rot):
    x, y, z, w = rot.as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def _farrenkopf_qd(sv, su, dt):
    """Markley & Crassidis 2014 Eq. 6.93 (the ω-free discrete gyro noise)."""
    Q = np.zeros((6, 6))
    Q[:3, :3] = (sv ** 2 * dt + su ** 2 * dt ** 3 / 3.0) * np.eye(3)
    Q[:3, 3:] = Q[3:, :3] = -0.5 * su ** 2 * dt ** 2 * np.eye(3)
    Q[3:, 3:] = su ** 2 * dt * np.eye(3)
    return Q


def test_mekf_matches_filterpy_step_by_step():
    spec = MekfSpec(sigma_v_rad_sqrts=1e-4, sigma_u_rad_s1p5=1e-6)
    q0 = _wxyz(Rotation.from_rotvec([0.3, -0.2, 0.5]))
    b0 = np.array([1e-4, -2e-4, 5e-5])
    st = MekfState.initial(0.0, q0, b0, np.radians(2.0), 1e-3)
    ref = ExtendedKalmanFilter(dim_x=6, dim_z=3)
    ref.P = st.P.copy()
    q_ref, b_ref = q0.copy(), b0.copy()
    refs = (np.array([0.3, 0.9, 0.2]) / np.linalg.norm([0.3, 0.9, 0.2]),
            np.array([-0.5, 0.2, 0.8]) / np.linalg.norm([-0.5, 0.2, 0.8]))
    sigma = np.radians(1.0)
    rng = np.random.default_rng(3)
    dt = 0.1
    for k in range(1, 201):
        w_meas = np.array([1e-3, -2e-3, 1.5e-3]) + rng.normal(size=3) * 1e-5
        w = w_meas - b_ref
        F = np.zeros((6, 6))
        F[:3, :3] = -_skew(w)
        F[:3, 3:] = -np.eye(3)
        ref.F = expm(F * dt)
        ref.Q = _farrenkopf_qd(spec.sigma_v_rad_sqrts, spec.sigma_u_rad_s1p5, dt)
        ref.x = np.zeros(6)
        ref.predict()
        q_ref = _wxyz(_rot(q_ref) * Rotation.from_rotvec(w * dt))
        propagate(spec, st, w_meas, dt)
        np.testing.assert_allclose(st.q_ib * np.sign(st.q_ib[0]), q_ref, rtol=0, atol=1e-8)
        # exp(F Δt) to second order: the dropped F³Δt³/6 is ~ |ω|²Δt³, 1e-9 of the Δt term
        _assert_cov_close(st.P, ref.P, 1e-7)
        if k % 5 == 0:
            for r in refs:
                b = _rot(q_ref).as_matrix().T @ r + rng.normal(size=3) * sigma
                b /= np.linalg.norm(b)
                C = _rot(q_ref).as_matrix()
                ref.x = np.zeros(6)
                ref.update(b, HJacobian=lambda x: np.hstack([_skew(C.T @ r), np.zeros((3, 3))]),
                           Hx=lambda x: C.T @ r, R=sigma ** 2 * np.eye(3))
                dx = ref.x.copy()
                # the multiplicative reset q ⊗ [1, δθ/2] normalised, β + δβ (Markley & Crassidis ch. 6)
                dq = np.array([1.0, *(0.5 * dx[:3])])
                q_ref = _wxyz(_rot(q_ref) * _rot(dq / np.linalg.norm(dq)))
                b_ref = b_ref + dx[3:]
                upd = update_vector(st, b, r, sigma)
                # after the first update the two gains differ by P's 1e-7: corrections of
                # up to 1e-2 rad and 1e-4 rad/s then differ by 1e-9 rad and 1e-11 rad/s
                np.testing.assert_allclose(upd.innovation, ref.y, rtol=0, atol=1e-8)
                np.testing.assert_allclose(st.q_ib * np.sign(st.q_ib[0]), q_ref, rtol=0, atol=1e-8)
                np.testing.assert_allclose(st.bias_radps, b_ref, rtol=0, atol=1e-10)
                _assert_cov_close(st.P, ref.P, 1e-7)
    assert st.P[0, 0] < (np.radians(2.0) ** 2) * 0.1


def test_ukf_tracks_the_ekf_on_the_same_fixes():
    """On a near-linear problem (GPS-sized covariance, 1 s steps) the unscented and the
    linearised filter must agree to far below the GPS noise: the UKF's sigma points at
    √6 σ ≈ 25 m see the gravity's curvature only as ∂²a/∂r² σ² ~ 1e-12 m/s²."""
    spec_e = ekf.OrbitEkfSpec(force=FORCE)
    spec_u = OrbitUkfSpec(force=FORCE)
    sr, sv = np.sqrt(spec_e.R[0, 0]), np.sqrt(spec_e.R[3, 3])
    e = ekf.OrbitEkfState.initial(0.0, R0, V0, sr, sv)
    u = OrbitUkfState.initial(spec_u, 0.0, R0, V0, sr, sv)
    rng = np.random.default_rng(5)
    truth = np.concatenate([R0, V0])
    for _ in range(200):
        truth = _propagate_exact(truth, FORCE.packed, 1.0)
        ekf.predict(spec_e, e, 1.0)
        ukf_predict(spec_u, u, 1.0)
        _assert_cov_close(u.P, e.P, 1e-4)
        z = truth + rng.normal(size=6) * np.sqrt(np.diag(spec_e.R))
        ue = ekf.update_gps(spec_e, e, z[:3], z[3:])
        uu = ukf_update(spec_u, u, z[:3], z[3:])
        np.testing.assert_allclose(uu.nis, ue.nis, rtol=1e-3)
        np.testing.assert_allclose(u.x[:3], e.x[:3], rtol=0, atol=1e-3)     # 1 mm against σ_r = 7 m
    assert u.t_s == pytest.approx(200.0)


def test_ukf_with_thrust_and_mass_follows_the_ekf_model():
    """The thrust and the wet mass enter the UKF as they enter the EKF (predict's
    thrust_t_N along T̂ and mass_kg): the same mean to well below the thrust's effect."""
    force = ForceModelSpec()
    spec_e, spec_u = ekf.OrbitEkfSpec(force=force), OrbitUkfSpec(force=force)
    e = ekf.OrbitEkfState.initial(0.0, R0, V0, 5.0, 0.05)
    u = OrbitUkfState.initial(spec_u, 0.0, R0, V0, 5.0, 0.05)
    e_free = ekf.OrbitEkfState.initial(0.0, R0, V0, 5.0, 0.05)
    for _ in range(600):
        ekf.predict(spec_e, e, 1.0, thrust_t_N=1e-3, mass_kg=3.5)
        ukf_predict(spec_u, u, 1.0, thrust_t_N=1e-3, mass_kg=3.5)
        ekf.predict(spec_e, e_free, 1.0)
    moved = np.linalg.norm(e.x[:3] - e_free.x[:3])
    assert moved > 10.0                                  # 1 mN on 3.5 kg over 600 s: ~50 m
    assert np.linalg.norm(u.x[:3] - e.x[:3]) < 1e-4 * moved


def test_select_orbit_filter_names_the_choices():
    # the EKF's own functions, looked up at each call (a replacement of ekf.predict reaches it)
    f = select_orbit_filter("ekf")
    r, v = np.array([6778137.0, 0.0, 0.0]), np.array([0.0, 7668.6, 0.0])
    a, b = ekf.OrbitEkfState.initial(0.0, r, v, 5.0, 0.05), ekf.OrbitEkfState.initial(0.0, r, v, 5.0, 0.05)
    spec = ekf.OrbitEkfSpec()
    f.predict(spec, a, 1.0)
    ekf.predict(spec, b, 1.0)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)
    assert f.update_gps(spec, a, r, v).nis == ekf.update_gps(spec, b, r, v).nis
    assert select_orbit_filter("ukf").predict is ukf_predict
    with pytest.raises(ValueError, match="fsw.orbit_filter"):
        select_orbit_filter("particle")
