"""Small rotation and vector helpers shared by the flight-software algorithms.

This module owns the quaternion conventions of the flight code: Hamilton
quaternions, scalar first ``[w, x, y, z]``; ``q_ib`` maps body vectors into the
inertial frame, ``v_i = q ⊗ v_b ⊗ q*`` (the meaning of MuJoCo's ``xquat``), so
its rotation matrix ``C_ib = quat_to_dcm(q_ib)`` satisfies ``v_i = C_ib @ v_b``.
Attitude errors are right-multiplicative and expressed in the body frame,
``q_true = q_est ⊗ δq(δθ)`` with ``δq ≈ [1, δθ/2]``, the convention of every
covariance the flight code produces (QUEST, MEKF, attitude control).  All
functions are plain numpy and jit-compiled with numba where they sit in a
per-tick loop; none keeps state.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def skew(v):
    """Cross-product matrix [v×] with [v×] u = v × u."""
    return np.array(((0.0, -v[2], v[1]),
                     (v[2], 0.0, -v[0]),
                     (-v[1], v[0], 0.0)))


@njit(cache=True)
def quat_mul(p, q):
    """Hamilton product p ⊗ q, scalar first."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return np.array((pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw))


@njit(cache=True)
def quat_conj(q):
    """Conjugate q* (the inverse of a unit quaternion)."""
    return np.array((q[0], -q[1], -q[2], -q[3]))


@njit(cache=True)
def quat_normalize(q):
    """Unit quaternion with non-negative scalar part (one representative of ±q)."""
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    s = 1.0 / n if q[0] >= 0.0 else -1.0 / n
    return np.array((q[0] * s, q[1] * s, q[2] * s, q[3] * s))


@njit(cache=True)
def quat_to_dcm(q):
    """Rotation matrix of a unit Hamilton quaternion: v_i = C @ v_b for q = q_ib."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array((
        (w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z)))


@njit(cache=True)
def dcm_to_quat(c):
    """Unit quaternion of a rotation matrix (Shepperd's method, largest pivot)."""
    tr = c[0, 0] + c[1, 1] + c[2, 2]
    d = np.array((tr, c[0, 0], c[1, 1], c[2, 2]))
    k = np.argmax(d)
    q = np.empty(4)
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (c[2, 1] - c[1, 2]) / s
        q[2] = (c[0, 2] - c[2, 0]) / s
        q[3] = (c[1, 0] - c[0, 1]) / s
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + c[0, 0] - c[1, 1] - c[2, 2])
        q[0] = (c[2, 1] - c[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (c[0, 1] + c[1, 0]) / s
        q[3] = (c[0, 2] + c[2, 0]) / s
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - c[0, 0] + c[1, 1] - c[2, 2])
        q[0] = (c[0, 2] - c[2, 0]) / s
        q[1] = (c[0, 1] + c[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (c[1, 2] + c[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 - c[0, 0] - c[1, 1] + c[2, 2])
        q[0] = (c[1, 0] - c[0, 1]) / s
        q[1] = (c[0, 2] + c[2, 0]) / s
        q[2] = (c[1, 2] + c[2, 1]) / s
        q[3] = 0.25 * s
    return quat_normalize(q)


@njit(cache=True)
def quat_from_rotvec(phi):
    """Quaternion of the rotation vector φ (axis × angle), exact for any angle."""
    a = np.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    if a < 1e-8:
        # Taylor series of sin(a/2)/a keeps full precision for tiny angles
        s = 0.5 - a * a / 48.0
        c = 1.0 - a * a / 8.0
    else:
        s = np.sin(0.5 * a) / a
        c = np.cos(0.5 * a)
    return np.array((c, s * phi[0], s * phi[1], s * phi[2]))


@njit(cache=True)
def quat_to_rotvec(q):
    """Rotation vector of a unit quaternion, angle in [0, π] (shortest rotation)."""
    w = q[0]
    v = q[1:4].copy()
    if w < 0.0:
        w = -w
        v = -v
    n = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n < 1e-12:
        return 2.0 * v
    return (2.0 * np.arctan2(n, w) / n) * v


@njit(cache=True)
def rotate(q, v):
    """v rotated by q: q ⊗ v ⊗ q* (body → inertial for q = q_ib)."""
    return quat_to_dcm(q) @ v


def quat_error_body_rad(q_est, q_true):
    """Body-frame attitude error δθ with q_true = q_est ⊗ δq(δθ), in rad."""
    return quat_to_rotvec(quat_mul(quat_conj(np.asarray(q_est, float)),
                                   np.asarray(q_true, float)))


def cross3(a, b) -> np.ndarray:
    """a × b of two 3-vectors, the products and differences of numpy.cross in its
    order (bit for bit), without its per-call overhead (≈ 10 µs in numpy 2)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def norm3(v) -> float:
    """|v| as numpy.linalg.norm computes it for a float vector, √(v·v), without its
    per-call overhead."""
    return math.sqrt(v.dot(v))


def unit(v):
    """v / |v| along the last axis."""
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@njit(cache=True)
def ntw_dcm_kernel(r, v):
    t = v / np.sqrt(v @ v)
    h = np.cross(r, v)
    w = h / np.sqrt(h @ h)
    n = np.cross(t, w)
    c = np.empty((3, 3))
    c[:, 0] = n
    c[:, 1] = t
    c[:, 2] = w
    return c


@njit(cache=True)
def lvlh_dcm_kernel(r, v):
    rh = r / np.sqrt(r @ r)
    h = np.cross(r, v)
    hh = h / np.sqrt(h @ h)
    c = np.empty((3, 3))
    c[:, 0] = rh
    c[:, 1] = np.cross(hh, rh)
    c[:, 2] = hh
    return c


def ntw_to_eci(r_eci_m, v_eci_mps):
    """NTW → ECI matrix with columns [N̂ T̂ Ŵ]; T̂ = v/|v|, Ŵ = r×v/|r×v|,
    N̂ = T̂ × Ŵ (Vallado's right-handed NTW; seed extract-000 §2.1 on the sign)."""
    return ntw_dcm_kernel(np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float))


def lvlh_to_eci(r_eci_m, v_eci_mps):
    """RSW/LVLH → ECI matrix with columns [r̂ θ̂ ĥ] (seed thesis 001, Eq. 2.9)."""
    return lvlh_dcm_kernel(np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float))
