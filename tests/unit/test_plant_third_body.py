"""Sun and Moon point-mass gravity (plant.environment.third_body) against references the
code did not use: exact arithmetic for hand-built geometries, the Astronomical Almanac's
low-precision Sun and Moon for ERFA's positions, and the orbit-averaged tidal torque
(Kozai 1959) for the secular drift of a high orbit's plane."""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest

from plant import forces
from plant.constants import GM_EARTH_M3PS2, GM_MOON_M3PS2, GM_SUN_M3PS2, JD_J2000
from plant.environment import sun, third_body
from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant
from plant.spacecraft import load_spacecraft

EPOCH = "2025-03-20T12:00:00Z"


def _exact_accel(r, rb, mu):
    """mu [(rb - r)/|rb - r|^3 - rb/|rb|^3] in 50-digit decimal arithmetic."""
    getcontext().prec = 50
    r = [Decimal(repr(float(x))) for x in r]
    rb = [Decimal(repr(float(x))) for x in rb]
    mu = Decimal(repr(float(mu)))
    d = [b - a for a, b in zip(r, rb)]
    dn3 = sum(x * x for x in d).sqrt() ** 3
    bn3 = sum(x * x for x in rb).sqrt() ** 3
    return np.array([float(mu * (d[i] / dn3 - rb[i] / bn3)) for i in range(3)])


@pytest.mark.parametrize("r, rb, mu", [
    ((7.0e6, 0.0, 0.0), (1.496e11, 0.0, 0.0), GM_SUN_M3PS2),             # collinear, Sun beyond
    ((0.0, 6.9e6, 1.2e6), (1.47e11, 2.0e10, -8.0e9), GM_SUN_M3PS2),      # LEO, Sun off-axis
    ((-2.0e7, 1.5e7, 3.0e6), (3.0e8, -2.1e8, 2.0e7), GM_MOON_M3PS2),     # MEO, Moon
    ((4.2e7, 0.0, 0.0), (-3.84e8, 1.0e7, 0.0), GM_MOON_M3PS2),           # GEO, Moon opposite
])
def test_acceleration_matches_exact_arithmetic(r, rb, mu):
    a = third_body.accel_third_body(r, rb, mu)
    ref = _exact_accel(r, rb, mu)
    # Battin's f(q) form keeps double precision where the direct difference of two
    # nearly equal vectors loses ~5 digits (|r|/|rb| ~ 5e-5 for the Sun in LEO)
    np.testing.assert_allclose(a, ref, rtol=1e-13, atol=1e-13 * np.linalg.norm(ref))


def test_collinear_acceleration_closed_form():
    # on the line to the body: a = mu [1/(R - x)^2 - 1/R^2] along it (tidal stretch)
    x, big = 4.2164e7, 3.844e8
    a = third_body.accel_third_body((x, 0, 0), (big, 0, 0), GM_MOON_M3PS2)
    expected = GM_MOON_M3PS2 * (1.0 / (big - x) ** 2 - 1.0 / big ** 2)
    assert a[0] == pytest.approx(expected, rel=1e-13)
    assert a[1] == 0.0 and a[2] == 0.0
    # first order: 2 mu x / R^3 (the tidal term), good to x/R ~ 11 % here
    assert a[0] == pytest.approx(2 * GM_MOON_M3PS2 * x / big ** 3, rel=0.2)


def _tt(epoch: Epoch, t_s: float):
    return epoch.jd1_tai, epoch.jd2_tai + (t_s + third_body.TT_MINUS_TAI_S) / 86400.0


def _moon_almanac_gcrf(jd_tt: float) -> np.ndarray:
    """Astronomical Almanac low-precision Moon (section D, 'Low-precision formulae for
    the Moon': 0.3 deg in longitude, 0.2 deg in latitude), mean ecliptic of date, to GCRF
    through the mean obliquity and the IAU 1976 precession (sun.precession_iau1976_kernel)."""
    t = (jd_tt - JD_J2000) / 36525.0
    d = math.radians
    lam = (218.32 + 481267.881 * t + 6.29 * math.sin(d(135.0 + 477198.87 * t))
           - 1.27 * math.sin(d(259.3 - 413335.36 * t)) + 0.66 * math.sin(d(235.7 + 890534.22 * t))
           + 0.21 * math.sin(d(269.9 + 954397.74 * t)) - 0.19 * math.sin(d(357.5 + 35999.05 * t))
           - 0.11 * math.sin(d(186.5 + 966404.03 * t)))
    beta = (5.13 * math.sin(d(93.3 + 483202.02 * t)) + 0.28 * math.sin(d(228.2 + 960400.89 * t))
            - 0.28 * math.sin(d(318.3 + 6003.15 * t)) - 0.17 * math.sin(d(217.6 - 407332.21 * t)))
    par = (0.9508 + 0.0518 * math.cos(d(135.0 + 477198.87 * t)) + 0.0095 * math.cos(d(259.3 - 413335.36 * t))
           + 0.0078 * math.cos(d(235.7 + 890534.22 * t)) + 0.0028 * math.cos(d(269.9 + 954397.74 * t)))
    r = 6378137.0 / math.sin(d(par))
    eps = d(23.439291 - 0.0130042 * t)
    lam, beta = d(lam), d(beta)
    ecl = np.array([math.cos(beta) * math.cos(lam), math.cos(beta) * math.sin(lam), math.sin(beta)])
    mod = np.array([ecl[0], math.cos(eps) * ecl[1] - math.sin(eps) * ecl[2],
                    math.sin(eps) * ecl[1] + math.cos(eps) * ecl[2]]) * r
    p = np.empty((3, 3))
    sun.precession_iau1976_kernel(jd_tt, p)
    return p.T @ mod


def _angle_deg(a, b):
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


@pytest.mark.parametrize("iso", ["2025-03-20T12:00:00Z", "2026-11-02T03:30:00Z", "2027-07-15T18:00:00Z"])
def test_sun_and_moon_agree_with_the_almanac(iso):
    ep = Epoch.from_iso(iso)
    j1, j2 = _tt(ep, 0.0)
    x = third_body.bodies_pv_gcrf(j1, j2)
    # Sun: the Almanac formula (0.01 deg) includes the annual aberration (20.5")
    s_alm = sun.sun_position_almanac_gcrf(j1 + j2)
    assert _angle_deg(x[0:3], s_alm) < 0.02
    assert np.linalg.norm(x[0:3]) == pytest.approx(np.linalg.norm(s_alm), rel=2e-4)
    # Moon: the Almanac's 0.3 deg / 0.2 deg, its distance from the horizontal parallax
    m_alm = _moon_almanac_gcrf(j1 + j2)
    assert _angle_deg(x[6:9], m_alm) < 0.35
    assert np.linalg.norm(x[6:9]) == pytest.approx(np.linalg.norm(m_alm), rel=3e-3)
    # velocities: the derivative of the positions (central difference over 60 s)
    h = 60.0 / 86400.0
    xp = third_body.bodies_pv_gcrf(j1, j2 + h)
    xm = third_body.bodies_pv_gcrf(j1, j2 - h)
    np.testing.assert_allclose(x[3:6], (xp[0:3] - xm[0:3]) / 120.0, rtol=1e-5)
    np.testing.assert_allclose(x[9:12], (xp[6:9] - xm[6:9]) / 120.0, rtol=1e-4)


def _plant(third: bool, r0, v0, fidelity="orbit", tick_us=60_000_000, substeps=1, gravity="pointmass"):
    env = EnvironmentConfig(gravity=gravity, atmosphere="none", magnetic_model="none", srp=False,
                            eclipse="none", third_body=third)
    sc = load_spacecraft("spacecraft/3u.toml")
    return Plant(sc, env, Epoch.from_iso(EPOCH), r0, v0, tick_us=tick_us, fidelity=fidelity,
                 substeps=substeps)


def _circular(a_m, inc_deg, raan_deg):
    i, o = math.radians(inc_deg), math.radians(raan_deg)
    v = math.sqrt(GM_EARTH_M3PS2 / a_m)
    node = np.array([math.cos(o), math.sin(o), 0.0])
    inplane = np.array([-math.sin(o) * math.cos(i), math.cos(o) * math.cos(i), math.sin(i)])
    return a_m * node, v * inplane


def test_gravity_adds_sun_and_moon_between_grid_nodes():
    r0, v0 = _circular(2.6560e7, 55.0, 30.0)
    on, off = _plant(True, r0, v0, tick_us=1_000_000), _plant(False, r0, v0, tick_us=1_000_000)
    ep = Epoch.from_iso(EPOCH)
    for t_s in (0.0, 1234.5, 3599.0):       # on a node, and inside the first hour
        g_on, g_off = np.empty(3), np.empty(3)
        forces.gravity_eci(on.P, t_s, r0, g_on)
        forces.gravity_eci(off.P, t_s, r0, g_off)
        x = third_body.bodies_pv_gcrf(*_tt(ep, t_s))
        ref = (third_body.accel_third_body(r0, x[0:3], GM_SUN_M3PS2)
               + third_body.accel_third_body(r0, x[6:9], GM_MOON_M3PS2))
        # the Hermite cubic on a 1 h grid: moon98's velocity differs from its position's
        # derivative by ~3 mm/s, so between nodes the Moon is up to ~1 m off moon98's own
        # position (whose accuracy is ~10", 20 km): < 1e-8 of the differential pull
        np.testing.assert_allclose(g_on - g_off, ref, rtol=2e-8, atol=2e-8 * np.linalg.norm(ref))
        assert np.linalg.norm(ref) > 1e-7          # ~ 5e-6 m/s^2 at GPS altitude


def test_switch_off_leaves_the_orbit_bit_identical_and_on_moves_it():
    r0, v0 = _circular(7.0e6, 51.6, 10.0)
    p_off, p_default = _plant(False, r0, v0), _plant(False, r0, v0)
    p_on = _plant(True, r0, v0)
    for p in (p_off, p_on):
        p.step_many(600)
    env = EnvironmentConfig(gravity="pointmass", atmosphere="none", magnetic_model="none", srp=False,
                            eclipse="none")                              # the key left out
    p_default = Plant(load_spacecraft("spacecraft/3u.toml"), env, Epoch.from_iso(EPOCH), r0, v0,
                      tick_us=60_000_000, fidelity="orbit")
    p_default.step_many(600)
    assert p_default.x.tobytes() == p_off.x.tobytes()
    # 10 h of LEO: the Sun and Moon move the spacecraft by hundreds of metres
    assert 10.0 < np.linalg.norm(p_on.x[0:3] - p_off.x[0:3]) < 1e5


def test_6dof_fidelity_feels_the_third_body():
    r0, v0 = _circular(7.0e6, 51.6, 10.0)
    on = _plant(True, r0, v0, fidelity="6dof", tick_us=100_000)
    off = _plant(False, r0, v0, fidelity="6dof", tick_us=100_000)
    for _ in range(200):
        on.step(); off.step()
    d = on.com_state()[0] - off.com_state()[0]
    # 20 s under a ~1e-6 m/s^2 differential pull: ~1e-4 m, as a constant a t^2 / 2
    x = third_body.bodies_pv_gcrf(*_tt(Epoch.from_iso(EPOCH), 0.0))
    a = (third_body.accel_third_body(r0, x[0:3], GM_SUN_M3PS2)
         + third_body.accel_third_body(r0, x[6:9], GM_MOON_M3PS2))
    assert np.linalg.norm(d) == pytest.approx(0.5 * np.linalg.norm(a) * 20.0 ** 2, rel=0.2)


def test_secular_drift_of_a_high_orbit_plane_matches_the_averaged_tidal_torque():
    """A circular GPS-like orbit (a = 26 560 km, i = 55 deg) under point-mass Earth plus
    Sun and Moon for 10 days. Reference: the orbit-averaged quadrupole term of the
    third-body disturbing function for a circular orbit (Kozai 1959, AJ 64, 367),
    d h/dt = -sum_b 3 mu_b / (2 n |r_b|^3) (s_b . h)(h x s_b), h the orbit normal and
    s_b the body's direction, integrated along the Almanac Sun and Moon (not ERFA's)."""
    a_m, days = 2.6560e7, 10.0
    r0, v0 = _circular(a_m, 55.0, 30.0)
    p = _plant(True, r0, v0, tick_us=60_000_000, substeps=2)
    h0 = np.cross(r0, v0); h0 /= np.linalg.norm(h0)
    n_ticks = int(days * 86400 / 60)
    p.step_many(n_ticks)
    r1, v1 = p.x[0:3], p.x[3:6]
    h1 = np.cross(r1, v1); h1 /= np.linalg.norm(h1)
    # the averaged reference, RK4 on a 1 h grid
    n = math.sqrt(GM_EARTH_M3PS2 / a_m ** 3)
    ep = Epoch.from_iso(EPOCH)
    jd0 = sum(_tt(ep, 0.0))

    def rate(h, t_s):
        jd = jd0 + t_s / 86400.0
        out = np.zeros(3)
        for rb, mu in ((sun.sun_position_almanac_gcrf(jd), GM_SUN_M3PS2), (_moon_almanac_gcrf(jd), GM_MOON_M3PS2)):
            rn = np.linalg.norm(rb); s_hat = rb / rn
            out += -3.0 * mu / (2.0 * n * rn ** 3) * np.dot(s_hat, h) * np.cross(h, s_hat)
        return out

    h, dt = h0.copy(), 3600.0
    for k in range(int(days * 24)):
        t = k * dt
        k1 = rate(h, t); k2 = rate(h + 0.5 * dt * k1, t + 0.5 * dt)
        k3 = rate(h + 0.5 * dt * k2, t + 0.5 * dt); k4 = rate(h + dt * k3, t + dt)
        h = h + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    d_plant, d_ref = h1 - h0, h - h0
    assert np.linalg.norm(d_ref) > 1e-4                   # ~ 0.02 deg of drift in 10 days
    # the octupole term (a/r_moon ~ 0.07, averaging out on a circular orbit), the
    # short-period terms (~3e-6 rad) and the Almanac's 0.3 deg set the tolerance
    assert np.linalg.norm(d_plant - d_ref) < 0.05 * np.linalg.norm(d_ref)
    # the node regresses on a prograde orbit (Moon: -0.00338 cos i / n_rev deg/day)
    node0 = math.atan2(h0[0], -h0[1]); node1 = math.atan2(h1[0], -h1[1])
    assert node1 < node0


def test_scenario_key_reaches_the_plant():
    # environment.third_body was accepted and recorded but never reached the plant
    from pathlib import Path

    from bench.run.build import environment_of
    from bench.scenario.loading import load_scenario

    quickstart = Path(__file__).resolve().parents[2] / "scenarios" / "quickstart.toml"
    assert environment_of(load_scenario(quickstart, ["environment.third_body=true"])).third_body
    assert not environment_of(load_scenario(quickstart)).third_body
