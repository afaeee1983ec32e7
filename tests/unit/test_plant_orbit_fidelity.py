"""The orbit fidelity: commanded attitude, multi-tick stepping, and SH-20 consistency.

References: the velocity-pointing law of seed thesis 000 (the thruster along the
inertial velocity T, extract-000 §1 and assumption 8) with the body axes +z = T,
+x = W (orbit normal) as plant.plant.velocity_pointing_matrix defines them, times the
pointing error (body -> commanded body); `Plant.step_many(n)` must equal n `step()`
calls bit for bit (same arithmetic, compiled loop); the 6dof (MuJoCo) and orbit
(own RK4) fidelities integrate the same force kernel, so with JGM-3 degree/order 20
gravity (Montenbruck & Gill 2000 §3.2 recursion) they agree to the RK4 round-off after
one orbit (< 1 m), while the tesseral terms move the orbit well away from the zonal-only
solution (their known LEO signature: 10 m - 10 km after one revolution).
"""

from __future__ import annotations

import math

import numpy as np

from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant, quat_to_matrix, velocity_pointing_matrix
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])


def _axis_angle_quat(axis, deg):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    h = math.radians(deg) / 2
    return np.concatenate([[math.cos(h)], math.sin(h) * a])


def test_attitude_is_velocity_pointing_times_the_pointing_error():
    err = _axis_angle_quat([1.0, 0.0, 0.0], 5.0)
    p = Plant(SPEC, EnvironmentConfig(atmosphere="table"), EPOCH, R0, V0, fidelity="orbit",
              pointing_error_q=err)
    for _ in range(20):
        before = p.truth()
        p.step()
        after = p.truth()
        # the attitude held over a tick is the one commanded from the state at its start
        R_cmd = velocity_pointing_matrix(before.r_eci_m, before.v_eci_mps) @ quat_to_matrix(err)
        np.testing.assert_allclose(quat_to_matrix(after.q_ib), R_cmd, atol=1e-12)
    # the body +z axis sits 5 deg off the velocity, rotated about the orbit normal
    t = p.truth()
    R_prev = quat_to_matrix(t.q_ib)
    v_hat = before.v_eci_mps / np.linalg.norm(before.v_eci_mps)
    assert abs(math.degrees(math.acos(R_prev[:, 2] @ v_hat)) - 5.0) < 1e-9
    h_hat = np.cross(before.r_eci_m, before.v_eci_mps)
    h_hat /= np.linalg.norm(h_hat)
    assert abs(R_prev[:, 0] @ h_hat - 1.0) < 1e-12   # a rotation about body x = the orbit normal


def test_without_error_the_body_z_axis_is_the_velocity():
    p = Plant(SPEC, EnvironmentConfig(atmosphere="table"), EPOCH, R0, V0, fidelity="orbit")
    before = p.truth()
    p.step()
    R = quat_to_matrix(p.truth().q_ib)
    np.testing.assert_allclose(R[:, 2], before.v_eci_mps / np.linalg.norm(before.v_eci_mps), atol=1e-14)
    h = np.cross(before.r_eci_m, before.v_eci_mps)
    np.testing.assert_allclose(R[:, 0], h / np.linalg.norm(h), atol=1e-14)


def test_step_many_equals_repeated_step_bit_for_bit():
    """Across MSIS density refreshes (10 s), precession-nutation grid nodes (60 s) and a
    UTC midnight: the compiled multi-tick loop gives the same truth as 6000 step()s."""
    env = EnvironmentConfig(field_cadence_s=7.0)
    epoch = Epoch.from_iso("2025-03-20T23:55:00Z")
    a = Plant(SPEC, env, epoch, R0, V0, fidelity="orbit")
    b = Plant(SPEC, env, epoch, R0, V0, fidelity="orbit")
    for _ in range(6000):
        a.step()
    b.step_many(2500)
    b.step_many(3500)
    ta, tb = a.truth(), b.truth()
    for name in ("r_eci_m", "v_eci_mps", "r_ecef_m", "v_ecef_mps", "q_ib", "b_body_nT", "sun_body_unit",
                 "f_ng_body_mps2"):
        np.testing.assert_array_equal(getattr(ta, name), getattr(tb, name), err_msg=name)
    assert (ta.t_us, ta.jd_utc, ta.altitude_m, ta.sun_fraction) == (tb.t_us, tb.jd_utc, tb.altitude_m, tb.sun_fraction)
    assert ta.t_us == 600_000_000


def test_sh20_orbit_and_6dof_agree_after_one_orbit():
    env = EnvironmentConfig(gravity="sh", sh_degree=20, atmosphere="none", srp=False, eclipse="none",
                            gravity_gradient=False, magnetic_torque=False, field_cadence_s=1e9)
    zonal = EnvironmentConfig(gravity="zonal", atmosphere="none", srp=False, eclipse="none",
                              gravity_gradient=False, magnetic_torque=False, field_cadence_s=1e9)
    tick_us = 500_000
    n = int(round(5300.0e6 / tick_us))
    p6 = Plant(SPEC, env, EPOCH, R0, V0, tick_us=tick_us, fidelity="6dof")
    po = Plant(SPEC, env, EPOCH, R0, V0, tick_us=tick_us, fidelity="orbit")
    pz = Plant(SPEC, zonal, EPOCH, R0, V0, tick_us=tick_us, fidelity="orbit")
    for _ in range(n):
        p6.step()
    po.step_many(n)
    pz.step_many(n)
    r6, v6 = p6.com_state()
    ro, vo = po.com_state()
    assert np.all(np.isfinite(r6)) and np.all(np.isfinite(ro))
    assert np.linalg.norm(r6 - ro) < 1.0
    assert np.linalg.norm(v6 - vo) < 1e-3
    d_tesseral = np.linalg.norm(ro - pz.com_state()[0])
    assert 10.0 < d_tesseral < 1e4, d_tesseral
