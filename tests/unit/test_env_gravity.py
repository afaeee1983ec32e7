"""Gravity: zonal J2..J6 (seed thesis 000), JGM-3 spherical harmonics, gravity gradient.

References are named per test: seed extract 000 (§2.2 closed-form J2..J6
accelerations, §5 Eq. 4 energy and its derived value for the B5.3 elements, §6.2
derived J2 nodal rate -5.479 deg/day, §7 initial state), Vallado 4th ed. eq. 9-41
(secular J2 nodal rate), an independent spherical-harmonic evaluator in this file
(scipy.special.lpmv, spherical partial derivatives), Tapley et al. 1996 (JGM-3) and
Lemoine et al. 1998 (EGM96) low-degree coefficients, and analytic torques.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import lpmv

from plant.constants import GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M
from plant.environment import gravity as gr

MU = GM_EARTH_M3PS2
RE = R_EQ_EGM96_M
J = np.array(J_ZONAL_EGM96)

# seed extract 000 §7: Phase II (B5.3) initial osculating elements
A0, E0 = 6603.1e3, 0.0022
I0, RAAN0, ARGP0, NU0 = np.radians([51.6274, 352.6165, 76.1464, 323.6898])


def _oe2rv(a, e, i, raan, argp, nu, mu=MU):
    """Classical elements -> (r, v) (Vallado 4th ed. Algorithm 10)."""
    p = a * (1 - e * e)
    r_pqw = p / (1 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pqw = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])

    def rot3(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])

    def rot1(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])

    q = rot3(raan) @ rot1(i) @ rot3(argp)
    return q @ r_pqw, q @ v_pqw


R0, V0 = _oe2rv(A0, E0, I0, RAAN0, ARGP0, NU0)


def _random_points(n, seed, r_lo=6.5e6, r_hi=4.2e7):
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u * rng.uniform(r_lo, r_hi, size=(n, 1))


def _propagate_zonal(t_end_s, t_eval, j=J):
    out = np.empty(3)

    def rhs(_t, y):
        gr.accel_zonal_kernel(y[0], y[1], y[2], MU, RE, j, out)
        return np.concatenate([y[3:], out])

    return solve_ivp(rhs, (0.0, t_end_s), np.concatenate([R0, V0]), method="DOP853",
                     rtol=1e-12, atol=1e-6, t_eval=t_eval)


# --- zonal model -----------------------------------------------------------------------------

def test_seed000_initial_state_and_energy():
    """The B5.3 elements give r = [5356.261, 1948.983, 3310.326] km, v = [-4.476052,
    4.317133, 4.680555] km/s and E = -30.19019 km^2/s^2 with J2..J6 (seed extract 000
    §7 and §5 [derived]; Kepler -mu/2a = -30.18283 km^2/s^2)."""
    assert R0 / 1e3 == pytest.approx([5356.261, 1948.983, 3310.326], abs=1e-3)
    assert V0 / 1e3 == pytest.approx([-4.476052, 4.317133, 4.680555], abs=1e-6)
    e_t = gr.specific_energy_zonal(R0, V0)
    assert e_t / 1e6 == pytest.approx(-30.19019, abs=1e-5)
    assert gr.specific_energy_zonal(R0, V0, j=np.zeros(7)) / 1e6 == pytest.approx(-MU / (2 * A0) / 1e6, abs=1e-9)


def test_zonal_matches_seed_closed_forms():
    """The recursive kernel equals the closed-form J2..J6 accelerations of seed extract
    000 §2.2 (sympy-derived a = grad U, Vallado 4th ed. §8.7) to 1e-14 relative."""
    rng = np.random.default_rng(np.random.SeedSequence(11))
    for p in _random_points(50, 12):
        x, y, z = p
        r = np.linalg.norm(p)
        j2, j3, j4, j5, j6 = J[2:7] * rng.uniform(0.5, 2.0, 5)
        jj = np.array([0, 0, j2, j3, j4, j5, j6])
        R = RE
        a = -MU * p / r**3
        a = a + 1.5 * j2 * MU * R**2 / r**7 * np.array([x * (5 * z**2 - r**2), y * (5 * z**2 - r**2), z * (5 * z**2 - 3 * r**2)])
        a = a + np.array([2.5 * j3 * MU * R**3 * x * z * (7 * z**2 - 3 * r**2) / r**9,
                          2.5 * j3 * MU * R**3 * y * z * (7 * z**2 - 3 * r**2) / r**9,
                          0.5 * j3 * MU * R**3 * (3 * r**4 - 30 * r**2 * z**2 + 35 * z**4) / r**9])
        k4 = (r**4 - 14 * r**2 * z**2 + 21 * z**4)
        a = a + np.array([15 / 8 * j4 * MU * R**4 * x * k4 / r**11, 15 / 8 * j4 * MU * R**4 * y * k4 / r**11,
                          5 / 8 * j4 * MU * R**4 * z * (15 * r**4 - 70 * r**2 * z**2 + 63 * z**4) / r**11])
        k5 = (5 * r**4 - 30 * r**2 * z**2 + 33 * z**4)
        a = a + np.array([21 / 8 * j5 * MU * R**5 * x * z * k5 / r**13, 21 / 8 * j5 * MU * R**5 * y * z * k5 / r**13,
                          3 / 8 * j5 * MU * R**5 * (-5 * r**6 + 105 * r**4 * z**2 - 315 * r**2 * z**4 + 231 * z**6) / r**13])
        k6 = (-5 * r**6 + 135 * r**4 * z**2 - 495 * r**2 * z**4 + 429 * z**6)
        a = a + np.array([7 / 16 * j6 * MU * R**6 * x * k6 / r**15, 7 / 16 * j6 * MU * R**6 * y * k6 / r**15,
                          7 / 16 * j6 * MU * R**6 * z * (-35 * r**6 + 315 * r**4 * z**2 - 693 * r**2 * z**4 + 429 * z**6) / r**15])
        got = gr.accel_zonal(p, MU, RE, jj)
        assert np.linalg.norm(got - a) < 1e-14 * np.linalg.norm(a)
        # the perturbing part alone, to 1e-10 of its own scale (the bound is set by
        # subtracting the point mass, 1e-5 of the total at GEO)
        pert = a + MU * p / r**3
        assert np.linalg.norm((got + MU * p / r**3) - pert) < 1e-10 * np.linalg.norm(pert)


def test_zonal_acceleration_is_gradient_of_potential():
    """a = grad U (central differences, h = 1 m; truncation ~1e-12 relative)."""
    for p in _random_points(10, 13):
        g = np.array([(gr.potential_zonal(p + e) - gr.potential_zonal(p - e)) / 2.0 for e in np.eye(3)])
        a = gr.accel_zonal(p)
        assert np.linalg.norm(g - a) < 1e-8 * np.linalg.norm(a)


def test_energy_conserved_one_day_dop853():
    """Two-body + J2..J6: E of seed thesis 000 Eq. 4 is an exact integral; over one
    day with DOP853 at rtol 1e-12 its relative drift stays below 1e-9 (measured ~3e-12)."""
    t = np.linspace(0.0, 86400.0, 289)
    sol = _propagate_zonal(86400.0, t)
    assert sol.success
    e = gr.specific_energy_zonal(sol.y[:3].T, sol.y[3:].T)
    assert np.max(np.abs(e - e[0])) < 1e-9 * abs(e[0])


def _raan(r, v):
    h = np.cross(r, v)
    return np.arctan2(h[..., 0], -h[..., 1])


def test_nodal_regression_seed000_phase2():
    """Seed extract 000 §6.2 [derived]: J2 secular nodal rate -5.479 deg/day for the
    B5.3 orbit, i.e. dRAAN/dt = -3/2 n J2 (R/p)^2 cos i (Vallado 4th ed. eq. 9-41) from
    the osculating a, e, i. Check the formula, and that the propagated J2..J6 orbit's
    mean rate (least-squares line through the osculating RAAN over one day, which
    averages the short-period terms) agrees within 0.01 deg/day (measured -5.4829)."""
    n = math.sqrt(MU / A0**3)
    p = A0 * (1 - E0**2)
    rate_secular = -1.5 * n * J[2] * (RE / p) ** 2 * math.cos(I0)
    assert math.degrees(rate_secular) * 86400.0 == pytest.approx(-5.479, abs=0.01)

    t = np.arange(0.0, 86400.0 + 1.0, 30.0)
    sol = _propagate_zonal(86400.0, t)
    raan = np.unwrap(_raan(sol.y[:3].T, sol.y[3:].T))
    rate_fit = np.polyfit(t, raan, 1)[0]
    assert math.degrees(rate_fit) * 86400.0 == pytest.approx(-5.479, abs=0.01)


# --- spherical harmonics ---------------------------------------------------------------------

def _zonal_field(j):
    n_max = len(j) - 1
    cb = np.zeros((n_max + 1, n_max + 1))
    cb[0, 0] = 1.0
    for n in range(2, n_max + 1):
        cb[n, 0] = -j[n] / math.sqrt(2 * n + 1)
    return gr.GravityFieldSH.from_normalised("zonal", MU, RE, cb, np.zeros_like(cb))


def test_sh_reduces_to_zonal():
    """With only Cbar_n0 = -J_n / sqrt(2n+1) set, the SH field equals the zonal model
    (same potential, seed thesis 000 Eq. 4) to 1e-14 relative (acceleration and potential)."""
    field = _zonal_field(J)
    pts = np.vstack([_random_points(200, 21), [[0.0, 0.0, 7e6], [0.0, 0.0, -7e6]]])
    a_sh = gr.accel_sh(pts, field)
    a_z = gr.accel_zonal(pts)
    rel = np.linalg.norm(a_sh - a_z, axis=1) / np.linalg.norm(a_z, axis=1)
    assert rel.max() < 1e-14
    u_sh = gr.potential_sh(pts, field)
    u_z = gr.potential_zonal(pts)
    assert np.max(np.abs(u_sh - u_z) / np.abs(u_z)) < 1e-14


def _independent_sh(p, field):
    """Straightforward SH evaluation: P_nm from scipy.special.lpmv with the
    Condon-Shortley phase removed, explicit normalisation, and the acceleration from
    the spherical partials dU/dr, dU/dphi, dU/dlambda (Vallado 4th ed. eq. 8-30ff.)."""
    x, y, z = p
    r = np.linalg.norm(p)
    phi = math.asin(z / r)
    lam = math.atan2(y, x)
    s, c = math.sin(phi), math.cos(phi)
    du_dr = du_dphi = du_dlam = 0.0
    u = 0.0
    for n in range(field.n_max + 1):
        rn = (field.r_eq / r) ** n
        for m in range(n + 1):
            norm = math.sqrt((2 - (m == 0)) * (2 * n + 1) * math.factorial(n - m) / math.factorial(n + m))
            pnm = (-1) ** m * lpmv(m, n, s)
            pn1m = (-1) ** m * lpmv(m, n - 1, s) if n >= 1 else 0.0
            # (x^2 - 1) dP/dx = n x P_n^m - (n + m) P_{n-1}^m,  d/dphi = cos(phi) d/dx
            dpnm_dphi = -(n * s * pnm - (n + m) * pn1m) / c
            cb, sb = field.c_bar[n, m], field.s_bar[n, m]
            trig = cb * math.cos(m * lam) + sb * math.sin(m * lam)
            dtrig = m * (-cb * math.sin(m * lam) + sb * math.cos(m * lam))
            u += rn * norm * pnm * trig
            du_dr += -(n + 1) * rn * norm * pnm * trig
            du_dphi += rn * norm * dpnm_dphi * trig
            du_dlam += rn * norm * pnm * dtrig
    k = field.mu / r
    u *= k
    a_r = k / r * du_dr
    a_phi = k / r * du_dphi
    a_lam = k / (r * c) * du_dlam
    e_r = np.array([c * math.cos(lam), c * math.sin(lam), s])
    e_phi = np.array([-s * math.cos(lam), -s * math.sin(lam), c])
    e_lam = np.array([-math.sin(lam), math.cos(lam), 0.0])
    return a_r * e_r + a_phi * e_phi + a_lam * e_lam, u


def test_sh_matches_independent_evaluator():
    """JGM-3 20x20 at random points from LEO to GEO: acceleration to 1e-12 relative
    of the total and 1e-9 relative of the non-central part, potential to 1e-13,
    against the independent evaluator above."""
    field = gr.load_jgm3(20)
    for p in _random_points(40, 31, r_lo=6.55e6):
        a_ref, u_ref = _independent_sh(p, field)
        a = gr.accel_sh(p, field)
        assert np.linalg.norm(a - a_ref) < 1e-12 * np.linalg.norm(a_ref)
        a_pm = -MU * p / np.linalg.norm(p) ** 3
        assert np.linalg.norm(a - a_ref) < 1e-9 * np.linalg.norm(a_ref - a_pm)
        assert gr.potential_sh(p, field) == pytest.approx(u_ref, rel=1e-13)


def test_sh_regular_at_the_poles():
    """The Cunningham recursion has no 1/cos(phi): at the pole the acceleration equals
    the limit approached along a meridian (1e-12 rad, 7 um, off the pole) to 1e-13
    relative plus the physical change over that step (gravity gradient <= 3 mu/r^3 dx)."""
    field = gr.load_jgm3(20)
    r = 7.0e6
    a_pole = gr.accel_sh(np.array([0.0, 0.0, r]), field)
    eps = 1e-12
    a_near = gr.accel_sh(np.array([r * math.sin(eps), 0.0, r * math.cos(eps)]), field)
    assert np.all(np.isfinite(a_pole))
    assert np.linalg.norm(a_pole - a_near) < 1e-13 * np.linalg.norm(a_pole) + 3 * MU / r**3 * r * eps


def test_jgm3_file_low_degree_values():
    """Shipped coefficients: Cbar20 = -4.84165374886e-4, Cbar22 = 2.43926074866e-6,
    Sbar22 = -1.40026639759e-6 (JGM-3, Tapley et al. 1996); J2 = -sqrt(5) Cbar20
    agrees with EGM96's J2 = 1.08262668e-3 (Lemoine et al. 1998) to 2e-8 relative."""
    f = gr.load_jgm3(20)
    assert f.n_max == 20 and f.c_bar[0, 0] == 1.0
    assert f.c_bar[2, 0] == pytest.approx(-4.84165374886e-4, rel=1e-11)
    assert f.c_bar[2, 2] == pytest.approx(2.43926074866e-6, rel=1e-10)
    assert f.s_bar[2, 2] == pytest.approx(-1.40026639759e-6, rel=1e-10)
    assert -math.sqrt(5.0) * f.c_bar[2, 0] == pytest.approx(J[2], rel=2e-8)
    assert f.c_bar[20, 20] == pytest.approx(4.04458409553090e-09, rel=1e-14)
    assert np.count_nonzero(f.c_bar) == 1 + 228       # C00 and the 228 records n = 2..20


@pytest.mark.parametrize("n, m, c_egm96, s_egm96", [
    # EGM96 fully normalised tide-free coefficients (Lemoine et al. 1998, NASA/TP-1998-206861)
    (3, 1, 0.202998882184e-05, 0.248513158716e-06),
    (5, 5, 0.174971983203e-06, -0.669384278219e-06),
    (8, 8, -0.124092493016e-06, 0.120533165603e-06),
    (10, 10, 0.100538634409e-06, -0.240148449520e-07),
    (12, 6, 0.341523275208e-08, 0.391765484449e-07),
    (12, 12, -0.249532607390e-08, -0.111780601900e-07),
])
def test_jgm3_agrees_with_egm96_at_low_degree(n, m, c_egm96, s_egm96):
    """JGM-3 and EGM96 are independent solutions that agree at low degree to a few
    1e-10 (both models' formal errors are ~1e-10 there): a check on the shipped
    transcription across degrees 3..12 (a typo would show as a 1e-8..1e-6 difference)."""
    f = gr.load_jgm3(20)
    assert abs(f.c_bar[n, m] - c_egm96) < 5e-10
    assert abs(f.s_bar[n, m] - s_egm96) < 5e-10


def test_sh_gcrf_wrapper_evaluates_in_itrf():
    """accel_sh_gcrf = R^T accel_sh(R r): the tesserals rotate with the Earth, so the
    same GCRF position 6 h apart feels a different acceleration (> 1e-6 m/s^2), while
    a zonal-only field gives the same answer to 1e-9 (it is axisymmetric about the
    pole; analytic)."""
    from plant.environment import frames as fr
    field = gr.load_jgm3(20)
    r1, _ = fr.gcrf_to_itrf(2461024.5, 0.0)
    r2, _ = fr.gcrf_to_itrf(2461024.5, 0.25)
    out = np.empty(3)
    gr.accel_sh_gcrf_kernel(R0, r1, field.mu, field.r_eq, field.c, field.s, 20, out)
    assert np.allclose(out, r1.T @ gr.accel_sh(r1 @ R0, field), rtol=1e-14, atol=0)
    a1 = gr.accel_sh_gcrf(R0, r1, field)
    a2 = gr.accel_sh_gcrf(R0, r2, field)
    assert np.linalg.norm(a1 - a2) > 1e-6
    zf = _zonal_field(np.array([0.0, 0.0, *(-math.sqrt(2 * n + 1) * field.c_bar[n, 0] for n in range(2, 21))]))
    # the Earth's rotation leaves a zonal field unchanged; only the pole's own motion
    # in GCRF (precession ~7e-8 rad in 6 h) changes it, by ~2e-10 relative
    z1 = gr.accel_sh_gcrf(R0, r1, zf)
    z2 = gr.accel_sh_gcrf(R0, r2, zf)
    assert np.linalg.norm(z1 - z2) < 1e-9 * np.linalg.norm(z1)
    assert np.linalg.norm(a1 - a2) > 1e3 * np.linalg.norm(z1 - z2)


# --- gravity-gradient torque -------------------------------------------------------------------

def test_gravity_gradient_torque_analytic():
    """tau = 3 mu / r^3 r_hat x (I r_hat) (Markley & Crassidis 2014 eq. 3.155). With
    I = diag(1, 2, 3) kg m^2 and r_hat = (1, 1, 0)/sqrt(2): tau = (0, 0, 1.5 mu / r^3);
    along a principal axis the torque vanishes; off-diagonal I couples as expected."""
    r = 7.0e6
    inertia = np.diag([1.0, 2.0, 3.0])
    tau = gr.gravity_gradient_torque(np.array([r, r, 0.0]) / math.sqrt(2.0), inertia)
    assert tau == pytest.approx([0.0, 0.0, 1.5 * MU / r**3], rel=1e-14, abs=1e-22)
    assert gr.gravity_gradient_torque(np.array([0.0, r, 0.0]), inertia) == pytest.approx([0, 0, 0], abs=1e-25)
    # pitch-axis torque for a small tilt theta: 3 mu/r^3 (Ix - Iz) sin(theta) cos(theta) about y
    th = 0.1
    tau2 = gr.gravity_gradient_torque(r * np.array([math.sin(th), 0.0, math.cos(th)]), inertia)
    assert tau2[1] == pytest.approx(3 * MU / r**3 * (1.0 - 3.0) * math.sin(th) * math.cos(th), rel=1e-14)


# --- callable from a numba cfunc (how the plant's MuJoCo passive callback uses them) ---------

def test_kernels_callable_from_numba_cfunc():
    """A numba cfunc (C ABI, as handed to mujoco.set_mjcb_passive) calling
    accel_sh_gcrf_kernel and accel_zonal_kernel returns the numpy-path values to
    1e-15 relative (same arithmetic; reference: the wrappers tested above)."""
    import ctypes

    import numba as nb
    from numba import carray, types

    from plant.environment import frames as fr

    field = gr.load_jgm3(20)
    c, s, mu, re_m = field.c, field.s, field.mu, field.r_eq
    jz = np.ascontiguousarray(J)

    @nb.cfunc(types.void(types.CPointer(types.float64), types.CPointer(types.float64),
                         types.CPointer(types.float64)))
    def callback(r_ptr, rot_ptr, a_ptr):
        r = carray(r_ptr, (3,))
        rot = carray(rot_ptr, (3, 3))
        a = carray(a_ptr, (6,))
        out = np.empty(3)
        gr.accel_sh_gcrf_kernel(r, rot, mu, re_m, c, s, 20, out)
        out2 = np.empty(3)
        gr.accel_zonal_kernel(r[0], r[1], r[2], mu, re_m, jz, out2)
        for i in range(3):
            a[i] = out[i]
            a[3 + i] = out2[i]

    fn = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)(callback.address)
    rot = np.ascontiguousarray(fr.gcrf_to_itrf(2461024.5, 0.3)[0])
    r = np.ascontiguousarray(R0)
    a = np.zeros(6)
    fn(r.ctypes.data, rot.ctypes.data, a.ctypes.data)
    a_sh = gr.accel_sh_gcrf(r, rot, field)
    assert np.linalg.norm(a[:3] - a_sh) < 1e-15 * np.linalg.norm(a_sh)
    assert np.array_equal(a[3:], gr.accel_zonal(r))
