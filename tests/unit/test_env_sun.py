"""Sun position, solar flux and the Earth's shadow.

References are named per test: SOFA/ERFA ``epv00`` and ``pmat76`` (independent
implementations), Meeus, Astronomical Algorithms 2nd ed., Example 25.a (published
value), seed thesis 000 Eqs. 20-29 (seed extract 000 §2.6), Montenbruck & Gill
(2000) §3.4.2 geometry checked against an independent numerical integration of
the disc overlap, and analytic limits.
"""

from __future__ import annotations

import math

import erfa
import numpy as np
import pytest
from scipy.integrate import quad

from plant.constants import AU_M, C_LIGHT_MPS, R_EARTH_SHADOW_M, R_SUN_M, SOLAR_FLUX_1AU_WPM2
from plant.environment import sun as su


def _angle_deg(a, b):
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def test_almanac_against_erfa_epv00_1950_2050():
    """Almanac formula (seed 000 Eqs. 20-26) precessed to GCRF, against ERFA epv00
    over 1950-2050 (2000 random instants). The Almanac longitude includes annual
    aberration, so the reference is epv00's geometric direction aberrated with the
    Earth's barycentric velocity (u + v/c). Measured: RMS 0.0035 deg, max 0.0108 deg
    (the Almanac's nominal precision is 0.01 deg); distance to 1e-4 relative (max 8.6e-5)."""
    rng = np.random.default_rng(np.random.SeedSequence(2050))
    errs = []
    for jd in rng.uniform(2433282.5, 2469807.5, 2000):
        r = su.sun_position_almanac_gcrf(jd)
        pvh, pvb = erfa.epv00(jd, 0.0)
        geo = -np.asarray(pvh["p"]) * AU_M
        u = geo / np.linalg.norm(geo)
        u_app = u + np.asarray(pvb["v"]) * AU_M / 86400.0 / C_LIGHT_MPS
        errs.append(_angle_deg(r, u_app))
        assert np.linalg.norm(r) / np.linalg.norm(geo) == pytest.approx(1.0, abs=1e-4)
    errs = np.array(errs)
    assert errs.max() < 0.011
    assert np.sqrt(np.mean(errs**2)) < 0.005
    # the erfa wrapper is the same epv00 geometric position
    assert np.allclose(su.sun_position_erfa_gcrf(2461024.5, 0.25), -np.asarray(erfa.epv00(2461024.5, 0.25)[0]["p"]) * AU_M)


def test_almanac_meeus_example_25a():
    """Meeus Example 25.a, 1992 Oct 13.0 TD (JD 2448908.5): apparent RA 198.38083 deg,
    Dec -7.78507 deg, R = 0.99766 au. The mean-of-date Almanac formula agrees to
    0.01 deg (it omits nutation, < 0.005 deg) and 1e-5 au."""
    r = su.sun_position_almanac_mod(2448908.5)
    ra = math.degrees(math.atan2(r[1], r[0])) % 360.0
    dec = math.degrees(math.asin(r[2] / np.linalg.norm(r)))
    assert (ra - 198.38083) * math.cos(math.radians(dec)) == pytest.approx(0.0, abs=0.01)
    assert dec == pytest.approx(-7.78507, abs=0.01)
    assert np.linalg.norm(r) / AU_M == pytest.approx(0.99766, abs=1e-5)


def test_almanac_is_seed000_equations():
    """Kernel = seed thesis 000 Eqs. 20-26 evaluated directly (JD 2458604.0)."""
    jd = 2458604.0
    n = jd - 2451545.0
    lm = 280.460 + 0.9856474 * n
    g = math.radians(357.528 + 0.9856003 * n)
    lam = math.radians(lm + 1.915 * math.sin(g) + 0.020 * math.sin(2 * g))
    eps = math.radians(23.439 - 0.0000004 * n)
    rs = 1.00014 - 0.01671 * math.cos(g) - 0.00014 * math.cos(2 * g)
    expect = rs * AU_M * np.array([math.cos(lam), math.cos(eps) * math.sin(lam), math.sin(eps) * math.sin(lam)])
    assert np.allclose(su.sun_position_almanac_mod(jd), expect, rtol=1e-12, atol=0)


@pytest.mark.parametrize("jd", [2433282.5, 2451545.0, 2461024.8, 2469807.5])
def test_precession_matches_erfa_pmat76(jd):
    """IAU 1976 precession kernel = SOFA iauPmat76 to 1e-14."""
    p = np.empty((3, 3))
    su.precession_iau1976_kernel(jd, p)
    assert np.abs(p - erfa.pmat76(jd, 0.0)).max() < 1e-14


# --- flux ----------------------------------------------------------------------------------

def test_solar_flux_inverse_square():
    """1361 W/m^2 at 1 au (IAU 2015 B3 nominal TSI); 1361 / 0.98329^2 = 1407.65 W/m^2 at
    perihelion; the spacecraft offset from Earth's centre is accounted for."""
    assert su.solar_flux(np.zeros(3), np.array([AU_M, 0.0, 0.0])) == pytest.approx(SOLAR_FLUX_1AU_WPM2, rel=1e-14)
    assert su.solar_flux(np.zeros(3), np.array([0.0, 0.98329 * AU_M, 0.0])) == pytest.approx(1407.65, abs=0.01)
    r_sat = np.array([-7e6, 0.0, 0.0])
    assert su.solar_flux(r_sat, np.array([AU_M, 0.0, 0.0])) == pytest.approx(
        SOLAR_FLUX_1AU_WPM2 * (AU_M / (AU_M + 7e6)) ** 2, rel=1e-14)


# --- shadow --------------------------------------------------------------------------------

S_SUN = np.array([AU_M, 0.0, 0.0])


def _overlap_fraction_numeric(a, b, c):
    """Visible fraction of a disc of radius a whose centre is c from a disc of radius
    b, by integrating the overlapping chord lengths (independent of the closed form)."""
    def chord(x):
        ha = math.sqrt(max(0.0, a * a - x * x))
        hb = math.sqrt(max(0.0, b * b - (x - c) ** 2))
        return 2.0 * min(ha, hb)

    def integral(lo, hi):
        # x = lo + (hi - lo)(1 - cos t)/2 removes the square-root end-point singularities
        f = lambda t: chord(lo + (hi - lo) * (1 - math.cos(t)) / 2) * (hi - lo) * math.sin(t) / 2
        return quad(f, 0.0, math.pi, epsabs=1e-19, epsrel=1e-12, limit=500)[0]

    lo, hi = max(-a, c - b), min(a, c + b)
    if hi <= lo:
        return 1.0
    x_cross = min(max((c * c + a * a - b * b) / (2 * c), lo), hi)
    return 1.0 - (integral(lo, x_cross) + integral(x_cross, hi)) / (math.pi * a * a)


def _apparent(r_sat):
    d = S_SUN - r_sat
    a = math.asin(R_SUN_M / np.linalg.norm(d))
    b = math.asin(R_EARTH_SHADOW_M / np.linalg.norm(r_sat))
    c = math.acos(np.dot(-r_sat, d) / (np.linalg.norm(r_sat) * np.linalg.norm(d)))
    return a, b, c


def test_shadow_full_sun_and_umbra():
    """Day side: 1; on the antisolar axis at LEO: 0 (both models; analytic)."""
    for model in ("conical", "cylindrical"):
        assert su.shadow_fraction(np.array([7e6, 0.0, 0.0]), S_SUN, model) == 1.0
        assert su.shadow_fraction(np.array([0.0, 7e6, 0.0]), S_SUN, model) == 1.0
        assert su.shadow_fraction(np.array([-7e6, 0.0, 0.0]), S_SUN, model) == 0.0
        assert su.shadow_fraction(np.array([-7e6, 0.0, 6.0e6]), S_SUN, model) == 0.0


def test_shadow_penumbra_against_numerical_overlap():
    """Across the LEO penumbra (night side, |r| = 7000 km, stepping the distance from
    the shadow axis) the conical fraction equals the numerically integrated disc
    overlap to 1e-12, rises monotonically from 0 to 1, and passes 0.5 near the
    cylinder's edge (within the penumbra's half-width)."""
    r = 7.0e6
    ys = np.linspace(6.30e6, 6.46e6, 161)
    nus = []
    for y in ys:
        r_sat = np.array([-math.sqrt(r * r - y * y), y, 0.0])
        nu = su.shadow_fraction(r_sat, S_SUN)
        a, b, c = _apparent(r_sat)
        assert nu == pytest.approx(_overlap_fraction_numeric(a, b, c), abs=1e-12)
        nus.append(nu)
    nus = np.array(nus)
    assert nus[0] == 0.0 and nus[-1] == 1.0
    assert np.all(np.diff(nus) >= 0.0)
    inside = (nus > 0.0) & (nus < 1.0)
    assert inside.sum() >= 10                  # the penumbra is resolved by the scan
    y_half = np.interp(0.5, nus[inside], ys[inside])
    # geometry: cone half-angles differ by the Sun's apparent radius, 4.65e-3 rad
    assert abs(y_half - R_EARTH_SHADOW_M) < 7.0e6 * 4.7e-3


def test_shadow_annular_far_behind_the_earth():
    """Beyond the umbra's apex (1.38e9 m for these radii) the Earth's disc is inside
    the Sun's: fraction 1 - b^2/a^2 (M&G §3.4.2, analytic)."""
    r_sat = np.array([-3.0e9, 0.0, 0.0])
    a, b, _ = _apparent(r_sat)
    assert a > b
    assert su.shadow_fraction(r_sat, S_SUN) == pytest.approx(1.0 - b * b / (a * a), abs=1e-14)


def test_cylindrical_shadow_seed000_eqs_27_29():
    """Seed 000 Eqs. 27-29: eclipse iff theta > 90 deg and |r_perp| < R_E. Points just
    inside / outside the cylinder's edge and on the terminator plane."""
    edge = R_EARTH_SHADOW_M
    cyl = "cylindrical"
    assert su.shadow_fraction(np.array([-7e6, edge - 1.0, 0.0]), S_SUN, cyl) == 0.0
    assert su.shadow_fraction(np.array([-7e6, edge + 1.0, 0.0]), S_SUN, cyl) == 1.0
    assert su.shadow_fraction(np.array([-7e6, 0.0, -(edge - 1.0)]), S_SUN, cyl) == 0.0
    assert su.shadow_fraction(np.array([1e-3, 6.5e6, 0.0]), S_SUN, cyl) == 1.0   # theta < 90 deg: lit
    with pytest.raises(ValueError):
        su.shadow_fraction(np.array([-7e6, 0.0, 0.0]), S_SUN, "spherical")
