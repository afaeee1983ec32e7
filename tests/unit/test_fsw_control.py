"""Attitude control laws in closed loop with a rigid body carrying wheels.

The plant here is the test's own: Euler's equations with wheel momentum,
J ω̇ = −ω × (Jω + h) − ḣ + τ_ext, ḣ = τ_wheel, q̇ = ½ q ⊗ [0, ω] (seed thesis
001 Eqs. 5.5–5.6 and 2.14), integrated by RK4 at 0.1 s (0.2 s for the
detumble) with the controller at 10 Hz (zero-order hold).  Spacecraft: a 4 kg 3U (uniform box,
J = diag(0.0333, 0.0333, 0.00667) kg m²), three orthogonal wheels of 1 mN·m
and 1.5 mN·m·s.  Criteria are analytic: the steady PD offset under a constant
torque τ is 2τ/k_p rad (closed loop J ω̇ = −k_p q_v − k_d ω, q_v ≈ θ/2); the
dump torque must equal −k Δh_⊥B; the B-dot law must remove the tumble
(Stickler & Alfriend 1976) in a centred-dipole field (Wertz 1978, App. H).
"""
import numpy as np
import pytest

from firmware_sim.attitude.control import (AttitudeControlSpec, bdot_dipole,
                                           momentum_dump_dipole, target_inertial,
                                           target_nadir, target_sun, target_velocity,
                                           wheel_control)
from firmware_sim.mathutil import (ntw_to_eci, quat_error_body_rad, quat_from_rotvec, quat_mul,
                                   quat_normalize, quat_to_dcm, unit)

J = np.diag([4 * (0.1 ** 2 + 0.3 ** 2) / 12] * 2 + [4 * 0.02 / 12])
WN, ZETA = 0.1, 0.9
SPEC = AttitudeControlSpec(inertia_kgm2=J, kp_Nm=2 * J[0, 0] * WN ** 2,
                           kd_Nms=2 * ZETA * WN * J[0, 0], w_max_radps=np.radians(1.0),
                           tau_max_Nm=1e-3, h_max_Nms=1.5e-3)
MU = 3.986004415e14


def _deriv(q, w, h, tau_w, tau_ext):
    wd = np.linalg.solve(J, -np.cross(w, J @ w + h) - tau_w + tau_ext)
    qd = 0.5 * quat_mul(q, np.concatenate([[0.0], w]))
    return qd, wd, tau_w


def _rk4(q, w, h, tau_w, tau_ext, dt):
    k1 = _deriv(q, w, h, tau_w, tau_ext)
    k2 = _deriv(q + 0.5 * dt * k1[0], w + 0.5 * dt * k1[1], h + 0.5 * dt * k1[2], tau_w, tau_ext)
    k3 = _deriv(q + 0.5 * dt * k2[0], w + 0.5 * dt * k2[1], h + 0.5 * dt * k2[2], tau_w, tau_ext)
    k4 = _deriv(q + dt * k3[0], w + dt * k3[1], h + dt * k3[2], tau_w, tau_ext)
    q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    w = w + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    h = h + dt / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
    return quat_normalize(q), w, h


def test_slew_90deg_settles_within_limits():
    """90° eigen-axis slew from rest: error < 1° (and staying) within 200 s;
    |τ_wheel| ≤ 1 mN·m, |h| ≤ 1.5 mN·m·s, and the rate stays near the 1°/s limit
    (a rate-limited slew of 90° needs ≥ 90 s)."""
    q = np.array([1.0, 0.0, 0.0, 0.0])
    w, h = np.zeros(3), np.zeros(3)
    tgt = target_inertial(quat_from_rotvec(np.radians(90.0) * unit(np.array([1.0, 1.0, 0.5]))))
    dt, errs, taus, hs, rates = 0.1, [], [], [], []
    for k in range(int(250 / dt)):
        cmd = wheel_control(SPEC, q, w, h, tgt)
        q, w, h = _rk4(q, w, h, cmd.wheel_torque_Nm, np.zeros(3), dt)
        errs.append(np.degrees(np.linalg.norm(quat_error_body_rad(tgt.q_ib, q))))
        taus.append(np.max(np.abs(cmd.wheel_torque_Nm)))
        hs.append(np.max(np.abs(h)))
        rates.append(np.linalg.norm(w))
    errs = np.array(errs)
    t_settle = dt * (np.nonzero(errs >= 1.0)[0][-1] + 1)
    assert 90.0 < t_settle < 200.0
    assert max(taus) <= 1e-3 + 1e-15
    assert max(hs) <= 1.5e-3
    assert max(rates) < np.radians(1.0) * 1.15
    assert errs[-1] < 0.01


def test_velocity_pointing_hold_under_constant_disturbance():
    """Thruster axis −x_b held along +T̂ on a 225 km circular orbit, 1e-7 N·m
    body-fixed disturbance: after 300 s the pointing error stays below 0.05°,
    below the analytic PD offset 2|τ|/k_p = 0.024°; the wheel momentum grows only
    by the disturbance impulse (|Δh| ≤ τ t + J ω_orbit)."""
    r = 6603.1e3
    n = np.sqrt(MU / r ** 3)
    inc = np.radians(51.6)

    def rv(t):
        u = n * t
        r_ = r * np.array([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)])
        v_ = r * n * np.array([-np.sin(u), np.cos(u) * np.cos(inc), np.cos(u) * np.sin(inc)])
        return r_, v_

    tau = np.array([1e-7, -0.5e-7, 0.8e-7])
    r0, v0 = rv(0.0)
    tgt = target_velocity(r0, v0, thrust_axis_body=[-1.0, 0.0, 0.0], sign=+1.0)
    q = tgt.q_ib.copy()
    w = quat_to_dcm(q).T @ tgt.w_eci_radps
    h = np.zeros(3)
    dt, t_end = 0.1, 800.0
    errs = []
    for k in range(int(t_end / dt)):
        t = k * dt
        r_, v_ = rv(t)
        tgt = target_velocity(r_, v_, thrust_axis_body=[-1.0, 0.0, 0.0], sign=+1.0)
        cmd = wheel_control(SPEC, q, w, h, tgt)
        q, w, h = _rk4(q, w, h, cmd.wheel_torque_Nm, tau, dt)
        if t > 300.0:
            thrust_dir = quat_to_dcm(q) @ np.array([-1.0, 0.0, 0.0])
            errs.append(np.degrees(np.arccos(np.clip(thrust_dir @ unit(v_), -1, 1))))
    assert max(errs) < 0.025
    assert np.degrees(2 * np.linalg.norm(tau) / SPEC.kp_Nm) == pytest.approx(0.0236, rel=0.01)
    assert np.linalg.norm(h) < np.linalg.norm(tau) * t_end + np.linalg.norm(J @ w) + 1e-6


def test_targets_map_axes():
    """Velocity, nadir and Sun targets put the named body axes on their ECI
    directions (definitions of NTW/LVLH, seed extract-000 §2.1 and 001 Eq. 2.8)."""
    r = np.array([5356.261e3, 1948.983e3, 3310.326e3])
    v = np.array([-4476.052, 4317.133, 4680.555])
    C = ntw_to_eci(r, v)
    tv = target_velocity(r, v, [1.0, 0, 0], sign=-1.0, secondary_axis_body=[0, 0, 1.0])
    A = quat_to_dcm(tv.q_ib)
    assert np.allclose(A @ [1.0, 0, 0], -C[:, 1], atol=1e-12)
    assert np.allclose(A @ [0, 0, 1.0], C[:, 0], atol=1e-12)
    tn = target_nadir(r, v)
    A = quat_to_dcm(tn.q_ib)
    assert np.allclose(A @ [0, 0, 1.0], -unit(r), atol=1e-12)
    assert np.allclose(tn.w_eci_radps, np.cross(r, v) / (r @ r))
    q0 = quat_normalize(np.array([0.9, 0.1, -0.3, 0.2]))
    s = unit(np.array([0.2, -0.7, 0.4]))
    ts = target_sun(s, [0, 1.0, 0], q_current_ib=q0)
    assert np.allclose(quat_to_dcm(ts.q_ib) @ [0, 1.0, 0], s, atol=1e-12)
    # roll free: the rotation from q0 is the minimal one (angle = pointing error)
    ang = np.linalg.norm(quat_error_body_rad(q0, ts.q_ib))
    assert ang == pytest.approx(np.arccos(quat_to_dcm(q0)[:, 1] @ s), abs=1e-12)


def test_momentum_dump_torque_opposes_excess_momentum():
    """m = k (B × Δh)/|B|² gives m × B = −k Δh_⊥B exactly, and saturates as a
    vector at m_max (seed 000 §4.4: 0.2 A·m² torquers)."""
    B = np.array([2e-5, -1e-5, 3e-5])
    h = np.array([1e-3, 2e-4, -5e-4])
    m = momentum_dump_dipole(B, h, k_dump_per_s=1e-3, m_max_Am2=0.2)
    h_perp = h - (h @ unit(B)) * unit(B)
    assert np.allclose(np.cross(m, B), -1e-3 * h_perp, rtol=1e-12, atol=1e-20)
    big = momentum_dump_dipole(B, h, k_dump_per_s=10.0, m_max_Am2=0.2)
    assert np.max(np.abs(big)) == pytest.approx(0.2)
    assert np.allclose(unit(big), unit(m))


def test_bdot_detumbles_from_10_deg_per_s():
    """B-dot with 0.2 A·m² torquers, 1 Hz magnetometer differences, centred
    dipole field on a 400 km, 51.6° orbit: |ω| from 10°/s to < 0.5°/s within
    6000 s (≈ 1.1 orbit)."""
    r = 6778e3
    n = np.sqrt(MU / r ** 3)
    inc = np.radians(51.6)
    m_earth = 7.94e22 * 1e-7          # μ0/4π · M_E [T m³]
    mhat = np.array([0.0, 0.0, -1.0])

    def b_eci(t):
        u = n * t
        rh = np.array([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)])
        return m_earth / r ** 3 * (3 * (mhat @ rh) * rh - mhat)

    q = quat_normalize(np.array([0.3, -0.5, 0.2, 0.8]))
    w = np.radians(10.0) * unit(np.array([1.0, -1.0, 0.5]))
    h = np.zeros(3)
    dt = 0.2
    b_prev = quat_to_dcm(q).T @ b_eci(0.0)
    m = np.zeros(3)
    t_done = None
    for k in range(1, int(6000 / dt) + 1):
        t = k * dt
        B_body = quat_to_dcm(q).T @ b_eci(t)
        if k % 5 == 0:
            m = bdot_dipole(b_prev, B_body, 1.0, k_bdot_Am2s_per_T=4e4, m_max_Am2=0.2)
            b_prev = B_body
        q, w, h = _rk4(q, w, h, np.zeros(3), np.cross(m, B_body), dt)
        if np.degrees(np.linalg.norm(w)) < 0.5:
            t_done = t
            break
    assert t_done is not None and t_done < 6000.0


def test_momentum_dump_closed_loop_unloads_wheels():
    """Inertial hold with 1 mN·m·s stored in the wheels and the dump law at 1 Hz
    in the centred-dipole field of a 400 km, 51.6° orbit: the wheel momentum
    falls below 0.2 mN·m·s within one orbit (5560 s) while the attitude error
    stays below the PD offset of the largest dump torque, 2 k|h₀|/k_p (the
    dump torque is a disturbance to the wheel loop)."""
    r = 6778e3
    n = np.sqrt(MU / r ** 3)
    inc = np.radians(51.6)
    m_earth = 7.94e22 * 1e-7
    mhat = np.array([0.0, 0.0, -1.0])

    def b_eci(t):
        u = n * t
        rh = np.array([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)])
        return m_earth / r ** 3 * (3 * (mhat @ rh) * rh - mhat)

    q = quat_normalize(np.array([0.8, 0.2, -0.4, 0.4]))
    tgt = target_inertial(q)
    w = np.zeros(3)
    h = np.array([0.6e-3, -0.5e-3, 0.6e-3])
    dt = 0.5
    m = np.zeros(3)
    errs = []
    for k in range(int(5560 / dt)):
        B = quat_to_dcm(q).T @ b_eci(k * dt)
        if k % 2 == 0:
            m = momentum_dump_dipole(B, h, k_dump_per_s=2e-3, m_max_Am2=0.2)
        cmd = wheel_control(SPEC, q, w, h, tgt)
        q, w, h = _rk4(q, w, h, cmd.wheel_torque_Nm, np.cross(m, B), dt)
        errs.append(np.degrees(np.linalg.norm(quat_error_body_rad(tgt.q_ib, q))))
    assert np.linalg.norm(h) < 0.2e-3
    assert max(errs) < np.degrees(2 * 2e-3 * np.linalg.norm([0.6e-3, -0.5e-3, 0.6e-3]) / SPEC.kp_Nm)
