"""Attitude helpers of the plant: Hamilton quaternions (scalar first, `q_ib` maps body
vectors into GCRF, as MuJoCo's `xquat`) to and from rotation matrices, through
MuJoCo's own conversions, and the velocity-aligned attitude of the orbit fidelity.
"""

from __future__ import annotations

import mujoco
import numpy as np

from plant import tick


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Hamilton [w,x,y,z] of a rotation matrix (Shepperd's method), w >= 0."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q if q[0] >= 0 else -q


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=float))
    return R.reshape(3, 3)


def velocity_pointing_matrix(r_eci_m, v_eci_mps) -> np.ndarray:
    """Body->GCRF for velocity-aligned flight: +z along T (velocity), +x along W (orbit normal)."""
    R = np.empty((3, 3))
    tick.velocity_pointing_kernel(np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float), R)
    return R
