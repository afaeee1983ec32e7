"""The Sun as the truth plant sees it: position, solar flux, and the Earth's shadow.

This module owns the Sun's geocentric position, the solar flux at the spacecraft,
and the fraction of the solar disc visible from the spacecraft (eclipse). The
per-tick position is the Astronomical Almanac low-precision formula quoted in seed
thesis 000 (Eqs. 20-26; accuracy 0.01 deg for 1950-2050), which gives mean-of-date
equatorial coordinates, rotated to GCRF with the IAU 1976 precession (Lieske et al.
1977; the 23 mas frame bias is below the formula's accuracy). ``sun_position_erfa_gcrf``
uses ERFA's ``epv00`` (SOFA iauEpv00, a fit to the VSOP2000 / DE405 ephemeris, a few
km) for reference and for tests; it is about 50 us per call against under 1 us.
The Almanac longitude includes the annual aberration (-20.5 arcsec), so its
direction is the apparent one a sun sensor sees; the ERFA position is geometric. The shadow is the conical
model with penumbra of Montenbruck & Gill (2000) §3.4.2 (two-disc overlap), with the
cylindrical model of seed thesis 000 (Eqs. 27-29) as an option. Kernels are
``numba.njit(cache=True)`` functions of float64 scalars and arrays.
"""

from __future__ import annotations

import math

import erfa
import numba as nb
import numpy as np

from plant.constants import (
    AU_M,
    DAYS_PER_JULIAN_CENTURY,
    JD_J2000,
    R_EARTH_SHADOW_M,
    R_SUN_M,
    SOLAR_FLUX_1AU_WPM2,
)

_DEG = math.pi / 180.0
_ARCSEC = _DEG / 3600.0


@nb.njit(cache=True, inline="always")
def _almanac_mod(jd: float):
    """(x, y, z) of the geocentric Sun [m], mean of date (the kernels' arithmetic as
    scalars, so that the per-tick GCRF kernel allocates nothing)."""
    n = jd - JD_J2000                                                  # Eq. 20
    lmean = (280.460 + 0.9856474 * n) % 360.0                          # Eq. 21
    g = ((357.528 + 0.9856003 * n) % 360.0) * _DEG                     # Eq. 22
    lam = (lmean + 1.915 * math.sin(g) + 0.020 * math.sin(2.0 * g)) * _DEG   # Eq. 23
    eps = (23.439 - 0.0000004 * n) * _DEG                              # Eq. 24
    r_au = 1.00014 - 0.01671 * math.cos(g) - 0.00014 * math.cos(2.0 * g)     # Eq. 25
    r = r_au * AU_M
    return (r * math.cos(lam),                                         # Eq. 26
            r * math.cos(eps) * math.sin(lam),
            r * math.sin(eps) * math.sin(lam))


@nb.njit(cache=True)
def sun_position_almanac_mod_kernel(jd: float, out: np.ndarray) -> None:
    """Geocentric Sun [m], mean equator and equinox of date, into out[0:3].

    Kernel signature: (jd float64, out float64[3]) -> None. ``jd`` is the Julian date
    (UT1 in the Almanac; using UTC or TT instead changes the result by < 0.001 deg).
    Astronomical Almanac low-precision formulae, as in seed thesis 000 Eqs. 20-26.
    """
    out[0], out[1], out[2] = _almanac_mod(jd)


@nb.njit(cache=True, inline="always")
def _precession_iau1976(jd_tt: float):
    """The nine elements of P (row-major) as scalars; see precession_iau1976_kernel."""
    t = (jd_tt - JD_J2000) / DAYS_PER_JULIAN_CENTURY
    zeta = (2306.2181 + (0.30188 + 0.017998 * t) * t) * t * _ARCSEC
    z = (2306.2181 + (1.09468 + 0.018203 * t) * t) * t * _ARCSEC
    theta = (2004.3109 + (-0.42665 - 0.041833 * t) * t) * t * _ARCSEC
    cz, sz = math.cos(zeta), math.sin(zeta)
    cZ, sZ = math.cos(z), math.sin(z)
    ct, st = math.cos(theta), math.sin(theta)
    return (cZ * ct * cz - sZ * sz, -cZ * ct * sz - sZ * cz, -cZ * st,
            sZ * ct * cz + cZ * sz, -sZ * ct * sz + cZ * cz, -sZ * st,
            st * cz, -st * sz, ct)


@nb.njit(cache=True)
def precession_iau1976_kernel(jd_tt: float, out: np.ndarray) -> None:
    """IAU 1976 precession matrix P (J2000 mean -> mean of date) into out[3,3].

    Kernel signature: (jd_tt float64, out float64[3,3]) -> None.
    P = R3(-z) R2(theta) R3(-zeta), angles of Lieske et al. (1977) (Vallado 4th ed.
    eq. 3-88; SOFA iauPrec76 / iauPmat76).
    """
    p = _precession_iau1976(jd_tt)
    for k in range(9):
        out[k // 3, k % 3] = p[k]


@nb.njit(cache=True)
def sun_position_almanac_gcrf_kernel(jd: float, out: np.ndarray) -> None:
    """Geocentric Sun [m] in GCRF (Almanac formula, precessed back to J2000) into out[0:3].

    Kernel signature: (jd float64, out float64[3]) -> None. r_gcrf = P^T r_mod.
    No heap allocation (the plant calls it every tick).
    """
    x, y, z = _almanac_mod(jd)
    p00, p01, p02, p10, p11, p12, p20, p21, p22 = _precession_iau1976(jd)
    out[0] = p00 * x + p10 * y + p20 * z
    out[1] = p01 * x + p11 * y + p21 * z
    out[2] = p02 * x + p12 * y + p22 * z


def sun_position_almanac_gcrf(jd: float) -> np.ndarray:
    """Geocentric Sun position [m] in GCRF, Almanac low precision (0.01 deg); see kernel."""
    out = np.empty(3)
    sun_position_almanac_gcrf_kernel(float(jd), out)
    return out


def sun_position_almanac_mod(jd: float) -> np.ndarray:
    """Geocentric Sun position [m], mean of date: seed thesis 000 Eqs. 20-26 verbatim."""
    out = np.empty(3)
    sun_position_almanac_mod_kernel(float(jd), out)
    return out


def sun_position_erfa_gcrf(jd1_tt: float, jd2_tt: float = 0.0) -> np.ndarray:
    """Geocentric Sun position [m] in GCRF (BCRS-aligned axes) from erfa.epv00 (TT, two-part).

    The geocentric Sun is minus the heliocentric Earth; accurate to a few km over
    1900-2100 (SOFA iauEpv00 documentation). Geometric, no light time.
    """
    pvh, _ = erfa.epv00(jd1_tt, jd2_tt)
    return -np.asarray(pvh["p"], dtype=float) * AU_M


# --- flux and shadow ---------------------------------------------------------------------

@nb.njit(cache=True)
def solar_flux_kernel(r_sat: np.ndarray, r_sun: np.ndarray) -> float:
    """Solar flux [W/m^2] at the spacecraft, 1361 W/m^2 scaled by (1 au / d)^2.

    Kernel signature: (r_sat float64[3], r_sun float64[3], same frame, m) -> float64.
    Not reduced by the shadow: multiply by the shadow fraction.
    """
    dx = r_sun[0] - r_sat[0]
    dy = r_sun[1] - r_sat[1]
    dz = r_sun[2] - r_sat[2]
    return SOLAR_FLUX_1AU_WPM2 * AU_M * AU_M / (dx * dx + dy * dy + dz * dz)


@nb.njit(cache=True)
def _segment_area(radius: float, half_angle: float) -> float:
    # circular segment r^2 (t - sin t cos t); series below 0.1 rad to avoid cancellation
    t = half_angle
    if t < 0.1:
        t2 = t * t
        f = t * t2 * (2.0 / 3.0 + t2 * (-2.0 / 15.0 + t2 * (4.0 / 315.0 - t2 * (2.0 / 2835.0))))
    else:
        f = t - math.sin(t) * math.cos(t)
    return radius * radius * f


@nb.njit(cache=True)
def shadow_fraction_conical_kernel(r_sat: np.ndarray, r_sun: np.ndarray,
                                   r_sun_radius: float, r_occulting: float) -> float:
    """Fraction of the solar disc visible from the spacecraft (1 sun, 0 umbra).

    Kernel signature: (r_sat float64[3], r_sun float64[3] geocentric, same frame [m],
    r_sun_radius float64 [m], r_occulting float64 [m]) -> float64.
    Montenbruck & Gill (2000) §3.4.2, eqs. 3.85-3.94: apparent radii
    a = asin(R_sun/|s - r|), b = asin(R_occ/|r|), separation c = angle between -r
    and s - r; overlap area of the two discs A = a^2 acos(x/a) + b^2 acos((c-x)/b)
    - c y with x = (c^2 + a^2 - b^2)/(2c), y = sqrt(a^2 - x^2) (eq. 3.92, evaluated
    as two circular segments for accuracy); fraction 1 - A/(pi a^2).
    Annular case (a > b, disc of Earth inside the Sun's) gives 1 - b^2/a^2.
    """
    dx = r_sun[0] - r_sat[0]
    dy = r_sun[1] - r_sat[1]
    dz = r_sun[2] - r_sat[2]
    d_sun = math.sqrt(dx * dx + dy * dy + dz * dz)
    d_occ = math.sqrt(r_sat[0] ** 2 + r_sat[1] ** 2 + r_sat[2] ** 2)
    a = math.asin(min(1.0, r_sun_radius / d_sun))
    b = math.asin(min(1.0, r_occulting / d_occ))
    cos_c = -(r_sat[0] * dx + r_sat[1] * dy + r_sat[2] * dz) / (d_occ * d_sun)
    c = math.acos(max(-1.0, min(1.0, cos_c)))
    if c >= a + b:
        return 1.0                      # discs apart: full sun
    if c <= b - a:
        return 0.0                      # Sun's disc wholly behind the Earth: umbra
    if c <= a - b:
        return 1.0 - (b * b) / (a * a)  # Earth's disc wholly inside the Sun's: annular
    x = (c * c + a * a - b * b) / (2.0 * c)
    y = math.sqrt(max(0.0, a * a - x * x))
    # M&G's A = a^2 acos(x/a) + b^2 acos((c-x)/b) - c y, regrouped as the two circular
    # segments r^2 (theta - sin(theta) cos(theta)) with half-angles from atan2: the
    # direct form loses ~6 digits to acos near 1 and to cancellation (b >> a in LEO).
    area = _segment_area(a, math.atan2(y, x)) + _segment_area(b, math.atan2(y, c - x))
    return 1.0 - area / (math.pi * a * a)


@nb.njit(cache=True)
def shadow_fraction_cylindrical_kernel(r_sat: np.ndarray, r_sun: np.ndarray,
                                       r_occulting: float) -> float:
    """Cylindrical shadow: 0 in eclipse, else 1 (seed thesis 000, Eqs. 27-29).

    Kernel signature: (r_sat float64[3], r_sun float64[3], r_occulting float64) -> float64.
    Eclipse iff the spacecraft is on the night side (r . s_hat < 0, theta > 90 deg)
    and its distance from the Earth-Sun line |r_perp| = |r - (r . s_hat) s_hat| < R_E.
    """
    ds = math.sqrt(r_sun[0] ** 2 + r_sun[1] ** 2 + r_sun[2] ** 2)
    sx, sy, sz = r_sun[0] / ds, r_sun[1] / ds, r_sun[2] / ds
    proj = r_sat[0] * sx + r_sat[1] * sy + r_sat[2] * sz               # Eq. 27 (times |r|)
    if proj >= 0.0:
        return 1.0
    px = r_sat[0] - proj * sx                                          # Eqs. 28-29
    py = r_sat[1] - proj * sy
    pz = r_sat[2] - proj * sz
    if px * px + py * py + pz * pz < r_occulting * r_occulting:
        return 0.0
    return 1.0


def shadow_fraction(r_sat_m: np.ndarray, r_sun_m: np.ndarray, model: str = "conical",
                    r_occulting_m: float = R_EARTH_SHADOW_M) -> float:
    """Visible fraction of the solar disc: model 'conical' (default) or 'cylindrical'."""
    rs = np.ascontiguousarray(r_sat_m, dtype=float)
    rn = np.ascontiguousarray(r_sun_m, dtype=float)
    if model == "conical":
        return shadow_fraction_conical_kernel(rs, rn, R_SUN_M, r_occulting_m)
    if model == "cylindrical":
        return shadow_fraction_cylindrical_kernel(rs, rn, r_occulting_m)
    raise ValueError(f"unknown shadow model {model!r}")


def solar_flux(r_sat_m: np.ndarray, r_sun_m: np.ndarray) -> float:
    """Solar flux [W/m^2] at the spacecraft (unshadowed); see ``solar_flux_kernel``."""
    return solar_flux_kernel(np.ascontiguousarray(r_sat_m, dtype=float),
                             np.ascontiguousarray(r_sun_m, dtype=float))
