"""Onboard Sun ephemeris and cylindrical Earth shadow.

Owns the low-precision Sun vector of Markley & Crassidis 2014 (§10.2; seed
thesis 001 Eqs. 2.27–2.35, the Astronomical Almanac formulas of seed 000
Eqs. 20–26; ≈ 0.01° over 1950–2050), which is referred to the mean equator and
equinox of date and rotated here to GCRF with the IAU 1976 precession, and the
cylindrical shadow test of seed thesis 000 Eqs. 27–29.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from firmware_sim.onboard.frames import precession_matrix
from firmware_sim.orbit.models import R_EARTH_M

AU_M = 149597870700.0


def sun_position_eci_m(jd_tt: float) -> np.ndarray:
    """Earth → Sun vector in GCRF [m] (seed thesis 001 Eqs. 2.27–2.33)."""
    t = (jd_tt - 2451545.0) / 36525.0
    lam_m = np.radians((280.460 + 36000.771 * t) % 360.0)                   # Eq. 2.27
    m_sun = np.radians((357.5277233 + 35999.05034 * t) % 360.0)             # Eq. 2.28
    lam = (lam_m + np.radians(1.914666471) * np.sin(m_sun)
           + np.radians(0.019994643) * np.sin(2.0 * m_sun))                 # Eq. 2.30
    eps = np.radians(23.439291 - 0.0130042 * t)                             # Eq. 2.31
    dist_au = (1.000140612 - 0.016708617 * np.cos(m_sun)
               - 0.000139589 * np.cos(2.0 * m_sun))                         # Eq. 2.33
    e_mod = np.array((np.cos(lam), np.cos(eps) * np.sin(lam), np.sin(eps) * np.sin(lam)))
    return precession_matrix(jd_tt).T @ (dist_au * AU_M * e_mod)


@njit(cache=True)
def sun_kernel(r_eci_m, r_sun_eci_m, r_earth_m):
    """Unit vector satellite → Sun (seed thesis 001 Eqs. 2.34–2.35) and the
    cylindrical shadow flag (seed thesis 000 Eqs. 27–29) in one pass."""
    d = r_sun_eci_m - r_eci_m
    d = d / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    s = r_sun_eci_m / np.sqrt(r_sun_eci_m[0] * r_sun_eci_m[0] + r_sun_eci_m[1] * r_sun_eci_m[1]
                              + r_sun_eci_m[2] * r_sun_eci_m[2])
    along = r_eci_m[0] * s[0] + r_eci_m[1] * s[1] + r_eci_m[2] * s[2]
    perp = r_eci_m - along * s
    shadow = along < 0.0 and perp[0] * perp[0] + perp[1] * perp[1] + perp[2] * perp[2] < r_earth_m * r_earth_m
    return d, shadow


def sun_direction_from_sat(r_eci_m, r_sun_eci_m) -> np.ndarray:
    """Unit vector satellite → Sun (seed thesis 001 Eqs. 2.34–2.35)."""
    return sun_kernel(np.asarray(r_eci_m, float), np.asarray(r_sun_eci_m, float), R_EARTH_M)[0]


def in_shadow(r_eci_m, r_sun_eci_m, r_earth_m: float = R_EARTH_M) -> bool:
    """Cylindrical shadow: behind the Earth (cos θ < 0) and within R_E of the
    Earth–Sun line (seed thesis 000 Eqs. 27–29)."""
    return bool(sun_kernel(np.asarray(r_eci_m, float), np.asarray(r_sun_eci_m, float), float(r_earth_m))[1])
