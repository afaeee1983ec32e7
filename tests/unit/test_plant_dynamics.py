"""The MuJoCo 6-DOF plant and the orbit fidelity against analytic and independent references.

References: conservation laws of a torque-free body with internal rotors (Hughes,
Spacecraft Attitude Dynamics, ch. 3); Euler's equation for a wheel torque; the
rocket equation's mass flow T/(Isp g0); a tight-tolerance scipy DOP853 propagation of
the same two-body + J2..J6 model (rtol 1e-13) as the independent orbit reference;
RK4's fourth-order convergence under step halving.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import forces
from plant.constants import G0_MPS2, GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M
from plant.environment.gravity import accel_zonal
from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant, quat_to_matrix
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
# seed 000 Phase II start (extract-000 §7): r, v in km, km/s
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
VACUUM = EnvironmentConfig(gravity="pointmass", atmosphere="none", srp=False, eclipse="none",
                           gravity_gradient=False, magnetic_torque=False, field_cadence_s=1e9)
ZONAL_ECI = EnvironmentConfig(gravity="zonal", pole_frame="eci", atmosphere="none", srp=False,
                              eclipse="none", gravity_gradient=False, magnetic_torque=False,
                              field_cadence_s=1e9)


def _frictionless(spec):
    data = spec.model_dump()
    for w in data["wheels"]:
        w["coulomb_friction_Nm"] = 0.0
        w["viscous_friction_Nmps"] = 0.0
        w["torque_resolution_Nm"] = 0.0
    return type(spec).model_validate(data)


def _angular_momentum_world(plant: Plant) -> np.ndarray:
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    return d.subtree_angmom[plant._body].copy()


def _rotational_energy(plant: Plant) -> float:
    """Kinetic energy about the CoM: MuJoCo's energy with the CoM velocity removed."""
    m = plant.model
    d2 = mujoco.MjData(m)
    d2.qpos[:] = plant.data.qpos
    d2.qvel[:] = plant.data.qvel
    mujoco.mj_forward(m, d2)
    mujoco.mj_subtreeVel(m, d2)
    v_com = d2.subtree_linvel[plant._body].copy()
    d2.qvel[0:3] -= v_com
    mujoco.mj_forward(m, d2)
    mujoco.mj_energyVel(m, d2)
    return float(d2.energy[1])


def _spinning(w_body, tick_us):
    p = Plant(_frictionless(SPEC), VACUUM, EPOCH, R0, V0, q_ib=[0.9, 0.1, -0.3, 0.2], w_body_radps=w_body,
              tick_us=tick_us)
    p.data.qvel[6:9] = [300.0, -200.0, 150.0]  # wheels spinning, no motor torque
    return p


def test_torque_free_body_with_spinning_wheels_conserves_momentum_and_energy():
    """Over one orbit at a 0.1 s step, a slowly rotating body (~1 deg/s) with wheels at
    1500-3000 rpm keeps |H| and the rotational kinetic energy to 1e-9 relative."""
    p = _spinning([0.02, -0.01, 0.015], 100_000)
    h0 = _angular_momentum_world(p)
    e0 = _rotational_energy(p)
    for _ in range(int(5400 / 0.1)):  # one orbit
        p.step()
    assert np.linalg.norm(_angular_momentum_world(p) - h0) / np.linalg.norm(h0) < 1e-9
    assert abs(_rotational_energy(p) - e0) / e0 < 1e-9


def test_tumbling_momentum_drift_is_rk4_truncation():
    """Tumbling at ~6 deg/s the drift is RK4's: halving the step divides it by ~2^5
    (local error O(h^5) accumulated over a fixed number of body rotations)."""
    drift = []
    for tick_us in (100_000, 50_000):
        p = _spinning([0.05, -0.03, 0.08], tick_us)
        h0 = _angular_momentum_world(p)
        for _ in range(int(1000e6 / tick_us)):
            p.step()
        drift.append(np.linalg.norm(_angular_momentum_world(p) - h0) / np.linalg.norm(h0))
    assert drift[0] < 2e-8
    assert 16.0 < drift[0] / drift[1] < 64.0, drift


def test_wheel_torque_changes_body_rate_and_saturates():
    spec = _frictionless(SPEC)
    p = Plant(spec, VACUUM, EPOCH, R0, V0, q_ib=[1, 0, 0, 0], w_body_radps=[0, 0, 0], tick_us=100_000)
    tau = 5e-4
    p.command_wheels(np.zeros(3), np.array([tau, 0.0, 0.0]))
    n = 100
    for _ in range(n):
        p.step()
    # Euler: the body (everything but the x rotor's spin) gets -tau dt about x.
    # I_sys - J a a^T is the inertia the motor reacts against.
    _, _, i_sys = spec.mass_properties(p.propellant_kg())
    J = spec.wheels[0].rotor_inertia_kgm2
    i_react = i_sys - J * np.outer([1, 0, 0], [1, 0, 0])
    w = p.body_rate()
    h_expected = -tau * n * p.dt_s
    assert (i_react @ w)[0] == pytest.approx(h_expected, rel=2e-3)
    assert p.wheel_speeds()[0] * J + (i_sys @ w)[0] == pytest.approx(0.0, abs=1e-9)
    # saturation: twice the maximum torque delivers the maximum
    p.command_wheels(np.zeros(3), np.array([0.0, 2 * spec.wheels[1].max_torque_Nm, 0.0]))
    p.step()
    assert p.wheel_torque[1] == spec.wheels[1].max_torque_Nm
    # at the speed limit the rotor is not accelerated further
    p.data.qvel[8] = spec.wheels[2].max_speed_radps
    p.command_wheels(np.zeros(3), np.array([0.0, 0.0, 1e-4]))
    p.step()
    assert p.wheel_torque[2] == 0.0


def test_offset_thruster_torque_and_mass_flow():
    p = Plant(SPEC, VACUUM, EPOCH, R0, V0, tick_us=100_000)
    t = SPEC.thrusters[0]
    m0 = p.propellant_kg()
    p.command_thruster(0, True, 1.0e-4)
    n = 50
    for _ in range(n):
        p.step()
    delivered = p.thrusters.impulse_Ns[0]
    assert abs(delivered / (n * p.dt_s) - 1.0e-4) < 1.0e-4 * t.noise_frac  # uniform noise bound
    assert m0 - p.propellant_kg() == pytest.approx(delivered / (t.isp_s * G0_MPS2), rel=1e-12)
    com = p.P[forces.COM:forces.COM + 3]
    F = p.thrusters.thrust_N[0] * t.force_direction_body()
    expected = np.cross(np.asarray(t.position_m) - com, F)
    np.testing.assert_allclose(p.P[forces.TAU_THR:forces.TAU_THR + 3], expected, atol=1e-15)
    # an offset thruster: move it off the axis and the torque appears about the CoM
    data = SPEC.model_dump()
    data["thrusters"][0]["position_m"] = [0.01, 0.0, -0.17025]
    spec2 = type(SPEC).model_validate(data)
    p2 = Plant(spec2, VACUUM, EPOCH, R0, V0, tick_us=100_000)
    p2.command_thruster(0, True, 1.0e-4)
    p2.step()
    tau = p2.P[forces.TAU_THR:forces.TAU_THR + 3]
    assert tau[1] == pytest.approx(-0.01 * p2.thrusters.thrust_N[0], rel=1e-9)  # r x F = (0.01,0,z) x (0,0,F)


def _dop853_zonal(r0, v0, t_s):
    def rhs(_t, x):
        return np.concatenate([x[3:], accel_zonal(x[:3], GM_EARTH_M3PS2, R_EQ_EGM96_M, J_ZONAL_EGM96)])
    sol = solve_ivp(rhs, (0.0, t_s), np.concatenate([r0, v0]), method="DOP853", rtol=1e-13, atol=1e-6)
    return sol.y[:3, -1]


def test_orbit_and_6dof_agree_and_match_dop853_after_one_orbit():
    t_orbit = 2 * math.pi * math.sqrt(6603.1e3 ** 3 / GM_EARTH_M3PS2)
    n = int(round(t_orbit / 0.1))
    p6 = Plant(SPEC, ZONAL_ECI, EPOCH, R0, V0, tick_us=100_000, fidelity="6dof")
    po = Plant(SPEC, ZONAL_ECI, EPOCH, R0, V0, tick_us=100_000, fidelity="orbit")
    for _ in range(n):
        p6.step()
        po.step()
    r6, _ = p6.com_state()
    ro, _ = po.com_state()
    ref = _dop853_zonal(R0, V0, n * 0.1)
    assert np.linalg.norm(r6 - ro) < 1.0
    assert np.linalg.norm(ro - ref) < 1.0
    assert np.linalg.norm(r6 - ref) < 1.0


@pytest.mark.slow
def test_orbit_and_6dof_match_dop853_after_one_day():
    n = 864_000
    p6 = Plant(SPEC, ZONAL_ECI, EPOCH, R0, V0, tick_us=100_000, fidelity="6dof")
    po = Plant(SPEC, ZONAL_ECI, EPOCH, R0, V0, tick_us=100_000, fidelity="orbit")
    for _ in range(n):
        p6.step()
        po.step()
    ref = _dop853_zonal(R0, V0, n * 0.1)
    assert np.linalg.norm(po.com_state()[0] - ref) < 1.0
    assert np.linalg.norm(p6.com_state()[0] - ref) < 1.0


def test_orbit_integrator_converges_at_fourth_order():
    """Step halving: the RK4 error at 20 s, 10 s, 5 s falls by ~16 each time."""
    t_end = 5400.0
    ref = _dop853_zonal(R0, V0, t_end)
    errs = []
    for h_us in (20_000_000, 10_000_000, 5_000_000):
        p = Plant(SPEC, ZONAL_ECI, EPOCH, R0, V0, tick_us=h_us, fidelity="6dof")
        for _ in range(int(t_end * 1e6 / h_us)):
            p.step()
        errs.append(np.linalg.norm(p.com_state()[0] - ref))
    r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
    assert 12.0 < r1 < 20.0 and 12.0 < r2 < 20.0, errs


def test_mass_properties_after_half_the_propellant_equal_the_spec():
    p = Plant(SPEC, VACUUM, EPOCH, R0, V0, tick_us=100_000)
    half = 0.5 * SPEC.propellant_kg
    p.thrusters.propellant_kg[:] = half
    p._update_mass_properties()
    m_ref, com_ref, i_ref = SPEC.mass_properties(half)
    mdl, d = p.model, p.data
    mujoco.mj_forward(mdl, d)
    bodies = range(1, mdl.nbody)
    m = sum(mdl.body_mass[b] for b in bodies)
    R = quat_to_matrix(d.qpos[3:7])
    # composite CoM and inertia from MuJoCo's world-frame body data, back in the body frame
    com_w = sum(mdl.body_mass[b] * d.xipos[b] for b in bodies) / m
    i_w = np.zeros((3, 3))
    for b in bodies:
        Rb = d.ximat[b].reshape(3, 3)
        ib = Rb @ np.diag(mdl.body_inertia[b]) @ Rb.T
        r = d.xipos[b] - com_w
        i_w += ib + mdl.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    com_b = R.T @ (com_w - d.qpos[0:3])
    assert m == pytest.approx(m_ref, rel=1e-12)
    np.testing.assert_allclose(com_b, com_ref, atol=1e-9)
    np.testing.assert_allclose(R.T @ i_w @ R, i_ref, atol=1e-10)
