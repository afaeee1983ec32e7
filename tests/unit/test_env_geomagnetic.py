"""WMM2025 / WMMHR2025 evaluator against NOAA's published test values and pygeomag.

References:
- NOAA NCEI / BGS, "The US/UK World Magnetic Model for 2025-2030: Technical Report"
  (Dec. 2024): Table 6 test values (WMM2025_TEST_VALUES.txt), Table 3b worked example;
  the high-precision WMM2025_TestValues.txt and WMMHR2025_TEST_VALUES.txt files
  (rows shipped in plant/environment/data/, see their headers).
- pygeomag 1.1.0 (an independent pure-Python implementation of the NOAA algorithm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plant.environment import geomagnetic as gm

DATA = Path(gm.__file__).parent / "data"


@pytest.fixture(scope="module")
def wmm():
    return gm.load_model("WMM2025")


@pytest.fixture(scope="module")
def wmmhr():
    return gm.load_model("WMMHR2025")


def test_coefficient_files_read(wmm, wmmhr):
    """WMM2025.COF: degree 12, epoch 2025.0, g10 = -29351.8 nT, g10dot = 12.0 nT/yr,
    h11 = 4545.4 nT (report Table 2; first coefficient rows of the .COF files)."""
    assert wmm.n_max == 12 and wmm.epoch_year == 2025.0
    assert wmm.g_nT[1, 0] == pytest.approx(-29351.8, abs=1e-9)
    assert wmm.g_dot_nTpyr[1, 0] == pytest.approx(12.0, abs=1e-9)
    assert wmm.h_nT[1, 1] == pytest.approx(4545.4, abs=1e-9)
    assert wmmhr.n_max == 133
    assert wmmhr.g_nT[1, 0] == pytest.approx(-29351.7976, abs=1e-9)


def test_wmm2025_report_table6_all_values(wmm):
    """All 12 rows of the report's Table 6 (2025.0 and 2027.5; 0 and 100 km):
    X, Y, Z, H, F within 0.1 nT; I, D within 0.01 deg; rates within 0.1 nT/yr and
    0.01 deg/yr (the table is printed to 0.1 nT, 0.01 deg); grid variation within
    0.01 deg where tabulated (|lat| > 55 deg)."""
    d = np.genfromtxt(DATA / "wmm_2025_test_values.txt", comments="#")
    assert d.shape == (12, 19)
    e = gm.elements_geodetic(wmm, d[:, 2], d[:, 3], d[:, 1] * 1e3, d[:, 0])
    np.testing.assert_allclose(e.x_nT, d[:, 4], atol=0.1)
    np.testing.assert_allclose(e.y_nT, d[:, 5], atol=0.1)
    np.testing.assert_allclose(e.z_nT, d[:, 6], atol=0.1)
    np.testing.assert_allclose(e.h_nT, d[:, 7], atol=0.1)
    np.testing.assert_allclose(e.f_nT, d[:, 8], atol=0.1)
    np.testing.assert_allclose(e.incl_deg, d[:, 9], atol=0.01)
    np.testing.assert_allclose(e.decl_deg, d[:, 10], atol=0.01)
    np.testing.assert_allclose(e.x_dot_nTpyr, d[:, 12], atol=0.1)
    np.testing.assert_allclose(e.y_dot_nTpyr, d[:, 13], atol=0.1)
    np.testing.assert_allclose(e.z_dot_nTpyr, d[:, 14], atol=0.1)
    np.testing.assert_allclose(e.h_dot_nTpyr, d[:, 15], atol=0.1)
    np.testing.assert_allclose(e.f_dot_nTpyr, d[:, 16], atol=0.1)
    np.testing.assert_allclose(e.incl_dot_degpyr, d[:, 17], atol=0.01)
    np.testing.assert_allclose(e.decl_dot_degpyr, d[:, 18], atol=0.01)
    gv = gm.grid_variation_deg(d[:, 2], d[:, 3], e.decl_deg)
    np.testing.assert_allclose(gv, d[:, 11], atol=0.01)      # NaN rows compare equal


def test_wmm2025_high_precision_rows(wmm):
    """Rows of NOAA's 100-point WMM2025_TestValues.txt (printed to 1e-6 nT): X, Y, Z, H,
    F within 1e-3 nT (the file's X carries a known residue of up to 7.2e-4 nT against
    exact evaluation), D and I within half the printed 0.01 deg."""
    p = np.genfromtxt(DATA / "wmm_2025_test_values_precise.txt", comments="#")
    e = gm.elements_geodetic(wmm, p[:, 2], p[:, 3], p[:, 1] * 1e3, p[:, 0])
    np.testing.assert_allclose(e.decl_deg, p[:, 4], atol=0.006)
    np.testing.assert_allclose(e.incl_deg, p[:, 5], atol=0.006)
    for k, got in enumerate([e.h_nT, e.x_nT, e.y_nT, e.z_nT, e.f_nT]):
        np.testing.assert_allclose(got, p[:, 6 + k], atol=1e-3)


def test_wmm2025_report_table3b_worked_example(wmm):
    """Report Table 3b (2027.5, 100 km, 80 S, 240 E), printed to ten decimals:
    phi' = -1.3951289589 rad, r = 6457402.3484473705 m, X = 5983.9760496518,
    Y = 14760.1359757868, Z = -49317.6706154255, F = 51825.6907172314 nT,
    D = 1.1856308407 rad, I = -1.2584221541 rad."""
    r, s_c, c_c = gm._geodetic_to_geocentric(np.radians(-80.0), 100e3, gm.R_EQ_WGS84_M, gm.E2_WGS84)
    assert np.arctan2(s_c, c_c) == pytest.approx(-1.3951289589, abs=1e-10)
    assert r == pytest.approx(6457402.3484473705, abs=1e-6)
    e = gm.elements_geodetic(wmm, -80.0, 240.0, 100e3, 2027.5)
    assert float(e.x_nT) == pytest.approx(5983.9760496518, abs=1e-8)
    assert float(e.y_nT) == pytest.approx(14760.1359757868, abs=1e-8)
    assert float(e.z_nT) == pytest.approx(-49317.6706154255, abs=1e-8)
    assert float(e.f_nT) == pytest.approx(51825.6907172314, abs=1e-8)
    assert np.radians(float(e.decl_deg)) == pytest.approx(1.1856308407, abs=1e-10)
    assert np.radians(float(e.incl_deg)) == pytest.approx(-1.2584221541, abs=1e-10)


def test_wmmhr2025_published_rows(wmmhr):
    """WMMHR2025_TEST_VALUES.txt rows (NOAA, printed to 1e-6 nT, 0.01 deg, 1e-6 deg/yr):
    components within 1e-3 nT, angles within 0.006 deg, rates within 1e-5."""
    d = np.genfromtxt(DATA / "wmm_hr2025_test_values.txt", comments="#")
    e = gm.elements_geodetic(wmmhr, d[:, 2], d[:, 3], d[:, 1] * 1e3, d[:, 0])
    np.testing.assert_allclose(e.decl_deg, d[:, 4], atol=0.006)
    np.testing.assert_allclose(e.incl_deg, d[:, 5], atol=0.006)
    for k, got in enumerate([e.h_nT, e.x_nT, e.y_nT, e.z_nT, e.f_nT]):
        np.testing.assert_allclose(got, d[:, 6 + k], atol=1e-3)
    np.testing.assert_allclose(e.decl_dot_degpyr, d[:, 11], atol=1e-5)
    np.testing.assert_allclose(e.incl_dot_degpyr, d[:, 12], atol=1e-5)
    for k, got in enumerate([e.h_dot_nTpyr, e.x_dot_nTpyr, e.y_dot_nTpyr, e.z_dot_nTpyr, e.f_dot_nTpyr]):
        np.testing.assert_allclose(got, d[:, 13 + k], atol=1e-5)


def test_agrees_with_pygeomag_at_random_points(wmm, wmmhr):
    """pygeomag 1.1.0 (independent implementation): X, Y, Z within 1e-4 nT (rounding of
    two float64 sums of ~5e4 nT) for WMM2025 at 40 random points (0-850 km,
    2025.0-2029.9) and for WMMHR2025 at 3 (its pure-Python degree-133 call is slow)."""
    from pygeomag import GeoMag

    rng = np.random.default_rng(np.random.SeedSequence(20251))
    lat = rng.uniform(-89.9, 89.9, 40)
    lon = rng.uniform(-180.0, 180.0, 40)
    alt_km = rng.uniform(0.0, 850.0, 40)
    year = rng.uniform(2025.0, 2029.9, 40)
    e = gm.elements_geodetic(wmm, lat, lon, alt_km * 1e3, year)
    ref = GeoMag(coefficients_file=str(gm.cof_path("WMM2025")))
    for i in range(40):
        r = ref.calculate(glat=lat[i], glon=lon[i], alt=alt_km[i], time=year[i])
        assert e.x_nT[i] == pytest.approx(r.x, abs=1e-4)
        assert e.y_nT[i] == pytest.approx(r.y, abs=1e-4)
        assert e.z_nT[i] == pytest.approx(r.z, abs=1e-4)
    e_hr = gm.elements_geodetic(wmmhr, lat[:3], lon[:3], alt_km[:3] * 1e3, year[:3])
    ref_hr = GeoMag(coefficients_file=str(gm.cof_path("WMMHR2025")), high_resolution=True)
    for i in range(3):
        r = ref_hr.calculate(glat=lat[i], glon=lon[i], alt=alt_km[i], time=year[i])
        assert e_hr.x_nT[i] == pytest.approx(r.x, abs=1e-4)
        assert e_hr.y_nT[i] == pytest.approx(r.y, abs=1e-4)
        assert e_hr.z_nT[i] == pytest.approx(r.z, abs=1e-4)


def _geodetic_to_ecef(lat_deg, lon_deg, h_m):
    # Textbook WGS-84 geodetic -> ECEF (Vallado 4th ed., eq. 3-7); written out here so
    # the test does not depend on the module under test.
    a, e2 = 6378137.0, 6.69437999014e-3
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    return np.stack([(n + h_m) * np.cos(lat) * np.cos(lon), (n + h_m) * np.cos(lat) * np.sin(lon),
                     (n * (1 - e2) + h_m) * np.sin(lat)], -1)


def test_ecef_path_equals_geodetic_ned_rotated(wmm):
    """The geocentric-only ECEF path equals the geodetic NED elements rotated to ECEF
    with the geodetic NED->ECEF matrix (Vallado 4th ed., eq. 3-28 style), to 1e-6 nT,
    at LEO-like points including both geographic poles (the Y'/cos(phi') limit)."""
    lat = np.array([51.6, -33.0, 0.0, 89.999, 90.0, -90.0, 10.0])
    lon = np.array([-20.0, 150.0, 0.0, 45.0, 0.0, 0.0, 179.0])
    h = np.array([400e3, 210e3, 550e3, 300e3, 300e3, 300e3, 0.0])
    year = 2026.3
    e = gm.elements_geodetic(wmm, lat, lon, h, year)
    r_ecef = _geodetic_to_ecef(lat, lon, h)
    b = gm.field_ecef_nT(wmm, r_ecef, year)
    la, lo = np.radians(lat), np.radians(lon)
    north = np.stack([-np.sin(la) * np.cos(lo), -np.sin(la) * np.sin(lo), np.cos(la)], -1)
    east = np.stack([-np.sin(lo), np.cos(lo), 0 * lo], -1)
    down = np.stack([-np.cos(la) * np.cos(lo), -np.cos(la) * np.sin(lo), -np.sin(la)], -1)
    expected = e.x_nT[:, None] * north + e.y_nT[:, None] * east + e.z_nT[:, None] * down
    np.testing.assert_allclose(b, expected, atol=1e-6)
    # single-point call returns (3,)
    assert gm.field_ecef_nT(wmm, r_ecef[0], year).shape == (3,)


def test_eci_and_body_rotations(wmm):
    """ECI and body vectors are the ECEF field under the given rotations: with
    C = R_z(theta) (GCRF->ITRF) b_eci = C^T b_ecef, and for q_ib a rotation by phi about
    body x, b_body = R_x(phi)^T b_eci (analytic rotation matrices)."""
    theta, phi = 0.7, -1.1
    c = np.array([[np.cos(theta), np.sin(theta), 0], [-np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    r_eci = np.array([4.0e6, -3.5e6, 3.9e6])
    b_ecef = gm.field_ecef_nT(wmm, c @ r_eci, 2025.5)
    b_eci = gm.field_eci_nT(wmm, r_eci, 2025.5, c)
    np.testing.assert_allclose(b_eci, c.T @ b_ecef, atol=1e-9)
    q = np.array([np.cos(phi / 2), np.sin(phi / 2), 0.0, 0.0])
    rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
    b_body = gm.field_body_nT(wmm, r_eci, 2025.5, c, q)
    np.testing.assert_allclose(b_body, rx.T @ b_eci, atol=1e-9)
    assert np.linalg.norm(b_body) == pytest.approx(np.linalg.norm(b_ecef), rel=1e-12)


def test_outside_validity_raises(wmm):
    """WMM2025 is valid 2025.0 <= t < 2030.0 (report, section 1)."""
    with pytest.raises(ValueError):
        gm.elements_geodetic(wmm, 0.0, 0.0, 0.0, 2030.0)
    with pytest.raises(ValueError):
        gm.field_ecef_nT(wmm, np.array([7e6, 0, 0]), 2024.9)
