"""ECI (GCRF) ↔ ECEF (ITRF) rotation for the flight code.

Owns the onboard Earth orientation: r_GCRF = Pᵀ Nᵀ R₃(−GAST) r_ITRF, equinox based,
with precession–nutation IAU 2006/2000A including the frame bias (SOFA/ERFA
``pnm06a``, as flight software built on the SOFA C library computes it) and GAST =
GMST of IAU 1982 (Aoki et al. 1982) plus the offset GAST(IAU 2006/2000A, ``gst06a``)
− GMST(1982), which holds the equation of the equinoxes and the two GMST models'
difference and changes by < 1e-9 rad a day. Against the plant's CIO-based
IAU 2006/2000A rotation (same UT1, no polar motion) it agrees to microarcseconds;
the 1976/Meeus model this replaced erred by 0.03–0.06″ (1–2 m at orbit radius, a
bias the orbit EKF then carried). Not modelled: polar motion (≲ 0.5″, ≈ 15 m).
UT1 − UTC (``dut1_s``, |dut1| < 0.9 s) must be supplied by the ground, since 1 s of
it is 480 m along track at orbit radius. Velocities use v_ECI = M (v_ECEF + ω⊕ × r_ECEF).
The slowly varying parts (precession–nutation, the sidereal offset) are evaluated
once per reference window (onboard.references); the Earth rotation every fix.
"""
from __future__ import annotations

import erfa
import numpy as np
from numba import njit

from firmware_sim.mathutil import cross3
from firmware_sim.onboard.time import jd_tt_from_gps, jd_utc_from_gps
from firmware_sim.orbit.models import OMEGA_EARTH_RADPS

_AS2R = np.pi / (180.0 * 3600.0)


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


@njit(cache=True)
def gmst_rad(jd_ut1: float) -> float:
    """Greenwich mean sidereal time, IAU 1982 (Aoki et al. 1982), in [0, 2π).
    Compiled: the flight code and the compiled long-mission loop share it bit for bit."""
    t = (jd_ut1 - 2451545.0) / 36525.0
    gmst_s = (67310.54841 + (876600.0 * 3600.0 + 8640184.812866) * t
              + 0.093104 * t * t - 6.2e-6 * t ** 3)
    return (gmst_s % 86400.0) / 86400.0 * 2.0 * np.pi


def sidereal_offset_rad(jd_ut1: float, jd_tt: float) -> float:
    """GAST (IAU 2006/2000A, ERFA gst06a) − GMST (IAU 1982, `gmst_rad`), in (−π, π]:
    the equation of the equinoxes plus the difference of the two GMST models."""
    d = erfa.gst06a(jd_ut1, 0.0, jd_tt, 0.0) - gmst_rad(jd_ut1)
    return float((d + np.pi) % (2.0 * np.pi) - np.pi)


def gast_rad(jd_ut1: float, jd_tt: float) -> float:
    """Greenwich apparent sidereal time (IAU 2006/2000A) as GMST (1982) + the offset."""
    return gmst_rad(jd_ut1) + sidereal_offset_rad(jd_ut1, jd_tt)


def precession_nutation_matrix(jd_tt: float) -> np.ndarray:
    """Pᵀ Nᵀ with the frame bias: true equator and equinox of date → GCRF
    (IAU 2006/2000A, ERFA pnm06a; the slowly varying part of the rotation, Earth
    rotation R₃(−GAST) is the fast part)."""
    return np.ascontiguousarray(erfa.pnm06a(jd_tt, 0.0).T)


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


@njit(cache=True)
def ecef_to_eci_kernel(r, v, M):
    """r_ECI = M r, v_ECI = M (v + ω⊕ × r), written out (no BLAS: the same sums in the
    same order wherever it runs)."""
    we = OMEGA_EARTH_RADPS
    # ω⊕ × r with ω⊕ = (0, 0, we)
    u0 = v[0] + (0.0 * r[2] - we * r[1])
    u1 = v[1] + (we * r[0] - 0.0 * r[2])
    u2 = v[2] + (0.0 * r[1] - 0.0 * r[0])
    r_eci = np.empty(3)
    v_eci = np.empty(3)
    for i in range(3):
        r_eci[i] = M[i, 0] * r[0] + M[i, 1] * r[1] + M[i, 2] * r[2]
        v_eci[i] = M[i, 0] * u0 + M[i, 1] * u1 + M[i, 2] * u2
    return r_eci, v_eci


def ecef_to_eci(r_ecef_m, v_ecef_mps, M):
    """ECEF state → ECI state with the matrix of :func:`ecef_to_eci_matrix`."""
    return ecef_to_eci_kernel(np.asarray(r_ecef_m, float), np.asarray(v_ecef_mps, float), np.asarray(M, float))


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
