"""Neutral atmosphere of the truth plant: density, temperature and mean molecular mass.

This module owns every atmosphere model the plant can fly through, behind one small
interface: a frozen spec (:class:`ExponentialAtmosphere`, :class:`TableAtmosphere`,
:class:`MsisAtmosphere`) and :func:`evaluate`, which returns an
:class:`AtmosphereSample` (mass density kg/m^3, temperature K, mean molecular mass
kg per molecule). The models are NRLMSIS 2.x through ``pymsis`` with F10.7, F10.7a
and Ap given by the scenario (never downloaded), batched, plus a cadence cache for
per-step use with its error measured in the tests (the same model called from
compiled code without pymsis's input handling, the plant's density refresh, is
``plant.environment.msis``: :func:`msis_pair_kernel`, :class:`MsisPointEvaluator`,
re-exported here); Vallado's piecewise exponential
model (Fundamentals of Astrodynamics and Applications, 4th ed., Table 8-4); a user
1-D altitude table interpolated log-linearly, with the table calibrated to seed
thesis 000 shipped in ``data/atm_seed000_table.csv``; and seed thesis 002's
rho = 1.3 exp(-h / 8.5 km) (its Eq. 2.1). The 1-D models also have numba kernels
(:func:`rho_exponential_kgpm3`, :func:`rho_table_kgpm3`) for the plant's native
per-stage callbacks. :func:`v_rel_eci` gives the wind of an atmosphere co-rotating
with the Earth. Altitudes are in metres; which altitude (geodetic, or spherical
|r| - R) a 1-D model is fed is the caller's choice and is stated by each scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from plant.constants import OMEGA_EARTH_RADPS
from plant.environment.msis import _MSIS_SPECIES_AMU, msis_gas_kernel
from plant.environment.msis import MsisPointEvaluator, msis_pair_kernel  # noqa: F401 - the compiled path, re-exported

DATA_DIR = Path(__file__).parent / "data"
SEED000_TABLE_CSV = DATA_DIR / "atm_seed000_table.csv"


@dataclass(frozen=True)
class AtmosphereSample:
    """Local state of the neutral gas (floats or arrays of one shape).

    ``mean_mass_kg`` is the mean mass per molecule (kg), as the speed ratio
    s = V / sqrt(2 k T / m) of the free-molecular plate model wants it; NaN where a
    model does not give it."""

    rho_kgpm3: np.ndarray
    temp_K: np.ndarray
    mean_mass_kg: np.ndarray


# ----------------------------------------------------------------------------- specs


@dataclass(frozen=True)
class ExponentialAtmosphere:
    """Piecewise exponential density: rho = rho0_k exp(-(h - h0_k) / H_k) in the band
    h0_k <= h < h0_{k+1} (Vallado 4th ed., §8.6.2 and Table 8-4). Below the first
    base the first band is extrapolated. Optional constant temperature and mean molecular mass
    (kg) for the plate model; NaN = not modelled."""

    name: str
    h0_m: np.ndarray
    rho0_kgpm3: np.ndarray
    scale_height_m: np.ndarray
    temp_K: float = math.nan
    mean_mass_kg: float = math.nan


@dataclass(frozen=True)
class TableAtmosphere:
    """1-D altitude table, interpolated linearly in ln(rho); outside the table the end
    segments' scale heights are extrapolated."""

    name: str
    h_m: np.ndarray
    ln_rho: np.ndarray
    temp_K: float = math.nan
    mean_mass_kg: float = math.nan


@dataclass(frozen=True)
class MsisAtmosphere:
    """NRLMSIS through pymsis with the scenario's solar and geomagnetic activity.

    ``f107_sfu`` is the previous day's F10.7, ``f107a_sfu`` its 81-day centred mean,
    ``ap`` the daily Ap (used for all seven Ap slots; storm-time mode is not used).
    ``version`` 2.1 (default), 2.0, or 0 (NRLMSISE-00). ``options`` is pymsis's list of
    25 switches (None = all on)."""

    f107_sfu: float
    f107a_sfu: float
    ap: float
    version: float = 2.1
    options: tuple | None = None
    name: str = "NRLMSIS"


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


# Vallado, Fundamentals of Astrodynamics and Applications, 4th ed. (2013), Table 8-4:
# base altitude h0 (km), nominal density rho0 (kg/m^3), scale height H (km).
_VALLADO_TABLE_8_4 = (
    (0, 1.225, 7.249), (25, 3.899e-2, 6.349), (30, 1.774e-2, 6.682),
    (40, 3.972e-3, 7.554), (50, 1.057e-3, 8.382), (60, 3.206e-4, 7.714),
    (70, 8.770e-5, 6.549), (80, 1.905e-5, 5.799), (90, 3.396e-6, 5.382),
    (100, 5.297e-7, 5.877), (110, 9.661e-8, 7.263), (120, 2.438e-8, 9.473),
    (130, 8.484e-9, 12.636), (140, 3.845e-9, 16.149), (150, 2.070e-9, 22.523),
    (180, 5.464e-10, 29.740), (200, 2.789e-10, 37.105), (250, 7.248e-11, 45.546),
    (300, 2.418e-11, 53.628), (350, 9.518e-12, 53.298), (400, 3.725e-12, 58.515),
    (450, 1.585e-12, 60.828), (500, 6.967e-13, 63.822), (600, 1.454e-13, 71.835),
    (700, 3.614e-14, 88.667), (800, 1.170e-14, 124.64), (900, 5.245e-15, 181.05),
    (1000, 3.019e-15, 268.00),
)


def vallado_exponential() -> ExponentialAtmosphere:
    """Vallado 4th ed. Table 8-4 exponential model (0-1000 km, extrapolated above)."""
    t = np.array(_VALLADO_TABLE_8_4)
    return ExponentialAtmosphere("Vallado Table 8-4", _frozen(t[:, 0] * 1e3), _frozen(t[:, 1]),
                                 _frozen(t[:, 2] * 1e3))


def seed002_exponential() -> ExponentialAtmosphere:
    """Seed thesis 002, Eq. 2.1: rho = 1.3 exp(-h / 8.5 km) kg/m^3, one band from h = 0.

    The thesis code feeds it spherical altitude |r| - 6378.137 km (extract-002 §2.5)."""
    return ExponentialAtmosphere("seed 002 Eq. 2.1", _frozen([0.0]), _frozen([1.3]), _frozen([8.5e3]))


def table_from_arrays(h_m, rho_kgpm3, name: str = "table", temp_K: float = math.nan,
                      mean_mass_kg: float = math.nan) -> TableAtmosphere:
    h = np.asarray(h_m, dtype=float)
    if np.any(np.diff(h) <= 0):
        raise ValueError("table altitudes must increase strictly")
    return TableAtmosphere(name, _frozen(h), _frozen(np.log(np.asarray(rho_kgpm3, dtype=float))),
                           temp_K, mean_mass_kg)


def load_table_csv(path: str | Path, name: str | None = None) -> TableAtmosphere:
    """CSV with '#' comments and columns ``alt_km, rho_kgpm3`` (header line allowed)."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    cols = [c.strip() for c in lines[0].split(",")]
    d = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return table_from_arrays(d[:, cols.index("alt_km")] * 1e3, d[:, cols.index("rho_kgpm3")],
                             name or Path(path).stem)


def seed000_table() -> TableAtmosphere:
    """The shipped 1-D profile calibrated to seed thesis 000 (see :func:`build_seed000_table`)."""
    return load_table_csv(SEED000_TABLE_CSV, "seed 000 calibrated table")


# ----------------------------------------------------------------------------- kernels


@njit(cache=True)
def rho_exponential_kgpm3(h_m, h0_m, rho0_kgpm3, scale_height_m):
    """Piecewise-exponential density at one altitude (Vallado 4th ed., §8.6.2 and Table 8-4)."""
    k = 0
    n = h0_m.shape[0]
    while k + 1 < n and h_m >= h0_m[k + 1]:
        k += 1
    return rho0_kgpm3[k] * math.exp(-(h_m - h0_m[k]) / scale_height_m[k])


@njit(cache=True)
def rho_table_kgpm3(h_m, h_tab_m, ln_rho_tab):
    """Log-linear interpolation of a density table at one altitude; the end segments
    are extended (constant scale height) outside the table."""
    n = h_tab_m.shape[0]
    k = np.searchsorted(h_tab_m, h_m) - 1
    if k < 0:
        k = 0
    elif k > n - 2:
        k = n - 2
    w = (h_m - h_tab_m[k]) / (h_tab_m[k + 1] - h_tab_m[k])
    return math.exp(ln_rho_tab[k] + w * (ln_rho_tab[k + 1] - ln_rho_tab[k]))


@njit(cache=True)
def _rho_exponential_batch(h_m, h0, rho0, hs, out):
    for i in range(h_m.shape[0]):
        out[i] = rho_exponential_kgpm3(h_m[i], h0, rho0, hs)


@njit(cache=True)
def _rho_table_batch(h_m, h_tab, ln_rho, out):
    for i in range(h_m.shape[0]):
        out[i] = rho_table_kgpm3(h_m[i], h_tab, ln_rho)


# ----------------------------------------------------------------------------- MSIS


def datetime64_from_jd_utc(jd_utc) -> np.ndarray:
    """UTC Julian date(s) -> numpy datetime64[us] (what pymsis takes). JD 2451545.0 is
    2000-01-01T12:00 UTC; the UTC day is taken as 86400 s (pymsis uses day of year and
    UT seconds only)."""
    us = np.round((np.asarray(jd_utc, dtype=float) - 2451545.0) * 86400e6).astype("int64")
    return np.datetime64("2000-01-01T12:00:00", "us") + us.astype("timedelta64[us]")


def msis_raw(spec: MsisAtmosphere, jd_utc, lat_deg, lon_deg, alt_m) -> np.ndarray:
    """pymsis.calculate output (n, 11) for aligned points (satellite fly-through mode).
    Geodetic latitude/longitude (deg) and altitude (m) on WGS-84."""
    import pymsis

    jd, lat, lon, alt = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float))
                                              for v in (jd_utc, lat_deg, lon_deg, alt_m)))
    n = jd.size
    kwargs = {} if spec.options is None else {"options": list(spec.options)}
    return pymsis.calculate(
        datetime64_from_jd_utc(jd.ravel()), lon.ravel(), lat.ravel(), alt.ravel() / 1e3,
        np.full(n, spec.f107_sfu), np.full(n, spec.f107a_sfu), np.full((n, 7), spec.ap),
        version=spec.version, **kwargs)


def _sample_from_msis(raw: np.ndarray) -> AtmosphereSample:
    out = np.empty((3, raw.shape[0]))
    msis_gas_kernel(raw, _MSIS_SPECIES_AMU, out)
    return AtmosphereSample(out[0], out[1], out[2])


@dataclass
class MsisCadenceState:
    """Mutable cache of the cadence path of :func:`msis_cached`.

    Every ``cadence_s`` of sim time MSIS is called (one batched call of three points)
    at the current position and +-``dh_m`` above/below it; in between, the density is
    carried with the local scale height H = 2 dh / ln(rho(h-dh)/rho(h+dh)) as
    rho = rho_k exp(-(h - h_k)/H_k), and T and the mean molecular mass are held."""

    cadence_s: float = 10.0
    dh_m: float = 2000.0
    t_last_s: float = -math.inf
    h_last_m: float = 0.0
    rho_last_kgpm3: float = 0.0
    scale_height_m: float = 1.0
    temp_K: float = math.nan
    mean_mass_kg: float = math.nan
    n_calls: int = field(default=0)


def msis_cached(spec: MsisAtmosphere, state: MsisCadenceState, t_s: float, jd_utc: float,
                lat_deg: float, lon_deg: float, alt_m: float) -> AtmosphereSample:
    """MSIS at one point through the cadence cache (see :class:`MsisCadenceState`)."""
    if t_s - state.t_last_s >= state.cadence_s or t_s < state.t_last_s:
        raw = msis_raw(spec, jd_utc, lat_deg, lon_deg,
                       np.array([alt_m - state.dh_m, alt_m, alt_m + state.dh_m]))
        s = _sample_from_msis(raw)
        state.t_last_s = t_s
        state.h_last_m = alt_m
        state.rho_last_kgpm3 = float(s.rho_kgpm3[1])
        state.scale_height_m = 2.0 * state.dh_m / math.log(s.rho_kgpm3[0] / s.rho_kgpm3[2])
        state.temp_K = float(s.temp_K[1])
        state.mean_mass_kg = float(s.mean_mass_kg[1])
        state.n_calls += 1
    rho = state.rho_last_kgpm3 * math.exp(-(alt_m - state.h_last_m) / state.scale_height_m)
    return AtmosphereSample(rho, state.temp_K, state.mean_mass_kg)


# ----------------------------------------------------------------------------- interface


def evaluate(spec, alt_m, lat_deg=None, lon_deg=None, jd_utc=None) -> AtmosphereSample:
    """Density, temperature and mean molecular mass of any atmosphere spec.

    1-D models use only ``alt_m``; MSIS needs geodetic ``lat_deg``, ``lon_deg`` and the
    UTC Julian date ``jd_utc`` too. Arguments broadcast; one batched call is made."""
    if isinstance(spec, MsisAtmosphere):
        shape = np.broadcast_shapes(*(np.shape(v) for v in (alt_m, lat_deg, lon_deg, jd_utc)))
        s = _sample_from_msis(msis_raw(spec, jd_utc, lat_deg, lon_deg, alt_m))
        return AtmosphereSample(*(v.reshape(shape) for v in (s.rho_kgpm3, s.temp_K, s.mean_mass_kg)))
    h = np.asarray(alt_m, dtype=float)
    flat = np.ascontiguousarray(h.ravel())
    out = np.empty_like(flat)
    if isinstance(spec, ExponentialAtmosphere):
        _rho_exponential_batch(flat, spec.h0_m, spec.rho0_kgpm3, spec.scale_height_m, out)
    elif isinstance(spec, TableAtmosphere):
        _rho_table_batch(flat, spec.h_m, spec.ln_rho, out)
    else:
        raise TypeError(f"not an atmosphere spec: {type(spec).__name__}")
    return AtmosphereSample(out.reshape(h.shape), np.full(h.shape, spec.temp_K),
                            np.full(h.shape, spec.mean_mass_kg))


def v_rel_eci(r_eci_m, v_eci_mps, omega_earth=OMEGA_EARTH_RADPS) -> np.ndarray:
    """Velocity relative to an atmosphere co-rotating with the Earth, v - w x r
    (seed thesis 000, §2.3 Eq. 3; Vallado 4th ed., §8.6.2).

    ``omega_earth`` is a rate (rad/s) about ECI z, or the Earth's angular-velocity
    vector in ECI (3,) for the exact spin axis (GCRF z and the CIP differ by < 0.4 deg
    this century, ~3 m/s of wind at LEO)."""
    w = np.asarray(omega_earth, dtype=float)
    if w.ndim == 0:
        w = np.array([0.0, 0.0, float(w)])
    return np.asarray(v_eci_mps, dtype=float) - np.cross(w, np.asarray(r_eci_m, dtype=float))


# ----------------------------------------------------------------------------- seed 000 table

# Seed thesis 000 calibration points (extract-000 §2.4: inverted from the thesis's
# reported drag range with C_d S = 0.022 m^2): (altitude km, density kg/m^3).
SEED000_CALIBRATION = ((210.4, 2.19e-10), (239.5, 9.33e-11))


def build_seed000_table(alt_km=None) -> tuple[np.ndarray, np.ndarray]:
    """Regenerate the seed-000 1-D profile (how data/atm_seed000_table.csv was made).

    1. NRLMSIS 2.1 global mean at F10.7 = F10.7a = 150 sfu, Ap = 15 (the activity
       extract-000 §2.4 finds consistent with the thesis), 2015-03-21 12:00 UTC
       (equinox, no date is given): density averaged over a 5 deg x 15 deg lat/lon
       grid weighted by cos(lat) (the longitudes sample all local times).
    2. A correction c(h) added to ln(rho), linear in h between the two calibration
       altitudes and held constant outside them, chosen so that the log-linear
       interpolation of the table passes exactly through both points of
       ``SEED000_CALIBRATION``. Returns (alt_km, rho_kgpm3)."""
    alt_km = np.arange(100.0, 1000.0 + 1e-9, 5.0) if alt_km is None else np.asarray(alt_km, float)
    import pymsis

    lats = np.arange(-87.5, 90.0, 5.0)
    lons = np.arange(0.0, 360.0, 15.0)
    date = np.datetime64("2015-03-21T12:00")
    raw = pymsis.calculate(date, lons, lats, alt_km, np.array([150.0]), np.array([150.0]),
                           np.full((1, 7), 15.0), version=2.1)
    rho = raw[0, ..., 0].astype(float)                       # (lon, lat, alt)
    wgt = np.cos(np.radians(lats))[None, :, None]
    ln_rho = np.log((rho * wgt).sum(axis=(0, 1)) / (wgt.sum() * len(lons)))

    (h1, r1), (h2, r2) = SEED000_CALIBRATION

    def interp(ln):  # ln rho of the table's log-linear interpolation at the two points
        return np.interp([h1, h2], alt_km, ln)

    # Interpolation is linear in the node values and c(h) is piecewise linear in
    # (c1, c2), so two probes of unit corrections give the exact 2x2 system.
    def shape(c1, c2):
        return np.interp(alt_km, [h1, h2], [c1, c2])

    base = interp(ln_rho)
    a = np.column_stack([interp(ln_rho + shape(1, 0)) - base, interp(ln_rho + shape(0, 1)) - base])
    c = np.linalg.solve(a, np.log([r1, r2]) - base)
    return alt_km, np.exp(ln_rho + shape(*c))
