"""Approximate ECI (GCRF) ↔ ECEF (ITRF) rotation for the flight code.

Owns the onboard Earth orientation: r_GCRF = Pᵀ Nᵀ R₃(−GAST) r_ITRF with IAU 1976
precession (Lieske et al. 1977), the four largest nutation terms (Meeus 1998,
ch. 22: 0.5″ in Δψ, 0.1″ in Δε), GMST of IAU 1982 (Aoki et al. 1982) plus the
equation of the equinoxes.  Against IAU 2006/2000A (SOFA c2t06a, same UT1, no
polar motion) the rotation agrees within 0.1″ over 2015–2035 (≈ 3 m at orbit
radius; the unit test bounds it by 0.5″).  Not modelled: polar motion (≲ 0.5″,
≈ 15 m) and the frame bias (23 mas).  UT1 − UTC (``dut1_s``, |dut1| < 0.9 s)
must be supplied by the ground, since 1 s of it is 480 m along track at orbit
radius.  Velocities use v_ECI = M (v_ECEF + ω⊕ × r_ECEF).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from firmware_sim.mathutil import cross3
from firmware_sim.onboard.time import jd_tt_from_gps, jd_utc_from_gps
from firmware_sim.orbit.models import OMEGA_EARTH_RADPS

_AS2R = np.pi / (180.0 * 3600.0)


def _r1(a):
    c, s = np.cos(a), np.sin(a)
    return np.array(((1.0, 0.0, 0.0), (0.0, c, s), (0.0, -s, c)))


def _r2(a):
    c, s = np.cos(a), np.sin(a)
    return np.array(((c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c)))


def _r3(a):
    c, s = np.cos(a), np.sin(a)
    return np.array(((c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0)))


def precession_matrix(jd_tt: float) -> np.ndarray:
    """P: mean J2000 (≈ GCRF) → mean of date, IAU 1976 (Lieske et al. 1977)."""
    t = (jd_tt - 2451545.0) / 36525.0
    zeta = (2306.2181 * t + 0.30188 * t * t + 0.017998 * t ** 3) * _AS2R
    theta = (2004.3109 * t - 0.42665 * t * t - 0.041833 * t ** 3) * _AS2R
    z = (2306.2181 * t + 1.09468 * t * t + 0.018203 * t ** 3) * _AS2R
    return _r3(-z) @ _r2(theta) @ _r3(-zeta)


def _nutation(jd_tt):
    """Δψ, Δε, mean obliquity ε̄ [rad] (Meeus 1998, ch. 22, low-accuracy terms)."""
    t = (jd_tt - 2451545.0) / 36525.0
    om = np.radians(125.04452 - 1934.136261 * t)
    ls = np.radians(280.4665 + 36000.7698 * t)
    lm = np.radians(218.3165 + 481267.8813 * t)
    dpsi = (-17.20 * np.sin(om) - 1.32 * np.sin(2 * ls) - 0.23 * np.sin(2 * lm)
            + 0.21 * np.sin(2 * om)) * _AS2R
    deps = (9.20 * np.cos(om) + 0.57 * np.cos(2 * ls) + 0.10 * np.cos(2 * lm)
            - 0.09 * np.cos(2 * om)) * _AS2R
    eps = (84381.448 - 46.8150 * t - 0.00059 * t * t + 0.001813 * t ** 3) * _AS2R
    return dpsi, deps, eps


def gmst_rad(jd_ut1: float) -> float:
    """Greenwich mean sidereal time, IAU 1982 (Aoki et al. 1982), in [0, 2π)."""
    t = (jd_ut1 - 2451545.0) / 36525.0
    gmst_s = (67310.54841 + (876600.0 * 3600.0 + 8640184.812866) * t
              + 0.093104 * t * t - 6.2e-6 * t ** 3)
    return (gmst_s % 86400.0) / 86400.0 * 2.0 * np.pi


def equation_of_equinoxes_rad(jd_tt: float) -> float:
    """Δψ cos ε̄, the apparent minus the mean sidereal time."""
    dpsi, _, eps = _nutation(jd_tt)
    return dpsi * np.cos(eps)


def gast_rad(jd_ut1: float, jd_tt: float) -> float:
    """Greenwich apparent sidereal time: GMST (IAU 1982) + Δψ cos ε̄."""
    return gmst_rad(jd_ut1) + equation_of_equinoxes_rad(jd_tt)


def precession_nutation_matrix(jd_tt: float) -> np.ndarray:
    """Pᵀ Nᵀ: true equator and equinox of date → GCRF (the slowly varying part of
    the rotation; Earth rotation is the fast part, R₃(−GAST))."""
    dpsi, deps, eps = _nutation(jd_tt)
    N = _r1(-(eps + deps)) @ _r3(-dpsi) @ _r1(eps)     # mean of date → true of date
    return precession_matrix(jd_tt).T @ N.T


def ecef_to_eci_matrix(jd_utc: float, jd_tt: float, dut1_s: float = 0.0) -> np.ndarray:
    """M with r_ECI = M r_ECEF (GCRF ← ITRF, approximate; see module doc)."""
    return precession_nutation_matrix(jd_tt) @ _r3(-gast_rad(jd_utc + dut1_s / 86400.0, jd_tt))


@njit(cache=True)
def earth_rotation_kernel(c_gcrf_tod, gast):
    """M = (Pᵀ Nᵀ) R₃(−GAST) from the precession–nutation matrix and GAST [rad]."""
    c, s = np.cos(gast), np.sin(gast)
    M = np.empty((3, 3))
    for i in range(3):
        # R₃(−θ) = [[c, −s, 0], [s, c, 0], [0, 0, 1]]
        M[i, 0] = c_gcrf_tod[i, 0] * c + c_gcrf_tod[i, 1] * s
        M[i, 1] = c_gcrf_tod[i, 1] * c - c_gcrf_tod[i, 0] * s
        M[i, 2] = c_gcrf_tod[i, 2]
    return M


def ecef_to_eci(r_ecef_m, v_ecef_mps, M):
    """ECEF state → ECI state with the matrix of :func:`ecef_to_eci_matrix`."""
    r = np.asarray(r_ecef_m, float)
    v = np.asarray(v_ecef_mps, float)
    w = np.array((0.0, 0.0, OMEGA_EARTH_RADPS))
    return M @ r, M @ (v + cross3(w, r))


def eci_to_ecef(r_eci_m, v_eci_mps, M):
    """ECI state → ECEF state (inverse of :func:`ecef_to_eci`)."""
    r = M.T @ np.asarray(r_eci_m, float)
    w = np.array((0.0, 0.0, OMEGA_EARTH_RADPS))
    return r, M.T @ np.asarray(v_eci_mps, float) - cross3(w, r)


def gps_fix_to_eci(gps_s: float, r_ecef_m, v_ecef_mps, dut1_s: float = 0.0):
    """A GPS fix (ECEF r, v at GPS time ``gps_s``) as an ECI state for the orbit
    EKF, with the onboard time scales and rotation."""
    M = ecef_to_eci_matrix(jd_utc_from_gps(gps_s), jd_tt_from_gps(gps_s), dut1_s)
    return ecef_to_eci(r_ecef_m, v_ecef_mps, M)
