"""Multiplicative EKF for attitude and gyro bias (Lefferts, Markley & Shuster
1982; Markley & Crassidis 2014, ch. 6).

Owns the filtered attitude of the flight code.  The estimate is a global
quaternion ``q_ib`` (body → ECI, Hamilton scalar first) and a gyro bias
``bias_radps``; the 6 error states are the body-frame attitude error δθ
(q_true = q̂ ⊗ δq(δθ)) and the bias error δβ, covariance ``P`` (6×6, rad², rad²/s²).
The gyro model is ω_meas = ω + β + η_v, β̇ = η_u (angle random walk σ_v
[rad/√s], rate random walk σ_u [rad/s^1.5]; Farrenkopf 1978).  Propagation uses
the exact quaternion exponential, Φ = exp(F Δt) to second order and Farrenkopf's
discrete Q_d (Markley & Crassidis 2014, ch. 6).  Vector measurements
b = C_ibᵀ r + v, v ⊥ b with σ² per axis (the QUEST measurement model, Shuster &
Oh 1981), are processed one at a time (Murrell's sequential form); a QUEST
attitude can be used instead as a direct measurement of δθ with its covariance.  After each update the error
state is folded into the global estimate and reset to zero (the
"multiplicative reset").  In eclipse the caller simply omits the sun update and
the filter propagates on the gyro.  Names follow the textbook: F, Φ, Q, H, R,
P, K.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from firmware_sim.mathutil import norm3, quat_conj, quat_mul, quat_normalize, quat_to_dcm, quat_to_rotvec, skew


@dataclass(frozen=True)
class MekfSpec:
    """Gyro noise model: ``sigma_v`` ARW [rad/√s], ``sigma_u`` bias random walk
    [rad/s^1.5]."""
    sigma_v_rad_sqrts: float = 1e-4
    sigma_u_rad_s1p5: float = 1e-7


@dataclass
class MekfState:
    """Mutable filter state: epoch ``t_s``, ``q_ib`` (4,), ``bias_radps`` (3,),
    ``P`` (6, 6)."""
    t_s: float
    q_ib: np.ndarray
    bias_radps: np.ndarray
    P: np.ndarray

    @classmethod
    def initial(cls, t_s, q_ib, bias_radps, sigma_att_rad, sigma_bias_radps):
        P = np.diag([sigma_att_rad ** 2] * 3 + [sigma_bias_radps ** 2] * 3)
        return cls(float(t_s), np.asarray(q_ib, float).copy(),
                   np.asarray(bias_radps, float).copy(), P)


class MekfUpdate(NamedTuple):
    """Innovation (3,), its covariance S (3, 3) and NIS = νᵀ S⁻¹ ν (χ² with 2 dof
    for a unit-vector update — the innovation lies in the plane ⊥ b — and 3 dof
    for an attitude update)."""
    innovation: np.ndarray
    S: np.ndarray
    nis: float


@njit(cache=True)
def _propagate_kernel(q, b, P, w_meas, dt, sv, su):
    w = w_meas - b
    wn = np.sqrt(w @ w)
    # q̇ = ½ q ⊗ [0, ω] (body rates): exact exponential over the step
    th = wn * dt
    dq = np.empty(4)
    if th < 1e-10:
        dq[0] = 1.0
        dq[1:4] = 0.5 * dt * w
    else:
        s = np.sin(0.5 * th) / wn
        dq[0] = np.cos(0.5 * th)
        dq[1:4] = s * w
    qn = quat_normalize(quat_mul(q, dq))
    # Φ for F = [[−[ω×], −I], [0, 0]] (exp(F Δt) to second order)
    W = skew(w)
    Phi = np.eye(6)
    Phi[0:3, 0:3] -= W * dt
    Phi[0:3, 0:3] += 0.5 * (W @ W) * dt * dt
    for i in range(3):
        Phi[i, 3 + i] = -dt
    Phi[0:3, 3:6] += 0.5 * W * dt * dt
    # Q_d of the gyro noise model (Farrenkopf 1978)
    Qd = np.zeros((6, 6))
    for i in range(3):
        Qd[i, i] = sv * sv * dt + su * su * dt ** 3 / 3.0
        Qd[i, 3 + i] = -0.5 * su * su * dt * dt
        Qd[3 + i, i] = -0.5 * su * su * dt * dt
        Qd[3 + i, 3 + i] = su * su * dt
    Pn = Phi @ P @ Phi.T + Qd
    return qn, 0.5 * (Pn + Pn.T)


@njit(cache=True)
def _reset(q, b, dx):
    """Multiplicative reset: q ← q ⊗ δq(δθ), β ← β + δβ (Markley & Crassidis 2014, ch. 6)."""
    dq = np.array((1.0, 0.5 * dx[0], 0.5 * dx[1], 0.5 * dx[2]))
    return quat_normalize(quat_mul(q, dq)), b + dx[3:6]


@njit(cache=True)
def _vector_update_kernel(q, b, P, b_meas, r_ref, sigma):
    C = quat_to_dcm(q)
    b_pred = C.T @ r_ref
    H = np.zeros((3, 6))
    H[:, 0:3] = skew(b_pred)                    # ∂b/∂δθ = [b̂×] (body-frame error)
    R = sigma * sigma * np.eye(3)
    nu = b_meas - b_pred
    S = H @ P @ H.T + R
    Si = np.linalg.inv(S)
    K = P @ H.T @ Si
    IKH = np.eye(6) - K @ H
    Pn = IKH @ P @ IKH.T + K @ R @ K.T          # Joseph form
    dx = K @ nu
    qn, bn = _reset(q, b, dx)
    return qn, bn, 0.5 * (Pn + Pn.T), nu, S, nu @ Si @ nu


@njit(cache=True)
def _attitude_update_kernel(q, b, P, q_meas, R):
    nu = quat_to_rotvec(quat_mul(quat_conj(q), q_meas))   # δθ measured, H = [I 0]
    S = P[0:3, 0:3] + R
    Si = np.linalg.inv(S)
    K = np.ascontiguousarray(P[:, 0:3]) @ Si
    H = np.zeros((3, 6))
    for i in range(3):
        H[i, i] = 1.0
    IKH = np.eye(6) - K @ H
    Pn = IKH @ P @ IKH.T + K @ R @ K.T
    qn, bn = _reset(q, b, K @ nu)
    return qn, bn, 0.5 * (Pn + Pn.T), nu, S, nu @ Si @ nu


def propagate(spec: MekfSpec, state: MekfState, w_meas_body_radps, dt_s: float) -> None:
    """Propagate in place on the gyro sample ``w_meas_body_radps`` over ``dt_s``."""
    state.q_ib, state.P = _propagate_kernel(state.q_ib, state.bias_radps, state.P,
                                            np.asarray(w_meas_body_radps, float), dt_s,
                                            spec.sigma_v_rad_sqrts, spec.sigma_u_rad_s1p5)
    state.t_s += dt_s


def update_vector(state: MekfState, b_meas_body, r_ref_eci, sigma_rad: float) -> MekfUpdate:
    """Update in place with one unit-vector observation (body) of the known ECI
    direction ``r_ref_eci``; ``sigma_rad`` per-axis angular noise."""
    bm = np.asarray(b_meas_body, float)
    rr = np.asarray(r_ref_eci, float)
    (state.q_ib, state.bias_radps, state.P, nu, S, nis) = _vector_update_kernel(
        state.q_ib, state.bias_radps, state.P, bm / norm3(bm),
        rr / norm3(rr), sigma_rad)
    return MekfUpdate(nu, S, float(nis))


def update_attitude(state: MekfState, q_meas_ib, cov_rad2) -> MekfUpdate:
    """Update in place with an attitude measurement (e.g. QUEST's q_ib and
    cov_rad2, body-frame error convention)."""
    (state.q_ib, state.bias_radps, state.P, nu, S, nis) = _attitude_update_kernel(
        state.q_ib, state.bias_radps, state.P, np.asarray(q_meas_ib, float),
        np.asarray(cov_rad2, float))
    return MekfUpdate(nu, S, float(nis))
