"""Atmosphere models: NRLMSIS wiring and cache, Vallado Table 8-4, seed tables, co-rotation.

References are named per test: pymsis 0.13 called directly (independent library),
Vallado, Fundamentals of Astrodynamics and Applications 4th ed. Table 8-4, seed
extract 000 §2.4 calibration points, seed extract 002 §2.5 derived densities.
"""

from __future__ import annotations

import numpy as np
import pymsis
import pytest

from plant.environment import atmosphere as at
from plant.environment import msis


def _orbit_track(n=5600, dt_s=1.0, e=0.01):
    """A 350 km x 51.6 deg Keplerian track (about one orbit; ~+-70 km in altitude
    from e = 0.01) over a rotating spherical Earth, as (t, lat, lon, alt)."""
    mu, a, inc = 3.986004418e14, 6378137.0 + 350e3, np.radians(51.6)
    t = np.arange(n) * dt_s
    m_anom = np.sqrt(mu / a**3) * t
    ecc_anom = m_anom.copy()
    for _ in range(10):
        ecc_anom = m_anom + e * np.sin(ecc_anom)
    nu = 2 * np.arctan2(np.sqrt(1 + e) * np.sin(ecc_anom / 2), np.sqrt(1 - e) * np.cos(ecc_anom / 2))
    r = a * (1 - e * np.cos(ecc_anom))
    x, y, z = r * np.cos(nu), r * np.sin(nu) * np.cos(inc), r * np.sin(nu) * np.sin(inc)
    lon = (np.degrees(np.arctan2(y, x) - 7.292115e-5 * t) + 180.0) % 360.0 - 180.0
    return t, np.degrees(np.arcsin(z / r)), lon, r - 6378137.0


def test_msis_wiring_equals_pymsis_direct():
    """evaluate(MsisAtmosphere) returns exactly pymsis.calculate's density and
    temperature for the same inputs (pymsis 0.13, versions 2.1 and 0 = NRLMSISE-00)."""
    jd = 2460800.5 + np.array([0.0, 0.25, 0.5, 0.75])
    lat = np.array([-60.0, 0.0, 30.0, 80.0])
    lon = np.array([-170.0, 0.0, 45.0, 120.0])
    alt_m = np.array([150e3, 250e3, 400e3, 600e3])
    for version in (2.1, 0):
        spec = at.MsisAtmosphere(f107_sfu=180.0, f107a_sfu=160.0, ap=12.0, version=version)
        got = at.evaluate(spec, alt_m, lat, lon, jd)
        ref = pymsis.calculate(at.datetime64_from_jd_utc(jd), lon, lat, alt_m / 1e3,
                               np.full(4, 180.0), np.full(4, 160.0), np.full((4, 7), 12.0),
                               version=version)
        np.testing.assert_array_equal(got.rho_kgpm3, ref[:, pymsis.Variable.MASS_DENSITY])
        np.testing.assert_array_equal(got.temp_K, ref[:, pymsis.Variable.TEMPERATURE])
        # mean mass x total number density = MSIS total mass density (to its float32
        # rounding and species-weight rounding, 1e-3)
        n_tot = np.nansum(ref[:, 1:10].astype(float), axis=1)
        np.testing.assert_allclose(got.mean_mass_kg * n_tot, got.rho_kgpm3, rtol=1e-3)


def test_msis_datetime_conversion():
    """JD 2451545.0 = 2000-01-01T12:00 UTC (IAU definition of J2000 in the UTC-day sense);
    JD 2460800.5 = 2025-05-05T00:00 (erfa.jd2cal)."""
    assert at.datetime64_from_jd_utc(2451545.0) == np.datetime64("2000-01-01T12:00:00")
    assert at.datetime64_from_jd_utc(2460800.5) == np.datetime64("2025-05-05T00:00:00")


def test_msis_mean_molecular_mass_is_physical():
    """Mean molecular mass falls from ~N2/O mixtures to atomic O/He: about 24 amu at
    150 km and 15-18 amu at 300-500 km for moderate activity (NRLMSIS 2.1 species
    profiles; e.g. Picone et al. 2002, Fig. 1 composition)."""
    spec = at.MsisAtmosphere(150.0, 150.0, 15.0)
    s = at.evaluate(spec, np.array([150e3, 300e3, 500e3]), 30.0, 40.0, 2460800.5)
    amu = s.mean_mass_kg / 1.66053906660e-27
    assert 22.0 < amu[0] < 26.0
    assert 16.0 < amu[1] < 20.0
    assert 13.0 < amu[2] < 17.0


def test_msis_cadence_cache_error_measured():
    """Cached MSIS (3-point batched call every `cadence_s`, scale-height carry between)
    against direct pymsis calls at every second of one orbit (350 km, e = 0.01,
    51.6 deg): measured max |error| 0.58 % and RMS 0.17 % at 10 s, 3.8 % / 1.1 % at 60 s;
    asserted with margin. At a 1 s cadence the cache is exact."""
    t, lat, lon, alt = _orbit_track()
    jd = 2460800.5 + t / 86400.0
    spec = at.MsisAtmosphere(150.0, 150.0, 15.0)
    direct = at.evaluate(spec, alt, lat, lon, jd).rho_kgpm3
    bounds = {1.0: (0.0, 0.0), 10.0: (0.01, 0.003), 60.0: (0.06, 0.02)}
    for cadence, (max_bound, rms_bound) in bounds.items():
        state = at.MsisCadenceState(cadence_s=cadence)
        rho = np.array([at.msis_cached(spec, state, t[i], jd[i], lat[i], lon[i], alt[i]).rho_kgpm3
                        for i in range(t.size)])
        err = rho / direct - 1.0
        assert np.max(np.abs(err)) <= max_bound + 1e-12
        assert np.sqrt(np.mean(err**2)) <= rms_bound + 1e-12
        assert state.n_calls == int(np.ceil(t.size / cadence))


def test_vallado_table_8_4_band_bases():
    """At each band base the model returns Vallado Table 8-4's nominal density exactly;
    inside a band it follows rho0 exp(-(h-h0)/H): 210 km -> 2.789e-10 exp(-10/37.105)
    = 2.130e-10, 239.5 km -> 9.62e-11 (the values quoted in seed extract 000 §2.4)."""
    spec = at.vallado_exponential()
    table = np.array(at._VALLADO_TABLE_8_4)
    got = at.evaluate(spec, table[:, 0] * 1e3).rho_kgpm3
    np.testing.assert_allclose(got, table[:, 1], rtol=1e-12)
    assert float(at.evaluate(spec, 210e3).rho_kgpm3) == pytest.approx(2.130e-10, rel=1e-3)
    assert float(at.evaluate(spec, 239.5e3).rho_kgpm3) == pytest.approx(9.62e-11, rel=1e-3)
    assert float(at.evaluate(spec, 1000e3).rho_kgpm3) == pytest.approx(3.019e-15, rel=1e-12)


def test_seed000_table_hits_calibration_points():
    """The shipped 1-D table (data/atm_seed000_table.csv) gives rho(210.4 km) = 2.19e-10
    and rho(239.5 km) = 9.33e-11 kg/m^3 (seed extract 000 §2.4 and §8.3) within 1 %, and
    equals its documented recipe (build_seed000_table, NRLMSIS 2.1 via pymsis) to the
    file's 6 significant digits."""
    table = at.seed000_table()
    for alt_km, rho in at.SEED000_CALIBRATION:
        assert float(at.evaluate(table, alt_km * 1e3).rho_kgpm3) == pytest.approx(rho, rel=0.01)
    h_km, rho = at.build_seed000_table()
    np.testing.assert_allclose(table.h_m, h_km * 1e3)
    np.testing.assert_allclose(np.exp(table.ln_rho), rho, rtol=1e-5)
    # The implied scale height between the two points, ~34 km (extract 000 §2.4).
    h_scale = (239.5 - 210.4) / np.log(2.19e-10 / 9.33e-11)
    assert h_scale == pytest.approx(34.1, abs=0.1)


def test_seed002_exponential():
    """Seed 002 Eq. 2.1, rho = 1.3 exp(-h / 8.5 km): extract 002 §2.5 derived values
    rho(50) = 3.625e-3, rho(100) = 1.011e-5, rho(150) = 2.818e-8, rho(200) = 7.857e-11."""
    spec = at.seed002_exponential()
    got = at.evaluate(spec, np.array([50e3, 100e3, 150e3, 200e3])).rho_kgpm3
    np.testing.assert_allclose(got, [3.625e-3, 1.011e-5, 2.818e-8, 7.857e-11], rtol=5e-4)


def test_numba_kernels_equal_wrappers():
    """The scalar numba kernels the plant calls per stage equal the batched wrapper,
    and the table kernel is log-linear between nodes (analytic midpoint: geometric mean)."""
    v = at.vallado_exponential()
    for h in (95e3, 181e3, 333e3, 1200e3):
        assert at.rho_exponential_kgpm3(h, v.h0_m, v.rho0_kgpm3, v.scale_height_m) == \
            float(at.evaluate(v, h).rho_kgpm3)
    t = at.table_from_arrays([100e3, 200e3, 300e3], [1e-7, 1e-9, 1e-11])
    assert at.rho_table_kgpm3(150e3, t.h_m, t.ln_rho) == pytest.approx(1e-8, rel=1e-12)
    assert at.rho_table_kgpm3(350e3, t.h_m, t.ln_rho) == pytest.approx(1e-12, rel=1e-12)
    assert at.rho_table_kgpm3(50e3, t.h_m, t.ln_rho) == pytest.approx(1e-6, rel=1e-12)


def test_v_rel_eci_corotation():
    """v_rel = v - w x r (Vallado 4th ed., §8.6.2): at r = (7000 km, 0, 0) with
    v = (0, 7.5 km/s, 0) and w = 7.292115e-5 rad/s about z, v_rel_y = 7500 - 510.448 m/s;
    a polar position sees no co-rotation wind."""
    v = at.v_rel_eci(np.array([7.0e6, 0, 0]), np.array([0, 7.5e3, 0]))
    np.testing.assert_allclose(v, [0.0, 7500.0 - 7.292115e-5 * 7.0e6, 0.0], atol=1e-9)
    v2 = at.v_rel_eci(np.array([[0, 0, 7.0e6]]), np.array([[7.5e3, 0, 0]]), 7.292115e-5)
    np.testing.assert_allclose(v2, [[7.5e3, 0, 0]], atol=1e-9)
    w_vec = np.array([0.0, 0.0, 7.292115e-5])
    np.testing.assert_allclose(at.v_rel_eci([7.0e6, 0, 0], [0, 7.5e3, 0], w_vec), v, atol=1e-12)


def test_day_of_year_kernel_equals_numpy_calendar():
    """day_of_year_kernel (days since 1970 -> day of year) against numpy's datetime64
    calendar (proleptic Gregorian, what pymsis's date handling uses), 1800-2300."""
    days = np.arange(-62000, 120000, 7)
    d = days.astype("datetime64[D]")
    ref = (d - d.astype("datetime64[Y]")).astype(int) + 1
    got = np.array([msis.day_of_year_kernel(int(x)) for x in days])
    np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("version", [2.1, 2.0])
def test_msis_point_evaluator_equals_pymsis_calculate_bit_for_bit(version):
    """The plant's direct path into NRLMSIS (MsisPointEvaluator / msis_pair_kernel, which
    lays out pymsis's inputs itself) against pymsis.calculate (pymsis 0.13) for the same
    JD, position and activity: identical density and temperature at 300 random points
    1975-2055, 100-800 km; the mean mass equals evaluate()'s."""
    rng = np.random.default_rng(np.random.SeedSequence(7101))
    spec = at.MsisAtmosphere(f107_sfu=170.0, f107a_sfu=140.0, ap=9.0, version=version)
    ev = at.MsisPointEvaluator(spec)
    for _ in range(300):
        jd = 2451545.0 + rng.uniform(-9000.0, 20000.0)
        lat, lon, alt = rng.uniform(-90, 90), rng.uniform(-180, 180), rng.uniform(100e3, 800e3)
        rho0, rho1, t0, t1, m0, m1 = ev(jd, lat, lon, alt, 1000.0)
        raw = pymsis.calculate(at.datetime64_from_jd_utc(np.array([jd, jd])), np.array([lon, lon]),
                               np.array([lat, lat]), np.array([alt, alt + 1000.0]) / 1e3, np.full(2, 170.0),
                               np.full(2, 140.0), np.full((2, 7), 9.0), version=version)
        assert (rho0, rho1) == (raw[0, 0], raw[1, 0]) and (t0, t1) == (raw[0, 10], raw[1, 10])
        ref = at.evaluate(spec, np.array([alt, alt + 1000.0]), lat, lon, jd)
        assert (m0, m1) == tuple(ref.mean_mass_kg)


def test_msis_point_evaluator_restores_its_switches():
    """After another caller runs pymsis with other switches (diurnal off), the evaluator
    re-initialises the model's global switches to its own (pymsis.calculate's own
    rule): its density equals pymsis.calculate with the default switches again."""
    spec = at.MsisAtmosphere(f107_sfu=150.0, f107a_sfu=150.0, ap=15.0)
    ev = at.MsisPointEvaluator(spec)
    jd, lat, lon, alt = 2460800.3, 35.0, 120.0, 300e3
    args = (at.datetime64_from_jd_utc(np.array([jd])), np.array([lon]), np.array([lat]), np.array([alt / 1e3]),
            np.full(1, 150.0), np.full(1, 150.0), np.full((1, 7), 15.0))
    other = pymsis.calculate(*args, diurnal=0)[0, 0]
    rho = ev(jd, lat, lon, alt)[0]
    assert rho == pymsis.calculate(*args)[0, 0] and rho != other


def test_mean_mass_kernel_equals_the_species_weighted_mean():
    """msis_gas_kernel's mean molecular mass against sum(n_i m_i) / sum(n_i) in NumPy
    (IUPAC masses of the nine MSIS species, NaN species counted as zero), 1e-15."""
    raw = pymsis.calculate(np.datetime64("2025-05-05T06:00"), np.array([0.0, 90.0]), np.array([-30.0, 60.0]),
                           np.array([150.0, 400.0, 900.0]), np.array([150.0]), np.array([150.0]),
                           np.full((1, 7), 15.0)).reshape(-1, 11)
    out = np.empty((3, raw.shape[0]))
    msis.msis_gas_kernel(raw, msis._MSIS_SPECIES_AMU, out)
    n = np.nan_to_num(raw[:, 1:10].astype(float))
    np.testing.assert_allclose(out[2], (n @ msis._MSIS_SPECIES_AMU) * msis._AMU_KG / n.sum(axis=1), rtol=1e-15)
    np.testing.assert_array_equal(out[0], raw[:, 0])
    np.testing.assert_array_equal(out[1], raw[:, 10])
