"""Reference frames of the truth plant: GCRF <-> ITRF, WGS-84 geodetic, NTW and RSW.

This module owns every frame rotation the plant needs. GCRF (the project's ECI) to
ITRF (ECEF) follows the IAU 2006/2000A CIO-based chain of the SOFA/ERFA routines:
``R = W * R3(ERA) * C`` with ``C = erfa.c2i06a`` (precession-nutation and CIO
locator, celestial -> intermediate), ``ERA`` the IAU 2000 Earth rotation angle, and
``W`` the polar-motion matrix, here the identity: polar motion is neglected
(xp = yp = 0, TIO locator s' = 0, together < 2e-6 rad, i.e. up to ~15 m at LEO
radius) and UT1 = UTC (see ``plant.environment.time``). ``C`` changes by about 1e-9
rad per minute, so ``GcrfItrfCache`` evaluates it on a fixed grid in TT (60 s by
default) and interpolates linearly, while the Earth rotation angle is evaluated
exactly at each call; its error against the full evaluation is measured in
tests/unit/test_env_time_frames.py: 5e-15 rad at a 60 s grid (round-off level),
4.9e-13 rad at 600 s, 1.8e-11 rad at 1 h. The grid is fixed in
time, so a result never depends on call history (bit-identical runs). The module
also converts WGS-84 geodetic coordinates to and from ITRF (Bowring's method,
sub-micrometre after three iterations), and builds the orbital NTW frame (seed thesis
000, §2.1/§4.2.2; Vallado 4th ed. §3.3) and RSW frame (seed thesis 001's "LVLH",
Eq. 2.8).

Matrices follow one convention: ``R_ab`` maps a vector's components in frame b to
frame a (``v_a = R_ab @ v_b``); ``gcrf_to_itrf`` returns ``R_itrf_gcrf``.
"""

from __future__ import annotations

import math

import erfa
import numba as nb
import numpy as np

from plant.constants import E2_WGS84, F_WGS84, JD_J2000, R_EQ_WGS84_M, SECONDS_PER_DAY
from plant.environment.time import split_jd_parts

# IAU 2000 Earth rotation angle (IERS Conventions 2010, eq. 5.15; SOFA iauEra00):
# ERA = 2 pi (0.7790572732640 + 1.00273781191135448 Tu), Tu = JD(UT1) - 2451545.0
_ERA_C0 = 0.7790572732640
_ERA_C1 = 0.00273781191135448          # the 1.0 part is taken as whole turns of the day fraction
OMEGA_ERA_RADPS = 2.0 * math.pi * 1.00273781191135448 / SECONDS_PER_DAY


@nb.njit(cache=True)
def earth_rotation_angle(jd1_ut1: float, jd2_ut1: float) -> float:
    """Earth rotation angle [rad] in [0, 2 pi) at the two-part JD(UT1).

    Kernel signature: (float64, float64) -> float64. Same formula and two-part
    arithmetic as SOFA iauEra00 (IERS Conventions 2010, eq. 5.15).
    """
    if jd1_ut1 < jd2_ut1:
        d1, d2 = jd1_ut1, jd2_ut1
    else:
        d1, d2 = jd2_ut1, jd1_ut1
    t = d1 + (d2 - JD_J2000)
    f = np.fmod(d1, 1.0) + np.fmod(d2, 1.0)
    theta = 2.0 * math.pi * (f + _ERA_C0 + _ERA_C1 * t)
    theta = np.fmod(theta, 2.0 * math.pi)
    if theta < 0.0:
        theta += 2.0 * math.pi
    return theta


@nb.njit(cache=True)
def gcrf_to_itrf_kernel(c2i: np.ndarray, era_rad: float,
                        r_itrf_gcrf: np.ndarray, rdot_itrf_gcrf: np.ndarray) -> None:
    """R = R3(ERA) @ C and its time derivative dR/dt = OMEGA_ERA * dR3/dERA @ C.

    Kernel signature: (c2i float64[3,3], era_rad float64, out float64[3,3],
    out float64[3,3]) -> None. dC/dt (the precession rate, ~7.7e-12 rad/s, i.e.
    5e-5 m/s at LEO radius) is neglected in dR/dt; with it
    ``v_itrf = R @ v_gcrf + Rdot @ r_gcrf`` equals ``R v - omega x r_itrf`` with
    omega = [0, 0, OMEGA_ERA_RADPS].
    """
    ce = math.cos(era_rad)
    se = math.sin(era_rad)
    w = OMEGA_ERA_RADPS
    for j in range(3):
        a = c2i[0, j]
        b = c2i[1, j]
        # R3(theta) = [[c, s, 0], [-s, c, 0], [0, 0, 1]] (SOFA iauRz convention)
        r_itrf_gcrf[0, j] = ce * a + se * b
        r_itrf_gcrf[1, j] = -se * a + ce * b
        r_itrf_gcrf[2, j] = c2i[2, j]
        rdot_itrf_gcrf[0, j] = w * (-se * a + ce * b)
        rdot_itrf_gcrf[1, j] = w * (-ce * a - se * b)
        rdot_itrf_gcrf[2, j] = 0.0


@nb.njit(cache=True)
def _interp_c2i_rotation(c_lo: np.ndarray, c_hi: np.ndarray, s: float, era_rad: float,
                         c2i: np.ndarray, r_itrf_gcrf: np.ndarray, rdot_itrf_gcrf: np.ndarray) -> None:
    # C = (1 - s) C_lo + s C_hi, then R = R3(ERA) C (GcrfItrfCache)
    for i in range(3):
        for j in range(3):
            c2i[i, j] = (1.0 - s) * c_lo[i, j] + s * c_hi[i, j]
    gcrf_to_itrf_kernel(c2i, era_rad, r_itrf_gcrf, rdot_itrf_gcrf)


def _tt_and_ut1_parts(jd_utc: float, jd_utc2: float) -> tuple[float, float, float, float]:
    # UT1 = UTC (plant.environment.time); keep the two parts for ERA resolution.
    u1, u2 = split_jd_parts(jd_utc, jd_utc2)
    tai1, tai2 = erfa.utctai(u1, u2)
    tt1, tt2 = erfa.taitt(tai1, tai2)
    return float(tt1), float(tt2), u1, u2


def gcrf_to_itrf(jd_utc: float, jd_utc2: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Full evaluation of (R_itrf_gcrf, dR/dt) at a UTC instant (IAU 2006/2000A).

    ``C = erfa.c2i06a(TT)`` then ``R = R3(ERA(UT1 = UTC)) @ C``; polar motion neglected.
    Returns two (3, 3) arrays: ``r_itrf = R @ r_gcrf``,
    ``v_itrf = R @ v_gcrf + Rdot @ r_gcrf`` (velocity relative to the rotating Earth).
    About 35 us per call; use ``GcrfItrfCache`` per tick. Pass the JD as two parts
    (e.g. ``Epoch.jd_utc_parts``): a single-float JD (~40 us resolution) costs up to
    3e-9 rad in the Earth rotation angle (2 cm at LEO radius).
    """
    tt1, tt2, u1, u2 = _tt_and_ut1_parts(jd_utc, jd_utc2)
    c2i = np.ascontiguousarray(erfa.c2i06a(tt1, tt2))
    r = np.empty((3, 3))
    rdot = np.empty((3, 3))
    gcrf_to_itrf_kernel(c2i, earth_rotation_angle(u1, u2), r, rdot)
    return r, rdot


class GcrfItrfCache:
    """Cheap GCRF -> ITRF for per-tick use: C interpolated on a fixed TT grid, ERA exact.

    Mutable state (the two bracketing grid matrices and the UTC day's TT - UTC); build
    one per run. ``cadence_s`` is the grid spacing of the precession-nutation matrix
    C; nodes sit at whole multiples of ``cadence_s`` since J2000 TT, so the result at a
    given instant is the same whatever was asked before. The error against
    ``gcrf_to_itrf`` is measured in the tests (5e-15 rad at 60 s, 1.8e-11 rad at 1 h).
    """

    def __init__(self, cadence_s: float = 60.0) -> None:
        if cadence_s <= 0.0:
            raise ValueError("cadence_s must be positive")
        self.cadence_s = float(cadence_s)
        self._node = None                      # grid index k of the lower node
        self._c_lo = np.empty((3, 3))
        self._c_hi = np.empty((3, 3))
        self._utc_day = None                   # jd1 (midnight) of the cached TT - UTC
        self._tt_minus_utc_days = 0.0
        self._c2i = np.empty((3, 3))

    def _c_at_node(self, k: int) -> np.ndarray:
        t_days = k * self.cadence_s / SECONDS_PER_DAY
        return np.ascontiguousarray(erfa.c2i06a(JD_J2000, t_days))

    def gcrf_to_itrf(self, jd_utc: float, jd_utc2: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(R_itrf_gcrf, dR/dt) at a UTC instant; same meaning as ``gcrf_to_itrf``."""
        u1, u2 = split_jd_parts(jd_utc, jd_utc2)
        if u1 != self._utc_day:
            # TT - UTC is constant within a UTC day except across a leap second, which
            # happens at the day's end: evaluate at the day's start.
            tai1, tai2 = erfa.utctai(u1, 0.0)
            tt1, tt2 = erfa.taitt(tai1, tai2)
            self._tt_minus_utc_days = float((tt1 - u1) + tt2)
            self._utc_day = u1
        t_tt_days = (u1 - JD_J2000) + (u2 + self._tt_minus_utc_days)
        x = t_tt_days * SECONDS_PER_DAY / self.cadence_s
        k = math.floor(x)
        if k != self._node:
            if self._node is not None and k == self._node + 1:
                self._c_lo[:] = self._c_hi
            else:
                self._c_lo[:] = self._c_at_node(k)
            self._c_hi[:] = self._c_at_node(k + 1)
            self._node = k
        r = np.empty((3, 3))
        rdot = np.empty((3, 3))
        _interp_c2i_rotation(self._c_lo, self._c_hi, x - k, earth_rotation_angle(u1, u2),
                             self._c2i, r, rdot)
        return r, rdot


def state_gcrf_to_itrf(r_gcrf_m: np.ndarray, v_gcrf_mps: np.ndarray,
                       r_itrf_gcrf: np.ndarray, rdot_itrf_gcrf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r_itrf_m, v_itrf_mps) from a GCRF state; v_itrf is relative to the rotating Earth.

    Arrays of states (..., 3) are accepted.
    """
    r = np.asarray(r_gcrf_m, dtype=float)
    v = np.asarray(v_gcrf_mps, dtype=float)
    return r @ r_itrf_gcrf.T, v @ r_itrf_gcrf.T + r @ rdot_itrf_gcrf.T


def state_itrf_to_gcrf(r_itrf_m: np.ndarray, v_itrf_mps: np.ndarray,
                       r_itrf_gcrf: np.ndarray, rdot_itrf_gcrf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``state_gcrf_to_itrf``: r = R^T r_itrf, v = R^T (v_itrf - Rdot r)."""
    r_i = np.asarray(r_itrf_m, dtype=float)
    v_i = np.asarray(v_itrf_mps, dtype=float)
    r = r_i @ r_itrf_gcrf
    return r, (v_i - r @ rdot_itrf_gcrf.T) @ r_itrf_gcrf


# --- WGS-84 geodetic -------------------------------------------------------------------

@nb.njit(cache=True)
def geodetic_to_ecef_kernel(lat_rad: float, lon_rad: float, h_m: float, out: np.ndarray) -> None:
    """WGS-84 geodetic (lat, lon, h) -> ITRF position [m] (NIMA TR8350.2 eq. 4-14).

    Kernel signature: (float64, float64, float64, out float64[3]) -> None.
    """
    sl = math.sin(lat_rad)
    cl = math.cos(lat_rad)
    n = R_EQ_WGS84_M / math.sqrt(1.0 - E2_WGS84 * sl * sl)   # prime-vertical radius
    out[0] = (n + h_m) * cl * math.cos(lon_rad)
    out[1] = (n + h_m) * cl * math.sin(lon_rad)
    out[2] = (n * (1.0 - E2_WGS84) + h_m) * sl


@nb.njit(cache=True)
def ecef_to_geodetic_kernel(x: float, y: float, z: float, out: np.ndarray) -> None:
    """ITRF position [m] -> WGS-84 (lat_rad, lon_rad, h_m) into out[0:3].

    Kernel signature: (float64, float64, float64, out float64[3]) -> None.
    Bowring (1976) parametric-latitude iteration, three passes (each pass cuts the
    error by a factor ~e^4; < 1 um from the Earth's surface to GEO), height from
    h = p cos(lat) + z sin(lat) - a sqrt(1 - e^2 sin^2 lat), which is well conditioned
    at every latitude (Vermeille 2004 discussion; Bowring 1985).
    """
    a = R_EQ_WGS84_M
    b = a * (1.0 - F_WGS84)
    ep2 = E2_WGS84 / (1.0 - E2_WGS84)        # second eccentricity squared
    p = math.hypot(x, y)
    lon = math.atan2(y, x)
    # parametric latitude beta from tan(beta) = (1 - f) tan(lat)
    beta = math.atan2(z, (1.0 - F_WGS84) * p)
    lat = 0.0
    for _ in range(3):
        sb = math.sin(beta)
        cb = math.cos(beta)
        lat = math.atan2(z + ep2 * b * sb * sb * sb, p - E2_WGS84 * a * cb * cb * cb)
        beta = math.atan2((1.0 - F_WGS84) * math.sin(lat), math.cos(lat))
    sl = math.sin(lat)
    h = p * math.cos(lat) + z * sl - a * math.sqrt(1.0 - E2_WGS84 * sl * sl)
    out[0] = lat
    out[1] = lon
    out[2] = h


@nb.njit(cache=True)
def _ecef_to_geodetic_many(xyz: np.ndarray, out: np.ndarray) -> None:
    for i in range(xyz.shape[0]):
        ecef_to_geodetic_kernel(xyz[i, 0], xyz[i, 1], xyz[i, 2], out[i])


@nb.njit(cache=True)
def _geodetic_to_ecef_many(llh: np.ndarray, out: np.ndarray) -> None:
    for i in range(llh.shape[0]):
        geodetic_to_ecef_kernel(llh[i, 0], llh[i, 1], llh[i, 2], out[i])


def ecef_to_geodetic(r_ecef_m: np.ndarray) -> np.ndarray:
    """ITRF position(s) (..., 3) [m] -> (..., 3) [lat_rad, lon_rad, h_m] on WGS-84."""
    r = np.ascontiguousarray(r_ecef_m, dtype=float)
    flat = r.reshape(-1, 3)
    out = np.empty_like(flat)
    _ecef_to_geodetic_many(flat, out)
    return out.reshape(r.shape)


def geodetic_to_ecef(llh: np.ndarray) -> np.ndarray:
    """(..., 3) [lat_rad, lon_rad, h_m] on WGS-84 -> ITRF position(s) (..., 3) [m]."""
    g = np.ascontiguousarray(llh, dtype=float)
    flat = g.reshape(-1, 3)
    out = np.empty_like(flat)
    _geodetic_to_ecef_many(flat, out)
    return out.reshape(g.shape)


# --- orbital frames ----------------------------------------------------------------------

def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def dcm_eci_to_ntw(r_eci_m: np.ndarray, v_eci_mps: np.ndarray) -> np.ndarray:
    """Rows [N; T; W]: the ECI -> NTW matrix (v_ntw = M @ v_eci), arrays (..., 3) ok.

    T = v/|v| along the inertial velocity, W = (r x v)/|r x v| along the angular
    momentum, N = T x W (in-plane, roughly radial outward): Vallado 4th ed. §3.3 and
    seed thesis 000 §4.2.2 (N = (v x h)/|v x h|, its ``quickntw``). Seed 000 §2.1
    writes N = W x T instead, which would make the triad left-handed; the
    right-handed §4.2.2 form is used (seed extract 000 §2.1). The NTW -> ECI matrix
    of the thesis (``Sijk``) is the transpose.
    """
    t = _unit(np.asarray(v_eci_mps, dtype=float))
    w = _unit(np.cross(r_eci_m, v_eci_mps))
    n = np.cross(t, w)
    return np.stack([n, t, w], axis=-2)


def dcm_eci_to_rsw(r_eci_m: np.ndarray, v_eci_mps: np.ndarray) -> np.ndarray:
    """Rows [R; S; W]: the ECI -> RSW matrix (v_rsw = M @ v_eci), arrays (..., 3) ok.

    R = r/|r| radial, W = (r x v)/|r x v| orbit normal, S = W x R (along-track for a
    circular orbit). This is seed thesis 001's "LVLH" (r, theta, h), Eq. 2.8
    C_ECI^LVLH = [r^T; theta^T; h^T], and Vallado 4th ed. §3.3's RSW. (Not the
    z-nadir LVLH used by some other texts.)
    """
    r = _unit(np.asarray(r_eci_m, dtype=float))
    w = _unit(np.cross(r_eci_m, v_eci_mps))
    s = np.cross(w, r)
    return np.stack([r, s, w], axis=-2)
