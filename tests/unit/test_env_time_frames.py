"""Time scales and frames: UTC/TAI/TT/GPS, decimal year, GCRF<->ITRF, WGS-84, NTW/RSW.

References are named per test: seed thesis 001 Eq. 2.7 worked example, IS-GPS-200
and IERS Bulletin C (leap seconds, GPS week roll-overs), pygeomag's
``decimal_year_from_date`` (independent library), SOFA/ERFA ``c2t06a``, ``pnm06a``
+ ``gst06a`` and ``gc2gd`` (independent implementations), seed extracts 000 §2.1
and 001 §2.1 for the orbital frames, and analytic solutions.
"""

from __future__ import annotations

import datetime

import erfa
import numpy as np
import pytest
from pygeomag import decimal_year_from_date

from plant.constants import R_EQ_WGS84_M, R_POLAR_WGS84_M
from plant.environment import frames as fr
from plant.environment import time as tm

MU = 3.986004415e14


# --- time ------------------------------------------------------------------------------------

def test_julian_date_seed001_worked_example():
    """JD(2019-04-30 12:00:00 UTC) = 2458604.0 (seed thesis 001, Eq. 2.7 worked example)."""
    jd1, jd2 = tm.jd_from_calendar_utc(2019, 4, 30, 12, 0, 0.0)
    assert jd1 + jd2 == pytest.approx(2458604.0, abs=1e-9)
    assert sum(tm.jd_from_iso_utc("2019-04-30T12:00:00Z")) == pytest.approx(2458604.0, abs=1e-9)


@pytest.mark.parametrize("iso, week, tow", [
    # GPS time origin (IS-GPS-200 §20.3.3.5.2.4): week 0, TOW 0
    ("1980-01-06T00:00:00Z", 0, 0.0),
    # first week-number roll-over: week 1024 began 1999-08-22 00:00:00 GPS
    # = 1999-08-21 23:59:47 UTC (GPS-UTC = 13 s then; IERS Bulletin C)
    ("1999-08-21T23:59:47Z", 1024, 0.0),
    # second roll-over: week 2048 began 2019-04-07 00:00:00 GPS = 2019-04-06 23:59:42 UTC
    ("2019-04-06T23:59:42Z", 2048, 0.0),
    # 2017-01-01 00:00:00 UTC: 13510 days = 1930 weeks after the origin, GPS-UTC = 18 s
    ("2017-01-01T00:00:00Z", 1930, 18.0),
])
def test_gps_week_tow_published_instants(iso, week, tow):
    jd1, jd2 = tm.jd_from_iso_utc(iso)
    w, s = tm.gps_week_tow(jd1, jd2)
    assert w == week
    assert s == pytest.approx(tow, abs=1e-6)
    # single-float JD input: resolution of a double JD (~40 us) is the tolerance
    w1, s1 = tm.gps_week_tow(jd1 + jd2)
    assert (w1 == week and s1 == pytest.approx(tow, abs=1e-4)) or \
           (w1 == week - 1 and s1 == pytest.approx(604800.0, abs=1e-4))


def test_gps_time_of_week_microsecond_resolution():
    """TOW advances by exactly the elapsed time (two-part JD: sub-microsecond)."""
    epoch = tm.Epoch.from_iso("2026-03-20T12:00:00Z")
    w0, s0 = epoch.gps_week_tow(0)
    w1, s1 = epoch.gps_week_tow(123_456_789)
    assert w1 == w0
    assert s1 - s0 == pytest.approx(123.456789, abs=1e-6)


def test_tt_minus_utc_leap_seconds():
    """TT - UTC = 32.184 s + (TAI - UTC): 64.184 s at J2000 (TAI-UTC 32 s) and
    69.184 s in 2026 (37 s since 2017-01-01; IERS Bulletin C)."""
    for jd_utc, expect_s in [(2451545.0, 64.184), (2461120.0, 69.184)]:
        tt1, tt2 = tm.utc_to_tt(*tm.split_jd(jd_utc))
        u1, u2 = tm.split_jd(jd_utc)
        assert ((tt1 - u1) + (tt2 - u2)) * 86400.0 == pytest.approx(expect_s, abs=1e-6)
        assert tm.jd_utc_from_tt(tm.jd_tt_from_utc(jd_utc)) == pytest.approx(jd_utc, abs=1e-9)


def test_elapsed_time_counts_the_leap_second():
    """Two SI seconds after 2016-12-31 23:59:59 UTC it is 2017-01-01 00:00:00 UTC,
    because 2016-12-31 23:59:60 existed (IERS Bulletin C 52)."""
    epoch = tm.Epoch.from_iso("2016-12-31T23:59:59Z")
    u1, u2 = epoch.jd_utc_parts(2_000_000)
    e1, e2 = tm.jd_from_calendar_utc(2017, 1, 1, 0, 0, 0.0)
    assert (u1 - e1) + (u2 - e2) == pytest.approx(0.0, abs=1e-11)
    # and the free function agrees with the Epoch method
    assert tm.jd_utc_at((epoch.jd1_utc, epoch.jd2_utc), 2_000_000) == pytest.approx(u1 + u2, abs=1e-9)
    # without a leap second, 2 s is 2 s of JD
    epoch2 = tm.Epoch.from_iso("2026-06-30T23:59:59Z")
    d1, d2 = epoch2.jd_utc_parts(2_000_000)
    assert ((d1 - epoch2.jd1_utc) + (d2 - epoch2.jd2_utc)) * 86400.0 == pytest.approx(2.0, abs=1e-6)


@pytest.mark.parametrize("y, mo, d", [(2020, 7, 2), (2025, 1, 1), (2023, 7, 2), (2024, 12, 31), (2028, 3, 1)])
def test_decimal_year_matches_pygeomag(y, mo, d):
    """At midnight the decimal year equals pygeomag's decimal_year_from_date (the WMM
    convention: year + days elapsed / days in year); 2020-07-02 -> 2020.5 exactly."""
    jd = sum(tm.jd_from_calendar_utc(y, mo, d))
    assert tm.decimal_year(jd) == pytest.approx(decimal_year_from_date(datetime.date(y, mo, d)), abs=1e-12)


def test_decimal_year_fraction_of_day():
    """Noon of 2023-07-02 (day 183 of a 365-day year): 2023 + 182.5/365 (analytic)."""
    jd = sum(tm.jd_from_calendar_utc(2023, 7, 2, 12))
    assert tm.decimal_year(jd) == pytest.approx(2023 + 182.5 / 365.0, abs=1e-12)


# --- GCRF <-> ITRF -----------------------------------------------------------------------------

_INSTANTS = [(2451545.0, 0.0), (2461024.5, 0.3123456), (2458604.5, 0.77), (2461500.5, 0.01)]


def _tt(jd1, jd2):
    return erfa.taitt(*erfa.utctai(jd1, jd2))


@pytest.mark.parametrize("jd1, jd2", _INSTANTS)
def test_gcrf_to_itrf_matches_erfa_c2t06a(jd1, jd2):
    """R equals SOFA iauC2t06a with xp = yp = 0 and UT1 = UTC to 2e-10 rad; the
    remainder is the TIO locator s' (|s'| < 1e-10 rad this century), neglected."""
    r, _ = fr.gcrf_to_itrf(jd1, jd2)
    tt1, tt2 = _tt(jd1, jd2)
    r_ref = erfa.c2t06a(tt1, tt2, jd1, jd2, 0.0, 0.0)
    assert np.abs(r - r_ref).max() < 2e-10
    assert np.abs(r @ r.T - np.eye(3)).max() < 1e-14


@pytest.mark.parametrize("jd1, jd2", _INSTANTS)
def test_gcrf_to_itrf_matches_equinox_based_chain(jd1, jd2):
    """The CIO-based R equals the equinox-based R3(GAST) @ NPB (SOFA iauPnm06a and
    iauGst06a, IAU 2006/2000A) to 1e-11 rad: two routes through the same theory."""
    r, _ = fr.gcrf_to_itrf(jd1, jd2)
    tt1, tt2 = _tt(jd1, jd2)
    npb = erfa.pnm06a(tt1, tt2)
    gst = erfa.gst06a(jd1, jd2, tt1, tt2)
    r_equinox = erfa.rxr(erfa.rz(gst, np.eye(3)), npb)
    assert np.abs(r - r_equinox).max() < 1e-11


def test_rotation_rate_and_velocity_transform():
    """dR/dt matches a central difference of R over +-1 s to 1e-11 /s: the remainder is
    the neglected dC/dt, the precession rate of ~50 arcsec/yr = 7.7e-12 rad/s
    (5e-5 m/s at LEO radius); and v_itrf = R v - omega x r_itrf (analytic identity)."""
    jd1, jd2 = 2461024.5, 0.3
    r, rdot = fr.gcrf_to_itrf(jd1, jd2)
    rp, _ = fr.gcrf_to_itrf(jd1, jd2 + 1.0 / 86400.0)
    rm, _ = fr.gcrf_to_itrf(jd1, jd2 - 1.0 / 86400.0)
    assert np.abs(rdot - (rp - rm) / 2.0).max() < 1e-11
    r_gcrf = np.array([5356261.0, 1948983.0, 3310326.0])
    v_gcrf = np.array([-4476.052, 4317.133, 4680.555])
    r_itrf, v_itrf = fr.state_gcrf_to_itrf(r_gcrf, v_gcrf, r, rdot)
    omega = np.array([0.0, 0.0, fr.OMEGA_ERA_RADPS])
    assert np.allclose(v_itrf, r @ v_gcrf - np.cross(omega, r_itrf), atol=1e-9)
    back_r, back_v = fr.state_itrf_to_gcrf(r_itrf, v_itrf, r, rdot)
    assert np.allclose(back_r, r_gcrf, atol=1e-8) and np.allclose(back_v, v_gcrf, atol=1e-11)


def _angle_between(r1, r2):
    # rotation angle of r1^T r2 (small-angle form)
    d = r1.T @ r2
    return 0.5 * np.linalg.norm([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])


@pytest.mark.parametrize("cadence_s, bound_rad", [(60.0, 1e-13), (600.0, 2e-12), (3600.0, 1e-10)])
def test_cached_rotation_error_against_full(cadence_s, bound_rad):
    """Measured error of GcrfItrfCache (C interpolated linearly on a fixed TT grid,
    ERA exact) against the full evaluation, over 2 days sampled every 997 s.
    Measured: 5e-15 rad at 60 s (round-off), 4.9e-13 rad at 600 s, 1.8e-11 rad at
    1 h (0.1 mm at LEO radius); the error grows as cadence^2 (linear interpolation
    of the slowly curving nutation). dR/dt inherits the same relative error."""
    cache = fr.GcrfItrfCache(cadence_s)
    worst = 0.0
    jd1 = 2461024.5
    for k in range(0, 2 * 86400, 997):
        jd2 = k / 86400.0
        rc, rdc = cache.gcrf_to_itrf(jd1, jd2)
        rf, rdf = fr.gcrf_to_itrf(jd1, jd2)
        worst = max(worst, _angle_between(rc, rf), np.abs(rc - rf).max())
        assert np.abs(rdc - rdf).max() < 2.0 * bound_rad * fr.OMEGA_ERA_RADPS
    assert worst < bound_rad


def test_cache_result_independent_of_call_history():
    """The grid is fixed in time: a fresh cache and a cache that has walked there
    give bit-identical matrices (needed for bit-identical runs)."""
    walked = fr.GcrfItrfCache(60.0)
    for k in range(50):
        walked.gcrf_to_itrf(2461024.5, k * 7.3 / 86400.0)
    fresh = fr.GcrfItrfCache(60.0)
    t = (2461024.5, 49 * 7.3 / 86400.0 + 1.234e-5)
    assert np.array_equal(walked.gcrf_to_itrf(*t)[0], fresh.gcrf_to_itrf(*t)[0])


# --- WGS-84 -------------------------------------------------------------------------------------

def test_geodetic_matches_erfa_and_round_trips():
    """ECEF -> geodetic equals SOFA iauGc2gd (Fukushima 2006, WGS-84) to < 1 mm in
    height and 1e-10 rad; geodetic -> ECEF -> geodetic round-trips to < 1 um,
    from 1 km below the ellipsoid to GEO, all latitudes including near the poles."""
    rng = np.random.default_rng(np.random.SeedSequence(20261213))
    lat = np.concatenate([rng.uniform(-np.pi / 2, np.pi / 2, 300),
                          [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, 0.0]])
    lon = rng.uniform(-np.pi, np.pi, lat.size)
    h = np.concatenate([rng.uniform(-1e3, 3.6e7, 300), [400e3, 0.0, 2e5, 1e7]])
    llh = np.stack([lat, lon, h], axis=-1)
    xyz = fr.geodetic_to_ecef(llh)
    back = fr.ecef_to_geodetic(xyz)
    xyz2 = fr.geodetic_to_ecef(back)
    assert np.abs(xyz2 - xyz).max() < 1e-6
    assert np.abs(back[:, 2] - h).max() < 1e-6
    for p, g in zip(xyz, back):
        elong, phi, height = erfa.gc2gd(1, p)
        assert abs(height - g[2]) < 1e-3
        assert abs(phi - g[0]) < 1e-10


def test_geodetic_analytic_points():
    """On the equator h = |r| - a; on the pole h = z - b (WGS-84 a, b; analytic)."""
    g = fr.ecef_to_geodetic(np.array([[R_EQ_WGS84_M + 500e3, 0.0, 0.0],
                                      [0.0, 0.0, R_POLAR_WGS84_M + 500e3]]))
    assert g[0] == pytest.approx([0.0, 0.0, 500e3], abs=1e-9)
    assert g[1, 0] == pytest.approx(np.pi / 2, abs=1e-12)
    assert g[1, 2] == pytest.approx(500e3, abs=1e-6)


# --- orbital frames -----------------------------------------------------------------------------

R0 = np.array([5356261.0, 1948983.0, 3310326.0])       # seed extract 000 §7, Phase II start
V0 = np.array([-4476.052, 4317.133, 4680.555])


def test_ntw_definition_seed000():
    """NTW rows [N; T; W]: T = v/|v|, W = h/|h|, N = T x W = (v x h)/|v x h|
    (seed 000 §4.2.2 / Vallado's right-handed NTW; §2.1's N = W x T is the
    left-handed sign slip noted in seed extract 000 §2.1)."""
    m = fr.dcm_eci_to_ntw(R0, V0)
    assert np.allclose(m @ m.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-14)
    h = np.cross(R0, V0)
    n_seed = np.cross(V0 / np.linalg.norm(V0), h)
    assert np.allclose(m[0], n_seed / np.linalg.norm(n_seed), atol=1e-15)
    assert m @ V0 == pytest.approx([0.0, np.linalg.norm(V0), 0.0], abs=1e-9)
    assert (m @ R0)[0] > 0.0 and (m @ R0)[2] == pytest.approx(0.0, abs=1e-8)
    # circular equatorial orbit: NTW = (x, y, z) exactly
    assert np.allclose(fr.dcm_eci_to_ntw(np.array([7e6, 0, 0]), np.array([0, 7.5e3, 0])), np.eye(3))


def test_rsw_definition_seed001():
    """RSW rows [r; theta; h] with theta = h x r (seed thesis 001 Eq. 2.8 'LVLH'):
    r maps to [|r|, 0, 0], v has no W component, the radial velocity is r.v/|r|."""
    m = fr.dcm_eci_to_rsw(R0, V0)
    assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-14)
    assert m @ R0 == pytest.approx([np.linalg.norm(R0), 0.0, 0.0], abs=1e-8)
    v_rsw = m @ V0
    assert v_rsw[2] == pytest.approx(0.0, abs=1e-10)
    assert v_rsw[0] == pytest.approx(R0 @ V0 / np.linalg.norm(R0), abs=1e-10)
    assert v_rsw[1] == pytest.approx(np.linalg.norm(np.cross(R0, V0)) / np.linalg.norm(R0), abs=1e-9)


def test_orbital_frames_vectorised():
    """Stacks of states give the same matrices as one at a time."""
    rng = np.random.default_rng(np.random.SeedSequence(7))
    r = rng.normal(size=(5, 3)) * 7e6
    v = rng.normal(size=(5, 3)) * 7e3
    for f in (fr.dcm_eci_to_ntw, fr.dcm_eci_to_rsw):
        stacked = f(r, v)
        assert stacked.shape == (5, 3, 3)
        for k in range(5):
            assert np.array_equal(stacked[k], f(r[k], v[k]))
