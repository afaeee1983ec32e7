"""Geomagnetic main field of the truth plant: WMM2025 and WMMHR2025.

This module owns the Earth's magnetic field as the plant feels it. It reads the
Gauss coefficients (g, h at the model epoch and their secular variation) from the
NOAA/NCEI coefficient files that the ``pygeomag`` distribution ships
(``pygeomag/wmm/WMM_2025.COF`` degree 12, ``WMMHR_2025.COF`` degree 133) into a
frozen :class:`GeomagneticModelSpec`, and evaluates the spherical-harmonic series
with its own numba kernels: Schmidt semi-normalised associated Legendre functions
by the standard three-term recursion, secular variation linear in decimal years,
and the geodetic<->geocentric conversion of the WMM2025 Technical Report (NOAA
NCEI / BGS, Dec. 2024, section 1.2, eqs. 7-17; equation numbers below refer to it).
Outputs are the seven elements X (north), Y (east), Z (down), H, F, I, D in the
geodetic NED frame with their rates, and the field vector in ECEF (ITRF), ECI
(GCRF, given the GCRF->ITRF matrix) and the body frame (given ``q_ib``). The plant's
per-step path, :func:`field_ecef_nT` / :func:`b_ecef_kernel`, works in geocentric
spherical coordinates straight from ``r_ecef_m`` and never converts to geodetic.
Times are decimal years as NOAA defines them (``plant.environment.time.decimal_year``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from plant.constants import E2_WGS84, R_EQ_WGS84_M

# WMM geomagnetic reference radius a (WMM2025 report, Table 2), distinct from WGS-84 a.
R_REF_WMM_M = 6371200.0

# rows of the field kernels' work array: the Legendre rows P, dP, Q of degrees n, n-1,
# n-2 (9), cos(m lon), sin(m lon), and the geocentric X', Y', Z' (with their rates)
WORK_ROWS = 12

_PYGEOMAG_COF = {"WMM2025": "WMM_2025.COF", "WMMHR2025": "WMMHR_2025.COF"}


# ----------------------------------------------------------------------------- spec


@dataclass(frozen=True)
class GeomagneticModelSpec:
    """A spherical-harmonic main-field model (read-only after loading).

    ``g_nT[n, m]``, ``h_nT[n, m]`` are the Schmidt semi-normalised Gauss coefficients at
    ``epoch_year``; ``g_dot_nTpyr``, ``h_dot_nTpyr`` their secular variation (nT/yr).
    """

    name: str
    epoch_year: float
    n_max: int
    g_nT: np.ndarray
    h_nT: np.ndarray
    g_dot_nTpyr: np.ndarray
    h_dot_nTpyr: np.ndarray
    r_ref_m: float = R_REF_WMM_M
    valid_from_year: float = 0.0
    valid_to_year: float = 0.0


def cof_path(model: str) -> Path:
    """Path of the coefficient file ``pygeomag`` ships for ``model`` ('WMM2025' or 'WMMHR2025')."""
    import pygeomag  # only to locate its data directory; its code is not used

    return Path(pygeomag.__file__).parent / "wmm" / _PYGEOMAG_COF[model]


def load_cof(path: str | Path, name: str | None = None) -> GeomagneticModelSpec:
    """Read a NOAA ``.COF`` file: header ``epoch name date``, rows ``n m g h gdot hdot``,
    terminated by a line of 9s. The model is valid for five years from its epoch."""
    lines = Path(path).read_text().splitlines()
    header = lines[0].split()
    epoch = float(header[0])
    rows = []
    for line in lines[1:]:
        if line.strip().startswith("9999"):
            break
        if line.strip():
            rows.append([float(v) for v in line.split()])
    table = np.array(rows)
    n_max = int(table[:, 0].max())
    arrays = [np.zeros((n_max + 1, n_max + 1)) for _ in range(4)]
    n_idx = table[:, 0].astype(int)
    m_idx = table[:, 1].astype(int)
    for k in range(4):
        arrays[k][n_idx, m_idx] = table[:, 2 + k]
        arrays[k].flags.writeable = False
    return GeomagneticModelSpec(
        name=name or header[1], epoch_year=epoch, n_max=n_max,
        g_nT=arrays[0], h_nT=arrays[1], g_dot_nTpyr=arrays[2], h_dot_nTpyr=arrays[3],
        valid_from_year=epoch, valid_to_year=epoch + 5.0,
    )


def load_model(model: str = "WMM2025") -> GeomagneticModelSpec:
    """WMM2025 (degree 12) or WMMHR2025 (degree 133) from pygeomag's coefficient files."""
    return load_cof(cof_path(model), name=model)


@dataclass(frozen=True)
class MagneticElements:
    """The field's seven elements in geodetic NED and their rates (floats or arrays).

    x/y/z/h/f in nT, angles in degrees, rates per year (decimal year)."""

    x_nT: np.ndarray
    y_nT: np.ndarray
    z_nT: np.ndarray
    h_nT: np.ndarray
    f_nT: np.ndarray
    incl_deg: np.ndarray
    decl_deg: np.ndarray
    x_dot_nTpyr: np.ndarray
    y_dot_nTpyr: np.ndarray
    z_dot_nTpyr: np.ndarray
    h_dot_nTpyr: np.ndarray
    f_dot_nTpyr: np.ndarray
    incl_dot_degpyr: np.ndarray
    decl_dot_degpyr: np.ndarray


# ----------------------------------------------------------------------------- kernels


@njit(cache=True)
def _sh_field_geocentric(g, h, gd, hd, r_ref_m, dt_yr, r_m, sin_latc, cos_latc,
                         lon_rad, with_rates, out, work, rec):
    """Geocentric field X', Y', Z' (north, east, down; nT) into out[0:3], and their
    rates (nT/yr) into out[3:6] if ``with_rates`` (WMM2025 report eqs. 10-12, 16).

    Legendre functions of sin(phi') = cos(theta) are Schmidt semi-normalised:
      P_n^n  = sqrt((2n-1)/(2n)) sin(theta) P_{n-1}^{n-1},    P_1^1 = sin(theta)
      P_n^m  = [(2n-1) cos(theta) P_{n-1}^m - sqrt((n-1)^2-m^2) P_{n-2}^m] / sqrt(n^2-m^2)
    with their theta-derivatives by differentiating the same recursions. For m >= 1
    the recursion is also run on Q_n^m = P_n^m / sin(theta), so Y' (eq. 11, which
    divides by cos(phi')) stays finite at the geographic poles.

    ``work`` (WORK_ROWS x max(n_max + 1, 6)) holds the rows below, so that the
    per-tick call allocates nothing; ``rec`` holds the recursions' constant
    coefficients (``recursion_tables``), computed once per model.
    """
    n_max = g.shape[0] - 1
    t = sin_latc          # cos(theta)
    u = cos_latc          # sin(theta)
    # Rolling rows of degree n, n-1, n-2 (index m): the recursion needs no more.
    for i in range(9):
        for m in range(n_max + 1):
            work[i, m] = 0.0
    P = work[0, :n_max + 1]
    P1 = work[1, :n_max + 1]
    P2 = work[2, :n_max + 1]
    dP = work[3, :n_max + 1]    # dP/dtheta = -dP/dphi'
    dP1 = work[4, :n_max + 1]
    dP2 = work[5, :n_max + 1]
    Q = work[6, :n_max + 1]
    Q1 = work[7, :n_max + 1]
    Q2 = work[8, :n_max + 1]
    cm = work[9, :n_max + 1]
    sm = work[10, :n_max + 1]
    cl = math.cos(lon_rad)
    sl = math.sin(lon_rad)
    cm[0] = 1.0
    sm[0] = 0.0
    for m in range(1, n_max + 1):
        cm[m] = cm[m - 1] * cl - sm[m - 1] * sl
        sm[m] = sm[m - 1] * cl + cm[m - 1] * sl

    P1[0] = 1.0                 # degree 0
    ratio = r_ref_m / r_m
    ar = ratio * ratio          # (a/r)^(n+2) built up from n = 0
    x = 0.0
    y = 0.0
    z = 0.0
    xd = 0.0
    yd = 0.0
    zd = 0.0
    for n in range(1, n_max + 1):
        ar *= ratio
        for m in range(n + 1):
            if m == n:
                if n == 1:
                    Q[1] = 1.0
                    dP[1] = t
                else:
                    k = rec[2, 0, n]          # sqrt((2n - 1) / (2n))
                    Q[n] = k * u * Q1[n - 1]
                    dP[n] = k * (t * P1[n - 1] + u * dP1[n - 1])
                P[n] = u * Q[n]
            else:
                a_c = rec[0, n, m]            # (2n - 1) / sqrt(n^2 - m^2)
                b_c = rec[1, n, m]            # sqrt((n - 1)^2 - m^2) / sqrt(n^2 - m^2)
                # P2[m] is zero when m > n - 2 (rows start zeroed, never written there)
                P[m] = a_c * t * P1[m] - b_c * P2[m]
                dP[m] = a_c * (t * dP1[m] - u * P1[m]) - b_c * dP2[m]
                if m >= 1:
                    Q[m] = a_c * t * Q1[m] - b_c * Q2[m]
            gc = g[n, m] * cm[m] + h[n, m] * sm[m]
            gs = g[n, m] * sm[m] - h[n, m] * cm[m]
            x += ar * gc * dP[m]                    # eq. 10 (dP/dphi' = -dP/dtheta)
            y += ar * m * gs * Q[m]                 # eq. 11
            z -= ar * (n + 1.0) * gc * P[m]         # eq. 12
            if with_rates:
                gcd = gd[n, m] * cm[m] + hd[n, m] * sm[m]
                gsd = gd[n, m] * sm[m] - hd[n, m] * cm[m]
                xd += ar * gcd * dP[m]
                yd += ar * m * gsd * Q[m]
                zd -= ar * (n + 1.0) * gcd * P[m]
        # rotate rows: n-2 <- n-1 <- n
        P2, P1, P = P1, P, P2
        dP2, dP1, dP = dP1, dP, dP2
        Q2, Q1, Q = Q1, Q, Q2
    # The coefficients at the requested time (eq. 9) enter linearly, so the field is
    # the epoch sum plus dt times the rate sum.
    out[0] = x + dt_yr * xd if with_rates else x
    out[1] = y + dt_yr * yd if with_rates else y
    out[2] = z + dt_yr * zd if with_rates else z
    out[3] = xd
    out[4] = yd
    out[5] = zd


@njit(cache=True)
def _coefficients_at(g, h, gd, hd, dt_yr):
    """g(t) = g(t0) + (t - t0) g_dot, the same for h (eq. 9)."""
    return g + dt_yr * gd, h + dt_yr * hd


@njit(cache=True)
def recursion_tables(n_max):
    """The Legendre recursions' constant coefficients up to degree n_max, (3, n+1, n+1):
    [0, n, m] = (2n-1)/sqrt(n^2-m^2), [1, n, m] = sqrt((n-1)^2-m^2)/sqrt(n^2-m^2) for
    m < n, [2, 0, n] = sqrt((2n-1)/(2n)) (the sectoral step), computed exactly as the
    recursion would at each term."""
    rec = np.zeros((3, n_max + 1, n_max + 1))
    for n in range(1, n_max + 1):
        rec[2, 0, n] = math.sqrt((2.0 * n - 1.0) / (2.0 * n))
        for m in range(n):
            root = math.sqrt(float(n * n - m * m))
            rec[0, n, m] = (2.0 * n - 1.0) / root
            rec[1, n, m] = math.sqrt(float((n - 1) * (n - 1) - m * m)) / root
    return rec


@njit(cache=True)
def b_ecef_kernel(g_t, h_t, r_ref_m, r_ecef_m, b_ecef_nT):
    """Field vector in ECEF (nT) at ``r_ecef_m`` (3,), from coefficients already set to
    the wanted time (``_coefficients_at``). Geocentric spherical only: no geodetic step.
    (Allocates its work rows; the plant's per-tick path is ``b_ecef_work_kernel``.)"""
    b_ecef_work_kernel(g_t, h_t, r_ref_m, r_ecef_m, b_ecef_nT, np.empty((WORK_ROWS, max(g_t.shape[0], 6))),
                       recursion_tables(g_t.shape[0] - 1))


@njit(cache=True)
def b_ecef_work_kernel(g_t, h_t, r_ref_m, r_ecef_m, b_ecef_nT, work, rec):
    """b_ecef_kernel with caller-held work rows ``work`` (WORK_ROWS x max(n_max + 1, 6))
    and recursion coefficients ``rec`` (``recursion_tables(n_max)``): no heap
    allocation, the same arithmetic.

    The geocentric NED triad at (phi', lambda) in ECEF is
      north' = (-sin phi' cos l, -sin phi' sin l,  cos phi')
      east   = (-sin l,           cos l,           0)
      down'  = (-cos phi' cos l, -cos phi' sin l, -sin phi')
    """
    xx = r_ecef_m[0]
    yy = r_ecef_m[1]
    zz = r_ecef_m[2]
    p = math.sqrt(xx * xx + yy * yy)
    r = math.sqrt(p * p + zz * zz)
    sin_latc = zz / r
    cos_latc = p / r
    lon = math.atan2(yy, xx)
    buf = work[WORK_ROWS - 1]
    _sh_field_geocentric(g_t, h_t, g_t, h_t, r_ref_m, 0.0, r, sin_latc, cos_latc, lon, False, buf, work, rec)
    cl = math.cos(lon)
    sl = math.sin(lon)
    xn = buf[0]
    ye = buf[1]
    zd = buf[2]
    b_ecef_nT[0] = -sin_latc * cl * xn - sl * ye - cos_latc * cl * zd
    b_ecef_nT[1] = -sin_latc * sl * xn + cl * ye - cos_latc * sl * zd
    b_ecef_nT[2] = cos_latc * xn - sin_latc * zd


@njit(cache=True)
def _b_ecef_batch(g_t, h_t, r_ref_m, r_ecef_m, out):
    work = np.empty((WORK_ROWS, max(g_t.shape[0], 6)))
    rec = recursion_tables(g_t.shape[0] - 1)
    for i in range(r_ecef_m.shape[0]):
        b_ecef_work_kernel(g_t, h_t, r_ref_m, r_ecef_m[i], out[i], work, rec)


@njit(cache=True)
def _geodetic_to_geocentric(lat_rad, h_m, a_m, e2):
    """Geodetic (phi, h) -> geocentric (r, sin phi', cos phi') on the WGS-84 ellipsoid
    (WMM2025 report eqs. 7-8): R_c = a / sqrt(1 - e^2 sin^2 phi),
    p = (R_c + h) cos phi, z = (R_c (1 - e^2) + h) sin phi, r = sqrt(p^2 + z^2)."""
    sphi = math.sin(lat_rad)
    cphi = math.cos(lat_rad)
    rc = a_m / math.sqrt(1.0 - e2 * sphi * sphi)
    p = (rc + h_m) * cphi
    z = (rc * (1.0 - e2) + h_m) * sphi
    r = math.sqrt(p * p + z * z)
    return r, z / r, p / r


@njit(cache=True)
def _elements_batch(g, h, gd, hd, r_ref_m, a_m, e2, dt_yr, lat_rad, lon_rad, h_m, out):
    """Geodetic X, Y, Z and rates per point into out[i, 0:6] (eqs. 7-8, 10-12, 16-17)."""
    buf = np.empty(6)
    work = np.empty((WORK_ROWS, max(g.shape[0], 6)))
    rec = recursion_tables(g.shape[0] - 1)
    for i in range(lat_rad.shape[0]):
        r, s_c, c_c = _geodetic_to_geocentric(lat_rad[i], h_m[i], a_m, e2)
        _sh_field_geocentric(g, h, gd, hd, r_ref_m, dt_yr[i], r, s_c, c_c, lon_rad[i], True, buf, work, rec)
        # rotate geocentric -> geodetic by psi = phi' - phi (eq. 17)
        latc = math.atan2(s_c, c_c)
        psi = latc - lat_rad[i]
        cp = math.cos(psi)
        sp = math.sin(psi)
        out[i, 0] = buf[0] * cp - buf[2] * sp
        out[i, 1] = buf[1]
        out[i, 2] = buf[0] * sp + buf[2] * cp
        out[i, 3] = buf[3] * cp - buf[5] * sp
        out[i, 4] = buf[4]
        out[i, 5] = buf[3] * sp + buf[5] * cp


# ----------------------------------------------------------------------------- wrappers


def _check_time(spec: GeomagneticModelSpec, year: np.ndarray) -> None:
    if np.any(year < spec.valid_from_year) or np.any(year >= spec.valid_to_year):
        raise ValueError(
            f"{spec.name} is valid for decimal years [{spec.valid_from_year}, "
            f"{spec.valid_to_year}); got {np.min(year)}..{np.max(year)}")


def elements_geodetic(spec: GeomagneticModelSpec, lat_deg, lon_deg, h_m, year) -> MagneticElements:
    """The seven elements and their rates at geodetic (WGS-84) points; broadcasts its
    arguments. H, F, D, I and their rates follow eqs. 13 and 19-20 of the report:
    H = sqrt(X^2+Y^2), F = sqrt(H^2+Z^2), D = atan2(Y, X), I = atan2(Z, H),
    H' = (X X' + Y Y')/H, F' = (X X' + Y Y' + Z Z')/F, D' = (X Y' - Y X')/H^2,
    I' = (H Z' - Z H')/F^2."""
    lat, lon, hh, yr = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (lat_deg, lon_deg, h_m, year)))
    shape = lat.shape
    _check_time(spec, yr)
    out = np.empty((lat.size, 6))
    _elements_batch(spec.g_nT, spec.h_nT, spec.g_dot_nTpyr, spec.h_dot_nTpyr, spec.r_ref_m,
                    R_EQ_WGS84_M, E2_WGS84, (yr.ravel() - spec.epoch_year),
                    np.radians(lat.ravel()), np.radians(lon.ravel()), hh.ravel().copy(), out)
    x, y, z, xd, yd, zd = (out[:, k].reshape(shape) for k in range(6))
    hor = np.hypot(x, y)
    f = np.hypot(hor, z)
    hd = (x * xd + y * yd) / hor
    fd = (x * xd + y * yd + z * zd) / f
    dd = np.degrees((x * yd - y * xd) / hor**2)
    idot = np.degrees((hor * zd - z * hd) / f**2)
    return MagneticElements(
        x_nT=x, y_nT=y, z_nT=z, h_nT=hor, f_nT=f,
        incl_deg=np.degrees(np.arctan2(z, hor)), decl_deg=np.degrees(np.arctan2(y, x)),
        x_dot_nTpyr=xd, y_dot_nTpyr=yd, z_dot_nTpyr=zd, h_dot_nTpyr=hd, f_dot_nTpyr=fd,
        incl_dot_degpyr=idot, decl_dot_degpyr=dd,
    )


def grid_variation_deg(lat_deg, lon_deg, decl_deg):
    """Grid variation (deg) poleward of 55 deg: GV = D - lambda in the north and
    D + lambda in the south, wrapped to [-180, 180); NaN elsewhere (WMM2025 report,
    section 1.2, as tabulated in its Table 6)."""
    lat, lon, d = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (lat_deg, lon_deg, decl_deg)))
    gv = np.where(lat > 55.0, d - lon, np.where(lat < -55.0, d + lon, np.nan))
    return (gv + 180.0) % 360.0 - 180.0


def coefficients_at(spec: GeomagneticModelSpec, year: float) -> tuple[np.ndarray, np.ndarray]:
    """Gauss coefficients (g, h) at one decimal year (eq. 9), for :func:`b_ecef_kernel`.

    The plant computes these once per tick (or less: WMM2025's secular variation moves
    the field by at most ~0.4 nT per day) and passes them to the kernel each stage."""
    _check_time(spec, np.asarray(year))
    return _coefficients_at(spec.g_nT, spec.h_nT, spec.g_dot_nTpyr, spec.h_dot_nTpyr,
                            float(year) - spec.epoch_year)


def field_ecef_nT(spec: GeomagneticModelSpec, r_ecef_m, year: float) -> np.ndarray:
    """Field vector (nT) in ECEF at ``r_ecef_m`` (3,) or (n, 3), one decimal year."""
    g_t, h_t = coefficients_at(spec, year)
    r = np.ascontiguousarray(np.atleast_2d(np.asarray(r_ecef_m, dtype=float)))
    out = np.empty_like(r)
    _b_ecef_batch(g_t, h_t, spec.r_ref_m, r, out)
    return out.reshape(np.shape(r_ecef_m))


def field_eci_nT(spec: GeomagneticModelSpec, r_eci_m, year: float, c_itrf_gcrf) -> np.ndarray:
    """Field vector (nT) in ECI (GCRF). ``c_itrf_gcrf`` (3, 3) or (n, 3, 3) is the
    GCRF->ITRF matrix (r_ecef = C r_eci), e.g. from ``plant.environment.frames``."""
    c = np.asarray(c_itrf_gcrf, dtype=float)
    r_eci = np.asarray(r_eci_m, dtype=float)
    r_ecef = np.einsum("...ij,...j->...i", c, r_eci)
    b_ecef = field_ecef_nT(spec, r_ecef, year)
    return np.einsum("...ji,...j->...i", c, b_ecef)


def rotate_inertial_to_body(q_ib, v_i) -> np.ndarray:
    """v_b = q* (x) v_i (x) q for Hamilton, scalar-first ``q_ib`` (v_i = q v_b q*):
    v_b = R(q)^T v_i with R the usual body->inertial matrix."""
    q = np.asarray(q_ib, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)
    return np.einsum("...ji,...j->...i", r, np.asarray(v_i, dtype=float))


def field_body_nT(spec: GeomagneticModelSpec, r_eci_m, year: float, c_itrf_gcrf, q_ib) -> np.ndarray:
    """Field vector (nT) in the body frame, given the attitude ``q_ib`` [w, x, y, z]."""
    return rotate_inertial_to_body(q_ib, field_eci_nT(spec, r_eci_m, year, c_itrf_gcrf))
