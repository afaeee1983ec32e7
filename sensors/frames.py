"""Rotations the sensor emulators need: mounting and misalignment matrices.

A sensor sees the body-frame truth through its mounting rotation ``q_sensor_body``
(Hamilton, scalar first, ``v_sensor = q ⊗ v_body ⊗ q*``, the same convention as the
plant's ``q_ib``) and through a small misalignment of its axes. Both are turned into
3×3 direction-cosine matrices once, when a sensor's frozen spec is built, so that the
per-tick work is one matrix-vector product; the quaternion's matrix is compiled
(`dcm_from_quat_into`) because a sample kernel also needs it for the attitude.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def dcm_from_quat_into(q, R):
    """R (3×3, written) with R v = q ⊗ v ⊗ q* for a Hamilton quaternion q = [w, x, y, z].

    Markley & Crassidis 2014, eq. 2.125 (written for the active rotation, scalar first).
    The quaternion is normalised first (by sqrt(q·q), numpy's norm) so that a
    hand-written mount is accepted.
    """
    n = np.sqrt(np.dot(q, q))
    w = q[0] / n
    x = q[1] / n
    y = q[2] / n
    z = q[3] / n
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


def dcm_from_quat(q: np.ndarray) -> np.ndarray:
    """Matrix R with R v = q ⊗ v ⊗ q* for a Hamilton quaternion q = [w, x, y, z]
    (`dcm_from_quat_into`)."""
    q = np.ascontiguousarray(q, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"a quaternion has 4 components [w, x, y, z], got shape {q.shape}")
    R = np.empty((3, 3))
    dcm_from_quat_into(q, R)
    return R


def dcm_from_rotvec(theta_rad: np.ndarray) -> np.ndarray:
    """Rotation matrix exp([θ×]) of a rotation vector θ (Rodrigues' formula).

    Used for axis misalignment given as three small angles: exact for any size, equal
    to I + [θ×] to first order.
    """
    theta = np.asarray(theta_rad, dtype=float)
    angle = float(np.linalg.norm(theta))
    if angle == 0.0:
        return np.eye(3)
    k = theta / angle
    k_cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k_cross + (1.0 - np.cos(angle)) * (k_cross @ k_cross)


def misalignment_dcm(params: dict, prefix: str = "") -> np.ndarray:
    """Axis misalignment of a sensor from its parameters: ``<prefix>misalignment_matrix``
    (a full 3×3 matrix, non-orthogonal axes allowed) or ``<prefix>misalignment_rad``
    (three small angles, a rotation vector); identity if neither is given."""
    matrix = params.get(prefix + "misalignment_matrix")
    if matrix is not None:
        if params.get(prefix + "misalignment_rad") is not None:
            raise ValueError(f"give {prefix}misalignment_matrix or {prefix}misalignment_rad, not both")
        return np.asarray(matrix, dtype=float).reshape(3, 3)
    return dcm_from_rotvec(params.get(prefix + "misalignment_rad", (0.0, 0.0, 0.0)))
