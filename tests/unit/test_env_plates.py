"""Flat-plate free-molecular aerodynamics and SRP against analytic and numerical references.

References: seed extract 002 §2.7 (specular C_L/C_D table, L/D = cot a); the
hyperthermal Sentman limit C_D = 2 + sqrt(pi) v_re/V at normal incidence (Sentman
1961; Moe & Moe 2005); direct numerical integration of the incident drifting
Maxwellian and of the re-emitted half-Maxwellian with scipy.integrate.quad (written
out in this file, independent of the closed forms); Montenbruck & Gill (2000), §3.4,
for SRP of absorbing, specular and diffuse plates.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from plant.constants import C_LIGHT_MPS
from plant.environment import plates as pl

K_B = 1.380649e-23
AMU = 1.66053906660e-27


def _wing(two_sided=True, **kw):
    return pl.make_plates([0.0648], [[0.0, 0.0, 1.0]], [[0.0, 0.0, 0.0]], two_sided=two_sided, **kw)


def _lift_drag(force, v):
    u = v / np.linalg.norm(v)
    drag = -force @ u
    lift = np.linalg.norm(force + drag * u)
    return lift, drag


def _wind_at_alpha(alpha_rad, speed=7814.0):
    # plate normal +z; the flow meets the plate at angle alpha (seed 002's angle of
    # attack, between flow and plate surface): v along +x tilted by alpha towards -z.
    return speed * np.array([np.cos(alpha_rad), 0.0, -np.sin(alpha_rad)])


# extract-002 §2.7 table: alpha, C_L(s=inf), C_D(s=inf), C_L(s=10.31), C_D(s=10.31)
SEED002_TABLE = np.array([
    [5, 0.03027, 0.00265, 0.04750, 0.00416],
    [10, 0.11878, 0.02094, 0.13727, 0.02420],
    [15, 0.25882, 0.06935, 0.27699, 0.07422],
    [20, 0.43969, 0.16004, 0.45737, 0.16647],
    [25, 0.64749, 0.30193, 0.66454, 0.30988],
    [30, 0.86603, 0.50000, 0.88232, 0.50941],
    [35, 1.07797, 0.75480, 1.09338, 0.76560],
    [40, 1.26604, 1.06234, 1.28046, 1.07443],
])


def test_specular_coefficients_match_seed002_table():
    """Seed extract 002 §2.7 table (Eqs. 2.12/2.14): C_L, C_D at s = inf and at s = 10.31
    (the table's rounded value of v = 7.814 km/s over sqrt(2 R T), R = 287.058 J/kg/K,
    T = 1000 K) to the table's 5 decimals."""
    a = np.radians(SEED002_TABLE[:, 0])
    cl, cd = pl.specular_plate_coefficients(a)
    np.testing.assert_allclose(cl, SEED002_TABLE[:, 1], atol=6e-6)
    np.testing.assert_allclose(cd, SEED002_TABLE[:, 2], atol=6e-6)
    cl, cd = pl.specular_plate_coefficients(a, 10.31)
    np.testing.assert_allclose(cl, SEED002_TABLE[:, 3], atol=6e-6)
    np.testing.assert_allclose(cd, SEED002_TABLE[:, 4], atol=6e-6)


@pytest.mark.parametrize("temp_K", [0.0, 1000.0])
def test_specular_plate_force_lift_over_drag_is_cot_alpha(temp_K):
    """A specular plate carries no shear, so L/D = cot(alpha) exactly at any speed
    ratio (extract 002 §2.7); the force from the plate kernel equals
    q A (C_L, C_D) of Eqs. 2.12/2.14 (s = inf: C_L = 4 sin^2 a cos a, C_D = 4 sin^3 a)."""
    wing = _wing()
    rho, m_mol = 2.8e-8, 28.9644 * AMU
    for alpha_deg in (5.0, 15.0, 25.0, 40.0, 60.0):
        a = np.radians(alpha_deg)
        v = _wind_at_alpha(a)
        f, _ = pl.aero_forces(wing, v, rho, temp_K, m_mol, model="specular")
        lift, drag = _lift_drag(f, v)
        assert lift / drag == pytest.approx(1.0 / np.tan(a), rel=1e-12)
        s = np.inf if temp_K == 0 else 7814.0 / np.sqrt(2 * K_B * temp_K / m_mol)
        cl, cd = pl.specular_plate_coefficients(a, s)
        q_a = 0.5 * rho * 7814.0**2 * 0.0648
        assert lift == pytest.approx(q_a * cl, rel=1e-12)
        assert drag == pytest.approx(q_a * cd, rel=1e-12)
        # the force is along the plate normal, pushing it away from the flow
        assert f[0] == pytest.approx(0.0, abs=1e-18) and f[2] > 0


def test_specular_grazing_incidence_gives_zero_force():
    """At alpha = 0 a thin specular plate feels nothing, in the s = inf limit and at
    finite s (C_L = C_D = 0 at alpha = 0, extract 002 §2.7)."""
    wing = _wing()
    for temp_K in (0.0, 1000.0):
        f, tau = pl.aero_forces(wing, _wind_at_alpha(0.0), 1e-8, temp_K, 28.9644 * AMU, model="specular")
        np.testing.assert_allclose(f, 0.0, atol=1e-20)
        np.testing.assert_allclose(tau, 0.0, atol=1e-20)


def test_sentman_hyperthermal_normal_incidence():
    """s -> inf, flow normal to a one-sided plate: C_D = 2 + sqrt(pi) v_re / V, with
    v_re = sqrt(2 k T_w / m) for alpha = 1 (full accommodation) and v_re = V/sqrt(2)
    for alpha = 0 (C_D = 2 + sqrt(pi/2) = 3.2533) (Sentman 1961; Moe & Moe 2005,
    with the Doornbos 2012 §3.3 re-emission speed). A large finite s (200) tends to
    the same value."""
    m_mol, t_wall, speed = 16.0 * AMU, 300.0, 7800.0
    v = np.array([0.0, 0.0, -speed])            # moving along -z: face with normal -z is windward
    for acc, cd_ref in ((1.0, 2.0 + np.sqrt(np.pi) * np.sqrt(2 * K_B * t_wall / m_mol) / speed),
                        (0.0, 2.0 + np.sqrt(np.pi / 2.0))):
        plate = pl.make_plates([2.0], [[0.0, 0.0, -1.0]], [[0, 0, 0]], accommodation=acc, wall_temp_K=t_wall)
        f, _ = pl.aero_forces(plate, v, 1e-11, 0.0, m_mol)
        q_a = 0.5 * 1e-11 * speed**2 * 2.0
        np.testing.assert_allclose(f / q_a, [0.0, 0.0, cd_ref], rtol=1e-12, atol=1e-15)
        t_200 = speed**2 * m_mol / (2 * K_B * 200.0**2)   # temperature giving s = 200
        f200, _ = pl.aero_forces(plate, v, 1e-11, t_200, m_mol)
        assert f200[2] / q_a == pytest.approx(cd_ref, rel=1e-4)
    assert 2.0 + np.sqrt(np.pi / 2.0) == pytest.approx(3.2533, abs=1e-4)


def _maxwellian_face_force(n, u, speed, s, rho, area, t_wall, m_mol, acc):
    """Force on one face by direct integration over the drifting Maxwellian (quad).

    Gas bulk velocity relative to the face w = -V u, most probable speed c_m = V/s.
    Incident molecules (c.n < 0): number flux N = n_gas int (-c_n) f_n dc_n, normal
    momentum flux rho int c_n^2 f_n dc_n, tangential momentum flux rho N' w_t. The
    re-emitted half-Maxwellian at T_r carries the same number flux with pressure
    rho N' (int c^2 g / int c g); T_r from Sentman's energy accommodation
    alpha = (E_i - E_r)/(E_i - E_w), E_i = m V^2/2, E_r = 2 k T_r, E_w = 2 k T_w."""
    c_m = speed / s
    w = -speed * u
    w_n = w @ n
    w_t = w - w_n * n
    f_n = lambda c: np.exp(-((c - w_n) / c_m) ** 2) / (np.sqrt(np.pi) * c_m)
    lo = w_n - 12 * c_m
    n_flux = quad(lambda c: -c * f_n(c), lo, 0.0, epsabs=0, epsrel=1e-12)[0]   # per unit n_gas
    p_n = quad(lambda c: c * c * f_n(c), lo, 0.0, epsabs=0, epsrel=1e-12)[0]
    force = rho * area * (-p_n * n + n_flux * w_t)
    e_i, e_w = 0.5 * m_mol * speed**2, 2 * K_B * t_wall
    t_r = (e_i - acc * (e_i - e_w)) / (2 * K_B)
    c_r = np.sqrt(2 * K_B * t_r / m_mol)
    g = lambda c: np.exp(-(c / c_r) ** 2)
    ratio = quad(lambda c: c * c * g(c), 0, 12 * c_r)[0] / quad(lambda c: c * g(c), 0, 12 * c_r)[0]
    return force - rho * area * n_flux * ratio * n


@pytest.mark.parametrize("s", [1.5, 5.0, 10.0])
@pytest.mark.parametrize("acc", [1.0, 0.85])
def test_sentman_equals_numerical_maxwellian_integration(s, acc):
    """Sentman closed form vs direct quadrature of the free-molecular fluxes (above)
    for one-sided faces at incidence cosines 1, 0.6, 0.1, 0 and -0.4 (leeward), to
    1e-8 relative to the normal-incidence force."""
    m_mol, t_wall, speed, rho, area = 16.0 * AMU, 350.0, 7600.0, 3e-11, 0.03
    t_gas = speed**2 * m_mol / (2 * K_B * s**2)
    u = np.array([1.0, 0.0, 0.0])
    scale = None
    for gamma in (1.0, 0.6, 0.1, 0.0, -0.4):
        n = np.array([gamma, np.sqrt(1 - gamma**2), 0.0])    # outward normal with u.n = gamma
        plate = pl.make_plates([area], [n], [[0, 0, 0]], accommodation=acc, wall_temp_K=t_wall)
        f, _ = pl.aero_forces(plate, speed * u, rho, t_gas, m_mol)
        ref = _maxwellian_face_force(n, u, speed, s, rho, area, t_wall, m_mol, acc)
        scale = scale or np.linalg.norm(ref)
        np.testing.assert_allclose(f, ref, atol=1e-8 * scale)


def test_two_sided_sentman_plate_is_front_plus_back():
    """A two-sided plate is the sum of two one-sided faces with normals n and -n
    (free-molecular flux on each face is independent)."""
    m_mol, t_gas, v = 16.0 * AMU, 900.0, np.array([7500.0, 300.0, -2500.0])
    n = np.array([0.0, 0.6, 0.8])
    both = pl.make_plates([0.1], [n], [[0, 0, 0]], two_sided=True)
    front = pl.make_plates([0.1], [n], [[0, 0, 0]])
    back = pl.make_plates([0.1], [-n], [[0, 0, 0]])
    f2 = pl.aero_forces(both, v, 1e-10, t_gas, m_mol)[0]
    f1 = pl.aero_forces(front, v, 1e-10, t_gas, m_mol)[0] + pl.aero_forces(back, v, 1e-10, t_gas, m_mol)[0]
    np.testing.assert_allclose(f2, f1, rtol=1e-14)


@pytest.mark.parametrize("fractions,expected", [
    ((1.0, 0.0, 0.0), lambda p, a, c, s, n: -p * a * c * s),                        # absorbed
    ((0.0, 1.0, 0.0), lambda p, a, c, s, n: -2.0 * p * a * c * c * n),              # specular
    ((0.0, 0.0, 1.0), lambda p, a, c, s, n: -p * a * c * (s + 2.0 / 3.0 * n)),      # diffuse
])
def test_srp_plate_each_optical_fraction(fractions, expected):
    """Montenbruck & Gill (2000), §3.4, for one plate lit at 35 deg: fully absorbing
    F = -P A cos(th) s; fully specular F = -2 P A cos^2(th) n; fully diffuse
    F = -P A cos(th) (s + 2/3 n); P = 1361 W/m^2 / c = 4.540e-6 N/m^2."""
    th = np.radians(35.0)
    n = np.array([0.0, 0.0, 1.0])
    sun = np.array([np.sin(th), 0.0, np.cos(th)])
    fa, fs, fd = fractions
    plate = pl.make_plates([0.5], [n], [[0.1, 0.0, 0.0]], frac_absorbed=fa, frac_specular=fs, frac_diffuse=fd)
    p = 1361.0 / C_LIGHT_MPS
    assert p == pytest.approx(4.540e-6, rel=1e-3)
    f, tau = pl.srp_forces(plate, sun, 1361.0, 1.0)
    ref = expected(p, 0.5, np.cos(th), sun, n)
    np.testing.assert_allclose(f, ref, rtol=1e-13, atol=1e-22)
    np.testing.assert_allclose(tau, np.cross([0.1, 0.0, 0.0], ref), rtol=1e-13, atol=1e-22)
    # half the Sun hidden halves it; unlit one-sided face feels nothing; a two-sided
    # plate lit from behind uses its back face (mirror image)
    np.testing.assert_allclose(pl.srp_forces(plate, sun, 1361.0, 0.5)[0], 0.5 * ref, rtol=1e-13)
    np.testing.assert_allclose(pl.srp_forces(plate, -sun, 1361.0, 1.0)[0], 0.0, atol=0)
    back = pl.make_plates([0.5], [-n], [[0.1, 0.0, 0.0]], two_sided=True,
                          frac_absorbed=fa, frac_specular=fs, frac_diffuse=fd)
    np.testing.assert_allclose(pl.srp_forces(back, sun, 1361.0, 1.0)[0], ref, rtol=1e-13, atol=1e-22)


def _random_plates(rng, n=12):
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    fr = rng.dirichlet([1.0, 1.0, 1.0], size=n)
    return pl.make_plates(rng.uniform(0.01, 0.1, n), normals, rng.uniform(-0.2, 0.2, (n, 3)),
                          two_sided=rng.random(n) < 0.3, accommodation=rng.uniform(0.8, 1.0, n),
                          wall_temp_K=rng.uniform(250, 350, n), frac_absorbed=fr[:, 0],
                          frac_specular=fr[:, 1], frac_diffuse=fr[:, 2])


def test_totals_and_torque_equal_sum_of_plates():
    """Total force = sum of per-plate forces and torque = sum r_cp x F (definition of
    the moment about the centre of mass), for 12 random plates, aero and SRP."""
    rng = np.random.default_rng(np.random.SeedSequence(7002))
    plates = _random_plates(rng)
    v = np.array([7400.0, -900.0, 1200.0])
    for model in ("sentman", "specular"):
        f, tau = pl.aero_forces(plates, v, 4e-11, 950.0, 17.0 * AMU, model=model)
        per = pl.aero_forces(plates, v, 4e-11, 950.0, 17.0 * AMU, model=model, per_plate=True)
        np.testing.assert_allclose(f, per.sum(axis=0), rtol=1e-13)
        np.testing.assert_allclose(tau, np.cross(plates.cp_body_m, per).sum(axis=0), rtol=1e-12, atol=1e-22)
    sun = np.array([0.3, -0.5, 0.812404])
    sun /= np.linalg.norm(sun)
    f, tau = pl.srp_forces(plates, sun, 1361.0, 0.8)
    per = pl.srp_forces(plates, sun, 1361.0, 0.8, per_plate=True)
    np.testing.assert_allclose(f, per.sum(axis=0), rtol=1e-13)
    np.testing.assert_allclose(tau, np.cross(plates.cp_body_m, per).sum(axis=0), rtol=1e-12, atol=1e-24)


def test_plate_validation():
    """Non-unit normals and optical fractions not summing to 1 are refused."""
    with pytest.raises(ValueError):
        pl.make_plates([1.0], [[0, 0, 2.0]], [[0, 0, 0]])
    with pytest.raises(ValueError):
        pl.make_plates([1.0], [[0, 0, 1.0]], [[0, 0, 0]], frac_absorbed=0.5, frac_specular=0.2)


def _closed_form_face(n, u, speed, s, rho, area, t_wall, m_mol, acc, specular):
    """One face, the closed forms of _plate_aero_force's docstring written out again in
    NumPy with scipy's erf, face by face, nothing skipped: the exact per-face evaluation
    the compiled kernel is checked against."""
    from scipy.special import erf
    gamma = float(u @ n)
    if np.isinf(s):
        chi = 1.0 if gamma > 0 else (0.5 if gamma == 0 else 0.0)
        e_term = inv_2s2 = 0.0
    else:
        chi = 0.5 * (1.0 + erf(s * gamma))
        e_term = np.exp(-(s * gamma) ** 2) / (2.0 * s * np.sqrt(np.pi))
        inv_2s2 = 1.0 / (2.0 * s * s)
    q = rho * speed**2 * area
    if specular:
        return -2.0 * q * ((gamma**2 + inv_2s2) * chi + gamma * e_term) * n
    big_gamma = gamma * chi + e_term
    v_re = np.sqrt(0.5 * (1.0 + acc * (4.0 * K_B * t_wall / (m_mol * speed**2) - 1.0)))
    return -q * big_gamma * u - q * (chi * inv_2s2 + 0.5 * np.sqrt(np.pi) * v_re * big_gamma) * n


@pytest.mark.parametrize("model", ["sentman", "specular"])
def test_plate_kernel_equals_the_face_by_face_closed_form(model):
    """The compiled kernel (one erf and one exp per plate shared by a two-sided plate's
    faces, one-sided faces with s u.n <= SKIP_X skipped) against the closed form face by
    face with nothing shared or skipped (above), 12 random plates (30 % two-sided), 200
    random winds, s = 1.5 ... 12 and s = inf: per plate within 2e-15 of rho V^2 A, the
    round-off of the sums (the skipped tails are below 1.3e-16 rho V^2 A / s)."""
    rng = np.random.default_rng(np.random.SeedSequence(7003))
    plates = _random_plates(rng)
    rho, m_mol, worst = 4e-11, 17.0 * AMU, 0.0
    for k in range(200):
        speed = rng.uniform(7000.0, 8000.0)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        s = np.inf if k % 5 == 0 else rng.uniform(1.5, 12.0)
        t_gas = 0.0 if np.isinf(s) else speed**2 * m_mol / (2 * K_B * s**2)
        per = pl.aero_forces(plates, speed * u, rho, t_gas, m_mol, model=model, per_plate=True)
        for i in range(plates.area_m2.size):
            args = (u, speed, s, rho, plates.area_m2[i], plates.wall_temp_K[i], m_mol, plates.accommodation[i],
                    model == "specular")
            ref = _closed_form_face(plates.normal_body[i], *args)
            if plates.two_sided[i]:
                ref = ref + _closed_form_face(-plates.normal_body[i], *args)
            scale = rho * speed**2 * plates.area_m2[i]
            worst = max(worst, float(np.max(np.abs(per[i] - ref))) / scale)
    assert worst < 2e-15


def test_skipped_leeward_face_is_below_the_round_off_bound():
    """A one-sided face at s u.n = -6.2 is skipped (exactly zero); its closed-form force
    is below the bound SKIP_X states, 1.3e-16 rho V^2 A / s; at s = inf a leeward face
    feels exactly nothing in the closed form too."""
    m_mol, speed, rho, area = 16.0 * AMU, 7600.0, 3e-11, 0.03
    for s in (6.2 / 0.9, 6.2 / 0.3, 12.0):
        gamma = -6.2 / s
        n = np.array([gamma, np.sqrt(1 - gamma**2), 0.0])
        plate = pl.make_plates([area], [n], [[0, 0, 0]], accommodation=0.9, wall_temp_K=300.0)
        t_gas = speed**2 * m_mol / (2 * K_B * s**2)
        f, tau = pl.aero_forces(plate, speed * np.array([1.0, 0.0, 0.0]), rho, t_gas, m_mol)
        assert np.all(f == 0.0) and np.all(tau == 0.0)
        ref = _closed_form_face(n, np.array([1.0, 0.0, 0.0]), speed, s, rho, area, 300.0, m_mol, 0.9, False)
        assert 0.0 < np.linalg.norm(ref) < 1.3e-16 * rho * speed**2 * area / s
    assert s * gamma <= pl.SKIP_X
    plate = pl.make_plates([area], [[-1.0, 0.0, 0.0]], [[0, 0, 0]])
    f, _ = pl.aero_forces(plate, [speed, 0.0, 0.0], rho, 0.0, m_mol)
    np.testing.assert_array_equal(f, 0.0)
