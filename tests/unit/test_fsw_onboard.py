"""Onboard models against independent references.

References: pygeomag 1.1.0's WMM2025 (an independent implementation of the same
coefficient file, geodetic input) for the degree-12 field; SOFA/ERFA (pyerfa
2.0.1.5, IAU 2006/2000A ``c2t06a``) for the ECEF ↔ ECI rotation and ERFA's
``epv00`` (VSOP87-based Earth ephemeris) for the Sun direction; the worked
Julian-date example of seed thesis 001 Eq. 2.7, JD(2019-04-30 12:00) =
2458604.0; GPS−UTC = 18 s since 2017-01-01 (IERS Bulletin C) and the known
GPS week of 2017-01-01 (week 1930).
"""
import erfa
import numpy as np
import pytest
from pygeomag import GeoMag

from firmware_sim.onboard import (decimal_year, ecef_to_eci, ecef_to_eci_matrix, eci_to_ecef,
                                  ecef_to_ned_matrix, field_ecef_nT, gps_minus_utc_s,
                                  gps_seconds, in_shadow, jd_tt_from_gps, jd_utc_from_gps,
                                  julian_date, load_wmm, sun_direction_from_sat,
                                  sun_position_eci_m)


def _geodetic_to_ecef(lat_deg, lon_deg, alt_km):
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    la, lo = np.radians(lat_deg), np.radians(lon_deg)
    n = a / np.sqrt(1 - e2 * np.sin(la) ** 2)
    h = alt_km * 1e3
    return np.array([(n + h) * np.cos(la) * np.cos(lo), (n + h) * np.cos(la) * np.sin(lo),
                     (n * (1 - e2) + h) * np.sin(la)])


def test_julian_date_and_gps_time():
    """Seed 001 Eq. 2.7 example; GPS week 1930 starts 2017-01-01 00:00:18 UTC − 18 s."""
    assert julian_date(2019, 4, 30, 12, 0, 0) == pytest.approx(2458604.0, abs=1e-9)
    gps = gps_seconds(1930, 0.0)
    assert gps_minus_utc_s(gps + 18.0) == 18.0
    assert gps_minus_utc_s(gps + 17.0) == 17.0
    assert jd_utc_from_gps(gps + 18.0) == pytest.approx(julian_date(2017, 1, 1), abs=1e-9)
    assert (jd_tt_from_gps(gps + 100) - jd_utc_from_gps(gps + 100)) * 86400 == pytest.approx(69.184, abs=1e-4)
    assert decimal_year(julian_date(2026, 7, 2, 12)) == pytest.approx(2026.5, abs=3e-3)


@pytest.mark.parametrize("lat,lon,alt", [(0, 0, 0), (45, -75, 400), (-60, 120, 210),
                                         (80, 10, 600), (-89.9, 0, 300), (30, 170, 1000)])
def test_wmm_matches_pygeomag(lat, lon, alt):
    """Degree-12 field in geodetic NED equals pygeomag's x, y, z within 0.01 nT."""
    model = load_wmm()
    r = _geodetic_to_ecef(lat, lon, alt)
    b = field_ecef_nT(model, r, 2027.3)
    la, lo = np.radians(lat), np.radians(lon)
    C = np.array([[-np.sin(la) * np.cos(lo), -np.sin(la) * np.sin(lo), np.cos(la)],
                  [-np.sin(lo), np.cos(lo), 0],
                  [-np.cos(la) * np.cos(lo), -np.cos(la) * np.sin(lo), -np.sin(la)]])
    ref = GeoMag(coefficients_file="wmm/WMM_2025.COF").calculate(lat, lon, alt, 2027.3)
    assert np.allclose(C @ b, [ref.x, ref.y, ref.z], atol=0.01)
    # geocentric NED helper: down component along −r̂
    assert (ecef_to_ned_matrix(r) @ b)[2] == pytest.approx(-(b @ r) / np.linalg.norm(r))


@pytest.mark.parametrize("year", [2015, 2020, 2026, 2035])
def test_ecef_eci_rotation_vs_sofa(year):
    """Onboard rotation vs SOFA c2t06a (same UT1, no polar motion): < 0.5″; the
    velocity transform is the exact inverse of eci_to_ecef."""
    jd = julian_date(year, 3, 1, 6, 30, 0)
    jd_tt = jd + 69.184 / 86400
    M = ecef_to_eci_matrix(jd, jd_tt)
    E = erfa.c2t06a(jd_tt, 0.0, jd, 0.0, 0.0, 0.0) @ M
    ang = np.arccos(np.clip((np.trace(E) - 1) / 2, -1, 1))
    assert np.degrees(ang) * 3600 < 0.5
    r, v = np.array([6.6e6, 1e5, -2e5]), np.array([100.0, 7000.0, 2000.0])
    ri, vi = ecef_to_eci(r, v, M)
    r2, v2 = eci_to_ecef(ri, vi, M)
    assert np.allclose(r2, r, atol=1e-6) and np.allclose(v2, v, atol=1e-9)
    # an Earth-fixed point moves at ω⊕ × r in ECI (7.292115e-5 rad/s)
    _, v_fixed = ecef_to_eci(r, np.zeros(3), M)
    assert np.linalg.norm(v_fixed) == pytest.approx(7.292115e-5 * np.hypot(r[0], r[1]), rel=1e-12)


@pytest.mark.parametrize("year,month", [(2015, 1), (2019, 6), (2026, 12), (2040, 9)])
def test_sun_direction_vs_erfa(year, month):
    """Sun direction within 0.015° of −(Earth heliocentric) from ERFA epv00 (the
    low-precision model's stated ≈ 0.01°, plus 20″ of annual aberration), and
    the distance within 1e-4 AU."""
    jd_tt = julian_date(year, month, 15, 0, 0, 0) + 69.184 / 86400
    pvh, _ = erfa.epv00(jd_tt, 0.0)
    ref = -pvh[0] * 149597870700.0
    s = sun_position_eci_m(jd_tt)
    ang = np.degrees(np.arccos(s @ ref / np.linalg.norm(s) / np.linalg.norm(ref)))
    assert ang < 0.015
    assert np.linalg.norm(s) / 149597870700.0 == pytest.approx(np.linalg.norm(pvh[0]), abs=1e-4)


def test_cylindrical_shadow():
    """Seed 000 Eqs. 27–29: anti-sun side within R_E of the axis is shadow."""
    s = np.array([1.496e11, 0.0, 0.0])
    assert in_shadow([-7e6, 0.0, 0.0], s)
    assert not in_shadow([7e6, 0.0, 0.0], s)
    assert not in_shadow([-7e6, 6.5e6, 0.0], s)
    assert in_shadow([-7e6, 6.3e6, 0.0], s)
    d = sun_direction_from_sat([7e6, 0.0, 0.0], s)
    assert np.allclose(d, [1.0, 0.0, 0.0])
