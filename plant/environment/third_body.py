"""Sun and Moon as point masses pulling on the spacecraft: their positions and the
third-body acceleration relative to the Earth.

This module owns the geocentric positions and velocities of the Sun and the Moon
(ERFA: ``epv00`` for the Sun, SOFA iauEpv00, a fit to VSOP2000 / DE405 good to a few
km; ``moon98`` for the Moon, SOFA iauMoon98, Meeus's abridged ELP-2000/82, about 10"
in longitude), the cubic Hermite interpolation the compiled tick uses between
positions taken on a sim-time grid, and the third-body acceleration in the indirect
form, the pull on the spacecraft minus the pull on the Earth's centre:

    a = mu_b [ (r_b - r) / |r_b - r|^3 - r_b / |r_b|^3 ],

evaluated as -mu_b / |r_b - r|^3 [ r + f(q) r_b ] with q = r.(r - 2 r_b) / |r_b|^2 and
f(q) = q (3 + 3q + q^2) / (1 + (1 + q)^(3/2)) (Battin 1999, An Introduction to the
Mathematics and Methods of Astrodynamics, §8.4), which avoids the cancellation of two
nearly equal vectors (|r| / |r_b| ~ 2e-5 for the Sun in LEO).

Frames: ERFA returns both bodies on GCRS axes (epv00: BCRS axes, aligned with GCRS
to well below the models' accuracy), which are the plant's GCRF axes, so no rotation
is applied (the plant's `pole_frame = "eci"` changes only where the zonal terms
point, not the inertial axes). Time: the grid nodes are sim times; their TT dates
(JD(TAI) + 32.184 s) are given to both routines (epv00 asks for TDB, which differs
from TT by < 2 ms: < 60 m of the Sun's geocentric position). Positions are
geometric (no light time), as the gravitational pull is.
"""

from __future__ import annotations

import math

import erfa
import numba as nb
import numpy as np

from plant.constants import AU_M, GM_MOON_M3PS2, GM_SUN_M3PS2, SECONDS_PER_DAY

TT_MINUS_TAI_S = 32.184
_AU_PER_DAY_MPS = AU_M / SECONDS_PER_DAY
# values a node holds: Sun r, v then Moon r, v (GCRF, m and m/s)
NODE_VALUES = 12


def bodies_pv_gcrf(jd1_tt: float, jd2_tt: float) -> np.ndarray:
    """Sun and Moon geocentric states [r_sun, v_sun, r_moon, v_moon] (GCRF, m, m/s) at a
    two-part TT Julian date, from erfa.epv00 (geocentric Sun = minus heliocentric Earth)
    and erfa.moon98."""
    pvh, _ = erfa.epv00(jd1_tt, jd2_tt)
    pvm = erfa.moon98(jd1_tt, jd2_tt)
    out = np.empty(NODE_VALUES)
    out[0:3] = -np.asarray(pvh["p"], dtype=float) * AU_M
    out[3:6] = -np.asarray(pvh["v"], dtype=float) * _AU_PER_DAY_MPS
    out[6:9] = np.asarray(pvm[0], dtype=float) * AU_M
    out[9:12] = np.asarray(pvm[1], dtype=float) * _AU_PER_DAY_MPS
    return out


@nb.njit(cache=True, inline="always")
def hermite(p0: float, v0: float, p1: float, v1: float, h: float, s: float) -> float:
    """Cubic Hermite value at s = (t - t0) / h in [0, 1] from the values and rates at
    both ends. Its error is h^4 |x''''| / 384: for the Moon on a 1 h grid about 1 cm;
    moon98's velocity differs from its position's derivative by ~3 mm/s, which puts the
    interpolated Moon up to ~1 m off moon98's position (its accuracy: ~20 km)."""
    s2 = s * s
    s3 = s2 * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * p0 + (s3 - 2.0 * s2 + s) * h * v0
            + (-2.0 * s3 + 3.0 * s2) * p1 + (s3 - s2) * h * v1)


@nb.njit(cache=True, inline="always")
def battin_f(q: float) -> float:
    """f(q) = (1 + q)^(3/2) - 1 without cancellation for small q (Battin 1999, eq. 8.60)."""
    return q * (3.0 + q * (3.0 + q)) / (1.0 + (1.0 + q) * math.sqrt(1.0 + q))


@nb.njit(cache=True, inline="always")
def accel_kernel(r0: float, r1: float, r2: float, b0: float, b1: float, b2: float, mu: float):
    """Third-body acceleration (m/s^2) at r from a point mass mu at r_b (both
    geocentric, any inertial axes), as three scalars; see the module docstring."""
    bb = b0 * b0 + b1 * b1 + b2 * b2
    q = (r0 * (r0 - 2.0 * b0) + r1 * (r1 - 2.0 * b1) + r2 * (r2 - 2.0 * b2)) / bb
    d2 = bb * (1.0 + q)                       # |r_b - r|^2
    k = -mu / (d2 * math.sqrt(d2))
    f = battin_f(q)
    return k * (r0 + f * b0), k * (r1 + f * b1), k * (r2 + f * b2)


@nb.njit(cache=True, inline="always")
def accel_sun_moon_kernel(lo, hi, h: float, s: float, r0: float, r1: float, r2: float):
    """Sun plus Moon acceleration at r, the bodies interpolated between two grid
    nodes ``lo`` and ``hi`` (NODE_VALUES each, h seconds apart) at s = (t - t_lo) / h."""
    a0 = 0.0; a1 = 0.0; a2 = 0.0
    for o, mu in ((0, GM_SUN_M3PS2), (6, GM_MOON_M3PS2)):
        b0 = hermite(lo[o], lo[o + 3], hi[o], hi[o + 3], h, s)
        b1 = hermite(lo[o + 1], lo[o + 4], hi[o + 1], hi[o + 4], h, s)
        b2 = hermite(lo[o + 2], lo[o + 5], hi[o + 2], hi[o + 5], h, s)
        c0, c1, c2 = accel_kernel(r0, r1, r2, b0, b1, b2, mu)
        a0 += c0; a1 += c1; a2 += c2
    return a0, a1, a2


def accel_third_body(r_m, r_body_m, mu: float) -> np.ndarray:
    """Third-body acceleration [m/s^2] at r (3,) from a point mass mu at r_body (3,)."""
    r = np.asarray(r_m, dtype=float)
    b = np.asarray(r_body_m, dtype=float)
    return np.array(accel_kernel(r[0], r[1], r[2], b[0], b[1], b[2], float(mu)))
