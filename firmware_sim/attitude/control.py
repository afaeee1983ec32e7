"""Attitude control laws: pointing targets, quaternion-feedback PD for reaction
wheels with slew-rate and torque limits, magnetorquer momentum dumping and
B-dot detumbling.

Owns every actuator command of the attitude loop.  The wheel law is the
quaternion feedback of Wie, Weiss & Arapostathis 1989 (J. Guid. Control Dyn. 12(3))
with the eigen-axis slew-rate limit of Wie & Lu 1995 (J. Guid. Control Dyn. 18(6)):
    u = −k_d (ω − ω_r − ω_c) + ω × (J ω + h_w),   ω_c = −sat_{ω_max}((k_p/k_d) q_e,1:3)
where q_e = q_t* ⊗ q is the body-frame error quaternion (scalar part kept ≥ 0),
ω_r the target rate in body axes and the gyroscopic term cancels ω × (Jω + h_w)
so the closed loop is J ω̇ = −k_p q_e − k_d (ω − ω_r).  Without the saturation
this is exactly the PD law u = −k_p q_e − k_d ω_e + ω × (Jω + h_w).  The body
torque u is produced by the wheels (ḣ_w = −u), scaled as a vector so no wheel
exceeds its torque limit (preserving the eigen-axis) and refused per wheel at
the momentum limit.  Targets are built with TRIAD from two direction pairs;
the momentum dump is m = k (h_excess × B)/|B|² and B-dot is m = −k dB/dt from
magnetometer differences, both saturated as vectors.  All functions are pure.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from firmware_sim.attitude.triad import triad, triad_kernel
from firmware_sim.mathutil import (cross3, lvlh_dcm_kernel, norm3, ntw_dcm_kernel, quat_conj,
                                   quat_from_rotvec, quat_mul, quat_to_dcm, unit)


@dataclass(frozen=True)
class AttitudeControlSpec:
    """Frozen controller constants: inertia J [kg m²], gains k_p [N m] (per unit
    quaternion), k_d [N m s], slew-rate limit [rad/s], per-wheel torque and
    momentum limits, wheel spin axes in body (3, n_wheels; default identity)."""
    inertia_kgm2: np.ndarray
    kp_Nm: float
    kd_Nms: float
    w_max_radps: float = np.radians(1.0)
    tau_max_Nm: float = 1e-3
    h_max_Nms: float = 10e-3
    wheel_axes_body: np.ndarray = field(default_factory=lambda: np.eye(3))
    wheel_pinv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "inertia_kgm2", np.asarray(self.inertia_kgm2, float))
        object.__setattr__(self, "wheel_axes_body", np.asarray(self.wheel_axes_body, float))
        object.__setattr__(self, "wheel_pinv", np.linalg.pinv(self.wheel_axes_body))


class WheelCommand(NamedTuple):
    """``wheel_torque_Nm`` (n,): ḣ of each wheel about its axis; ``body_torque_Nm``
    (3,): torque on the body (= −A ḣ); ``att_error_rad``: eigen-axis error angle;
    ``err_rotvec_rad`` (3,): body-frame error rotation vector."""
    wheel_torque_Nm: np.ndarray
    body_torque_Nm: np.ndarray
    att_error_rad: float
    err_rotvec_rad: np.ndarray


class Target(NamedTuple):
    """Target attitude ``q_ib`` and its inertial angular rate (ECI axes)."""
    q_ib: np.ndarray
    w_eci_radps: np.ndarray


@njit(cache=True)
def _pd_kernel(q, q_t, w, w_t_eci, h_body, h_wheels, J, kp, kd, w_max, tau_max, h_max,
               axes, pinv):
    qe = quat_mul(quat_conj(q_t), q)
    if qe[0] < 0.0:
        qe = -qe
    C = quat_to_dcm(q)
    w_r = C.T @ w_t_eci
    wc = -(kp / kd) * qe[1:4]
    n = np.sqrt(wc @ wc)
    if n > w_max:
        wc = wc * (w_max / n)
    u = -kd * (w - w_r - wc) + np.cross(w, J @ w + h_body)
    tau_w = -(pinv @ u)
    # vector scaling keeps the eigen-axis direction under torque saturation
    m = np.max(np.abs(tau_w))
    if m > tau_max:
        tau_w = tau_w * (tau_max / m)
    for i in range(tau_w.shape[0]):
        if abs(h_wheels[i]) >= h_max and tau_w[i] * h_wheels[i] > 0.0:
            tau_w[i] = 0.0
    ang = 2.0 * np.arctan2(np.sqrt(qe[1:4] @ qe[1:4]), qe[0])
    sv = np.sqrt(qe[1:4] @ qe[1:4])
    rv = qe[1:4] * (ang / sv) if sv > 1e-15 else 2.0 * qe[1:4]
    return tau_w, -(axes @ tau_w), ang, rv


def wheel_control(spec: AttitudeControlSpec, q_ib, w_body_radps, h_wheels_Nms,
                  target: Target) -> WheelCommand:
    """Wheel torque command for the current estimate (q_ib, ω) and wheel
    momenta ``h_wheels_Nms`` (n,) toward ``target``."""
    h_w = np.asarray(h_wheels_Nms, float)
    h_body = spec.wheel_axes_body @ h_w
    tw, tb, ang, rv = _pd_kernel(np.asarray(q_ib, float), np.asarray(target.q_ib, float),
                                 np.asarray(w_body_radps, float),
                                 np.asarray(target.w_eci_radps, float), h_body, h_w,
                                 spec.inertia_kgm2, spec.kp_Nm, spec.kd_Nms,
                                 spec.w_max_radps, spec.tau_max_Nm, spec.h_max_Nms,
                                 spec.wheel_axes_body, spec.wheel_pinv)
    return WheelCommand(tw, tb, float(ang), rv)


# ----------------------------------------------------------------- targets

@njit(cache=True)
def _orbit_rate_eci(r, v):
    """Inertial rate of the orbital frames, (r × v)/r² (exact for LVLH)."""
    return np.cross(r, v) / (r @ r)


@njit(cache=True)
def _velocity_target_kernel(r, v, thrust_axis, sign, secondary_axis):
    C = ntw_dcm_kernel(r, v)
    q, ok = triad_kernel(thrust_axis, sign * np.ascontiguousarray(C[:, 1]), secondary_axis,
                         np.ascontiguousarray(C[:, 0]))
    return q, ok, _orbit_rate_eci(r, v)


def _f(x):
    return np.asarray(x, dtype=float)


def target_inertial(q_ib) -> Target:
    """Hold a fixed inertial attitude."""
    return Target(_f(q_ib), np.zeros(3))


def target_velocity(r_eci_m, v_eci_mps, thrust_axis_body, sign=+1.0,
                    secondary_axis_body=(0.0, 0.0, 1.0)) -> Target:
    """NTW pointing for thrusting: the body axis along which the thruster pushes
    (``thrust_axis_body``) goes to sign·T̂ (+1 prograde, −1 retrograde), and
    ``secondary_axis_body`` to N̂ (roll fixed)."""
    q, ok, w = _velocity_target_kernel(_f(r_eci_m), _f(v_eci_mps), _f(thrust_axis_body),
                                       float(sign), _f(secondary_axis_body))
    if not ok:
        raise ValueError("thrust and secondary axes must not be parallel")
    return Target(q, w)


def target_nadir(r_eci_m, v_eci_mps, nadir_axis_body=(0.0, 0.0, 1.0),
                 along_axis_body=(1.0, 0.0, 0.0)) -> Target:
    """LVLH pointing: ``nadir_axis_body`` to −r̂, ``along_axis_body`` to θ̂."""
    r, v = _f(r_eci_m), _f(v_eci_mps)
    C = lvlh_dcm_kernel(r, v)
    return Target(triad(nadir_axis_body, -C[:, 0], along_axis_body, C[:, 1]),
                  _orbit_rate_eci(r, v))


def target_sun(s_eci, sun_axis_body, q_current_ib=None, secondary_axis_body=None,
               secondary_eci=None) -> Target:
    """Point ``sun_axis_body`` at the Sun direction ``s_eci``.  With a secondary
    pair the roll is constrained (TRIAD); otherwise roll is free and the target
    is the smallest rotation of ``q_current_ib`` that achieves the pointing."""
    s = unit(s_eci)
    if secondary_axis_body is not None:
        return Target(triad(sun_axis_body, s, secondary_axis_body, secondary_eci), np.zeros(3))
    q = _f(q_current_ib)
    a = quat_to_dcm(q) @ unit(sun_axis_body)
    axis = cross3(a, s)
    sn, c = norm3(axis), float(a @ s)
    if sn > 1e-12:
        rot = quat_from_rotvec(axis / sn * np.arctan2(sn, c))
    elif c > 0.0:
        rot = np.array([1.0, 0.0, 0.0, 0.0])
    else:
        # anti-aligned: half a turn about any axis perpendicular to the pointing
        perp = np.cross(a, np.eye(3)[np.argmin(np.abs(a))])
        rot = quat_from_rotvec(np.pi * perp / np.linalg.norm(perp))
    return Target(quat_mul(rot, q), np.zeros(3))


# ------------------------------------------------------------ magnetorquers

def _saturate(m, m_max):
    """Scale the dipole vector so no axis exceeds m_max (direction kept)."""
    peak = max(abs(float(m[0])), abs(float(m[1])), abs(float(m[2])))
    return m * (m_max / peak) if peak > m_max else m


def momentum_dump_dipole(b_body_T, h_wheels_body_Nms, k_dump_per_s, m_max_Am2,
                         h_target_body_Nms=(0.0, 0.0, 0.0)):
    """Magnetorquer dipole [A m²] that unloads the wheels, m = k (Δh × B)/|B|²
    (Δh = h − h_target; the classical cross-product law,
    written with the order that makes k > 0 unload), whose torque on the body is
    m × B = −k Δh_⊥B.  While the wheel loop holds the attitude it absorbs that
    torque, ḣ_w = m × B, so the excess decays at the rate k (except along B)."""
    B = np.asarray(b_body_T, float)
    dh = np.asarray(h_wheels_body_Nms, float) - np.asarray(h_target_body_Nms, float)
    return _saturate(k_dump_per_s * cross3(dh, B) / (B @ B), m_max_Am2)


def bdot_dipole(b_prev_body_T, b_now_body_T, dt_s, k_bdot_Am2s_per_T, m_max_Am2):
    """B-dot detumble dipole m = −k dB/dt [A m²] from two magnetometer samples
    ``dt_s`` apart (Stickler & Alfriend 1976), saturated as a vector."""
    db = (np.asarray(b_now_body_T, float) - np.asarray(b_prev_body_T, float)) / dt_s
    return _saturate(-k_bdot_Am2s_per_T * db, m_max_Am2)
