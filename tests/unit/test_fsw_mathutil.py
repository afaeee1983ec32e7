"""Quaternion conventions and determinism of the flight-software algorithms.

References: MuJoCo 4.0.1's own quaternion routines (mju_quat2Mat, mju_mulQuat,
mju_rotVecQuat), which define the project's q_ib meaning (DESIGN: same as
MuJoCo's xquat); Shepperd 1978 for the matrix → quaternion round trip; and the
determinism requirement (identical inputs → bit-identical outputs) checked by
repeating a filter sequence.
"""
import mujoco
import numpy as np

from firmware_sim.attitude import quest
from firmware_sim.attitude.mekf import MekfSpec, MekfState, propagate, update_vector
from firmware_sim.mathutil import (dcm_to_quat, quat_error_body_rad, quat_from_rotvec, quat_mul,
                                   quat_to_dcm, quat_to_rotvec, rotate)
from firmware_sim.orbit import OrbitEkfSpec, OrbitEkfState, predict, update_gps


def test_quaternion_conventions_match_mujoco():
    """quat_to_dcm, quat_mul and rotate equal MuJoCo's to 1e-15 on random inputs."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, p = (x / np.linalg.norm(x) for x in rng.normal(size=(2, 4)))
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        assert np.allclose(quat_to_dcm(q), m.reshape(3, 3), atol=1e-15)
        res = np.zeros(4)
        mujoco.mju_mulQuat(res, q, p)
        assert np.allclose(quat_mul(q, p), res, atol=1e-15)
        v = rng.normal(size=3)
        rv = np.zeros(3)
        mujoco.mju_rotVecQuat(rv, v, q)
        assert np.allclose(rotate(q, v), rv, atol=1e-14)


def test_round_trips():
    """dcm ↔ quat (Shepperd) and rotation vector ↔ quat, including angles near π."""
    rng = np.random.default_rng(2)
    for ang in (1e-12, 1e-5, 0.3, 2.0, np.pi - 1e-9):
        phi = rng.normal(size=3)
        phi = ang * phi / np.linalg.norm(phi)
        q = quat_from_rotvec(phi)
        assert np.linalg.norm(quat_error_body_rad(dcm_to_quat(quat_to_dcm(q)), q)) < 1e-12
        assert np.allclose(quat_to_rotvec(q), phi, atol=1e-12)


def test_filters_are_bit_reproducible():
    """The same inputs twice give bit-identical orbit-EKF, MEKF and QUEST outputs."""
    def once():
        spec = OrbitEkfSpec()
        st = OrbitEkfState.initial(0.0, [5356261.0, 1948983.0, 3310326.0],
                                   [-4476.052, 4317.133, 4680.555], 10.0, 0.1)
        for k in range(50):
            predict(spec, st, 0.1, 1e-4, 3.9)
            if k % 10 == 9:
                update_gps(spec, st, st.x[:3] + 3.0, st.x[3:] - 0.01)
        ms = MekfState.initial(0.0, [1.0, 0.0, 0.0, 0.0], np.zeros(3), 0.1, 1e-3)
        for k in range(50):
            propagate(MekfSpec(), ms, [1e-3, -2e-3, 3e-4], 0.1)
            update_vector(ms, [0.6, 0.0, 0.8], [0.62, 0.01, 0.78], 0.02)
        qr = quest([[0.6, 0.0, 0.8], [0.0, 1.0, 0.0]], [[0.62, 0.01, 0.78], [0.0, 0.99, 0.1]],
                   [100.0, 400.0])
        return np.concatenate([st.x, st.P.ravel(), ms.q_ib, ms.bias_radps, ms.P.ravel(),
                               qr.q_ib, qr.cov_rad2.ravel()])
    a, b = once(), once()
    assert np.array_equal(a, b)
