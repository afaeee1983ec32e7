"""Onboard attitude references: the Sun and geomagnetic-field directions in ECI at the
estimated position, every cycle, with the slowly varying terms evaluated once per window.

Owns the split of the onboard reference model into its fast and slow parts.  Per
cycle (`references`, one compiled kernel): the Earth rotation R₃(−GAST) from GMST
(IAU 1982), the ECEF position, the WMM field there rotated to ECI, the direction
satellite → Sun and the cylindrical shadow test.  Per window (`slow_terms`, evaluated
at the window's centre): the precession–nutation matrix Pᵀ Nᵀ and the sidereal offset (the
equation of the equinoxes, frames.py), the Sun's geocentric position (sun.py) and the WMM coefficients
with their secular variation (wmm.py).  Holding a slow term over half a window of
`REFERENCE_WINDOW_S` = 10 s costs at most its rate × 5 s: the Sun's direction moves
≈ 1°/day (≤ 6e-5° = 0.2″; 5.75e-5° measured over an orbit); precession 50″/yr (≤ 1e-5″); nutation ≤ 2e-6″/s
(≤ 1e-5″, also in the equation of the equinoxes); the WMM secular variation
≤ 150 nT/yr (≤ 2.4e-5 nT of a ≥ 20 000 nT field, ≤ 1e-9 rad).  All of it is far below
the noise of the sensors it is compared with (coarse Sun sensors 2°, fine Sun sensor
0.2°, magnetometer 150 nT ≈ 0.3°) and below the onboard models' own accuracy (Sun
0.01°); tests/unit/test_fsw_onboard.py measures it against the
per-cycle evaluation.  Polar motion and UT1 − UTC stay out, as in frames.py.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from firmware_sim.onboard import frames, sun, wmm
from firmware_sim.onboard.time import decimal_year
from firmware_sim.orbit.models import R_EARTH_M

REFERENCE_WINDOW_S = 10.0   # slow terms held over windows of this length (see the module doc)


@dataclass(frozen=True)
class SlowTerms:
    """The slowly varying terms of one window: ``key`` (what it was evaluated for),
    ``c_gcrf_tod`` (3, 3) = Pᵀ Nᵀ, ``eqeq_rad`` (GAST − GMST of IAU 1982: frames.sidereal_offset_rad), ``r_sun_eci_m`` (3,),
    ``g_nT``, ``h_nT`` (13, 13) WMM coefficients at the window."""
    key: tuple
    c_gcrf_tod: np.ndarray
    eqeq_rad: float
    r_sun_eci_m: np.ndarray
    g_nT: np.ndarray
    h_nT: np.ndarray


def slow_terms(model: wmm.WmmModel, jd_utc: float, jd_tt: float, key: tuple = (),
               with_attitude: bool = True) -> SlowTerms:
    """Evaluate the slow terms at one epoch (UTC and TT Julian dates). Without the
    attitude references (`with_attitude=False`: a flight software that only rotates
    GPS fixes) the Sun and the WMM coefficients are left out (None)."""
    if not with_attitude:
        return SlowTerms(key, frames.precession_nutation_matrix(jd_tt),
                         frames.sidereal_offset_rad(jd_utc, jd_tt), None, None, None)
    g, h = wmm.coefficients_at(model, decimal_year(jd_utc))
    return SlowTerms(key, frames.precession_nutation_matrix(jd_tt), frames.sidereal_offset_rad(jd_utc, jd_tt),
                     sun.sun_position_eci_m(jd_tt), g, h)


def ecef_to_eci_matrix(slow: SlowTerms, jd_ut1: float) -> np.ndarray:
    """M with r_ECI = M r_ECEF at ``jd_ut1``, Earth rotation exact, precession and
    nutation from the window (frames.ecef_to_eci_matrix with the slow terms held)."""
    return frames.earth_rotation_kernel(slow.c_gcrf_tod, frames.gmst_rad(jd_ut1) + slow.eqeq_rad)


@njit(cache=True)
def _references_kernel(c_gcrf_tod, gast, r_eci, r_sun_eci, g, h, n_max, a_ref, r_earth):
    M = frames.earth_rotation_kernel(c_gcrf_tod, gast)
    r_ecef = np.empty(3)
    for i in range(3):
        r_ecef[i] = M[0, i] * r_eci[0] + M[1, i] * r_eci[1] + M[2, i] * r_eci[2]   # Mᵀ r
    b_ecef = wmm.field_kernel(r_ecef, g, h, n_max, a_ref)
    b_eci_T = np.empty(3)
    for i in range(3):
        b_eci_T[i] = (M[i, 0] * b_ecef[0] + M[i, 1] * b_ecef[1] + M[i, 2] * b_ecef[2]) * 1e-9
    s_eci, shadow = sun.sun_kernel(r_eci, r_sun_eci, r_earth)
    return s_eci, shadow, b_eci_T


def references(slow: SlowTerms, jd_ut1: float, r_eci_m) -> tuple[np.ndarray | None, np.ndarray]:
    """(unit satellite → Sun direction in ECI, or None in the Earth's shadow; the
    geomagnetic field in ECI [T]) at ``jd_ut1`` and the position ``r_eci_m``."""
    s_eci, shadow, b_eci_T = _references_kernel(
        slow.c_gcrf_tod, frames.gmst_rad(jd_ut1) + slow.eqeq_rad, np.asarray(r_eci_m, float), slow.r_sun_eci_m,
        slow.g_nT, slow.h_nT, wmm.N_MAX, wmm.WMM_REFERENCE_RADIUS_M, R_EARTH_M)
    return (None if shadow else s_eci), b_eci_T
