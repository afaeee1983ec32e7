"""The plant's fast paths against the slower paths they replace, value for value.

References: MuJoCo's own Python bindings (`mujoco.mj_step`, `mujoco.MjData` arrays)
for the compiled tick that calls MuJoCo's C `mj_step` directly and for the mjData
offsets it and the passive callback use; the spacecraft's exported MJCF with its
visual geoms (`plant.mjcf.spacecraft_mjcf(visual=True)`, what `bench model --export`
writes) for the visual-free model the plant steps; the full force model
(`Plant.applied_wrench`, `forces.wrench_com`) for the truth's non-gravitational
specific force; the allocating field kernel `geomagnetic.b_ecef_kernel` (itself
checked against the WMM2025 report in test_env_geomagnetic.py) for the plant's
allocation-free field kernel. The fast paths do the same arithmetic, so the
tolerance is zero: any difference is a bug, not rounding.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import mujoco

from plant import forces, passive
from plant.environment import geomagnetic
from plant.environment.time import Epoch
from plant.mjcf import spacecraft_mjcf
from plant.plant import EnvironmentConfig, Plant
from plant.spacecraft import load_spacecraft
from plant.truth import TruthSample

SPEC = load_spacecraft("spacecraft/3u.toml")
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])      # seed 000 Phase II start (extract-000 §7)
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
FULL = EnvironmentConfig()


def _plant(**kw) -> Plant:
    p = Plant(SPEC, FULL, EPOCH, R0, V0, q_ib=[0.9, 0.1, -0.3, 0.2], w_body_radps=[0.001, -0.002, 0.0005], **kw)
    p.command_wheels(np.array([0, 1, 0], dtype=np.int8), np.array([2e-5, 40.0, -1e-5]))
    p.command_dipole([0.05, -0.02, 0.01])
    return p


def _state(p: Plant) -> np.ndarray:
    return np.concatenate([p.data.qpos, p.data.qvel, p.r_origin, p.v_origin, [p.data.time, p.t_us],
                           p.P[forces.B_ECI_NT:forces.B_ECI_NT + 3], p.P[forces.SUN:forces.SUN + 3]])


def _step_through_bindings(p: Plant) -> None:
    """Plant.step as it was written with the bindings: pre_6dof, mujoco.mj_step,
    post_6dof (+ env_update), the thrusters and mass properties in Python."""
    P = p.P
    thrusting = p._thrust_active
    if thrusting:
        p._thrust_tick()
    p.data.time = forces.pre_6dof(P, p._qpos, p._qvel, p._ctrl, p.wheel_cmd.mode, p.wheel_cmd.value,
                                  p.dipole_cmd)
    for _ in range(p.substeps):
        mujoco.mj_step(p.model, p.data)
    if thrusting:
        forces.post_6dof(P, p._qpos, p._qvel)
        p._update_mass_properties()
        flags = forces.env_update(P, p._wmm, p._qpos, p._qvel, P[forces.T_US])
    else:
        flags = forces.post_6dof_env(P, p._wmm, p._qpos, p._qvel)
    if flags:
        p._serve(flags, P[forces.T_US])


@pytest.mark.parametrize("substeps", [1, 2])
def test_compiled_tick_equals_the_bindings_step_bit_for_bit(substeps):
    """1200 ticks (two minutes: density refreshes, a precession-nutation node, a thruster
    burn with its mass change): the compiled tick and the bindings' path agree exactly."""
    fast, ref = _plant(substeps=substeps), _plant(substeps=substeps)
    worst = 0.0
    for k in range(1200):
        if k == 300:
            for p in (fast, ref):
                p.command_thruster(0, True, 1.2e-4)
        if k == 700:
            for p in (fast, ref):
                p.command_thruster(0, False, 0.0)
        fast.step()
        _step_through_bindings(ref)
        worst = max(worst, float(np.max(np.abs(_state(fast) - _state(ref)))))
    assert worst == 0.0
    assert fast.thrusters.impulse_Ns[0] == ref.thrusters.impulse_Ns[0] > 0.0


def test_mjdata_offsets_point_at_the_fields_the_bindings_expose():
    """The offsets the callback and the compiled tick use, read back on a fresh MjData of
    another model: the time value and the array addresses MuJoCo's bindings report."""
    import ctypes
    off_time, off_qpos, off_qvel, off_qfrc, off_user, off_ctrl = passive._discover_offsets()
    m = mujoco.MjModel.from_xml_string(spacecraft_mjcf(SPEC).replace(
        "<compiler", '<size nuserdata="3"/>\n  <compiler', 1))
    d = mujoco.MjData(m)
    d.time = 1234.5
    base = d._address
    assert ctypes.c_double.from_address(base + off_time).value == 1234.5
    for off, arr in ((off_qpos, d.qpos), (off_qvel, d.qvel), (off_qfrc, d.qfrc_passive),
                     (off_user, d.userdata), (off_ctrl, d.ctrl)):
        assert ctypes.c_uint64.from_address(base + off).value == arr.ctypes.data


def test_visual_free_model_has_the_exported_models_dynamics():
    """The plant steps the model without light, geoms and sites; its inertial data and
    one RK4 step from the same state equal those of the exported (visual) model."""
    vis = mujoco.MjModel.from_xml_string(spacecraft_mjcf(SPEC, visual=True))
    bare = mujoco.MjModel.from_xml_string(spacecraft_mjcf(SPEC, visual=False))
    assert (bare.ngeom, bare.nsite, bare.nlight) == (0, 0, 0) and vis.ngeom > 0
    for name in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_subtreemass",
                 "jnt_axis", "jnt_type", "actuator_ctrlrange", "actuator_gear"):
        np.testing.assert_array_equal(getattr(bare, name), getattr(vis, name), err_msg=name)
    out = []
    for m in (vis, bare):
        d = mujoco.MjData(m)
        d.qpos[3:7] = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
        d.qvel[:] = [0.01, -0.02, 0.03, 0.001, -0.002, 0.0005, 30.0, -20.0, 10.0]
        d.ctrl[:] = [2e-4, -1e-4, 5e-5]
        for _ in range(20):
            mujoco.mj_step(m, d)
        out.append(np.concatenate([d.qpos, d.qvel]))
    np.testing.assert_array_equal(out[0], out[1])
    # the plant itself steps the bare model
    assert _plant().model.ngeom == 0


def test_truth_record_is_immutable_and_its_f_ng_is_the_force_models():
    """TruthSample keeps its field names and cannot be reassigned; the truth's
    non-gravitational specific force (surface forces only) equals the third output of
    the full force model at the same state, and its vectors equal the plant's state."""
    p = _plant()
    for _ in range(50):
        p.step()
    t = p.truth()
    # built without __init__: every dataclass field present, nothing else, still frozen
    assert type(t) is TruthSample
    assert sorted(vars(t)) == sorted(f.name for f in dataclasses.fields(TruthSample))
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.r_eci_m = np.zeros(3)
    assert dataclasses.replace(t, tick=7).tick == 7
    _, _, fng = p.applied_wrench()
    # applied_wrench builds the attitude matrix with MuJoCo's mju_quat2Mat, the truth
    # with the kernels' normalising formula: equal to a few ulp
    np.testing.assert_allclose(t.f_ng_body_mps2, fng, rtol=1e-14, atol=0.0)
    r, v = p.com_state()
    np.testing.assert_array_equal(t.r_eci_m, r)
    np.testing.assert_array_equal(t.v_eci_mps, v)
    np.testing.assert_array_equal(t.q_ib, p.data.qpos[3:7])
    np.testing.assert_array_equal(t.wheel_speed_radps, p.data.qvel[6:9])
    assert (t.tick, t.t_us) == (50, 50 * p.tick_us)
    assert t.jd_utc == p.jd_utc and t.altitude_m == p.altitude_m and t.mass_kg == p.P[forces.MASS]
    # a fresh record each tick: no array is the plant's own state
    p.step()
    t2 = p.truth()
    assert not np.shares_memory(t.r_eci_m, t2.r_eci_m)
    assert np.linalg.norm(fng) > 0.0


def test_allocation_free_field_kernel_equals_the_allocating_one():
    """b_ecef_work_kernel with caller-held rows and recursion tables against
    b_ecef_kernel, at 200 random LEO positions, for WMM2025 (degree 12) and WMMHR2025
    (degree 133)."""
    rng = np.random.default_rng(3)
    r = rng.normal(size=(200, 3))
    r *= (6.371e6 + rng.uniform(2e5, 8e5, 200))[:, None] / np.linalg.norm(r, axis=1, keepdims=True)
    for name in ("WMM2025", "WMMHR2025"):
        mag = geomagnetic.load_model(name)
        g_t, h_t = geomagnetic.coefficients_at(mag, 2026.3)
        work = np.full((geomagnetic.WORK_ROWS, mag.n_max + 1), np.nan)   # stale rows must not leak in
        rec = geomagnetic.recursion_tables(mag.n_max)
        for x in r[:40] if name == "WMMHR2025" else r:
            a = np.empty(3)
            b = np.empty(3)
            geomagnetic.b_ecef_kernel(g_t, h_t, mag.r_ref_m, x, a)
            geomagnetic.b_ecef_work_kernel(g_t, h_t, mag.r_ref_m, x, b, work, rec)
            np.testing.assert_array_equal(a, b)


def test_truths_surface_wrench_reused_at_the_next_first_stage_only_when_unchanged():
    """Stepping with a truth() after every tick (whose surface wrench the next tick's
    first RK4 stage reuses) equals stepping without any truth, bit for bit, through
    wheel, dipole and thruster commands and a rate kick written into MjData between
    truth() and step(); and the stored wrench is really what that stage uses."""
    with_truth, without = _plant(), _plant()
    for k in range(400):
        if k == 100:
            for p in (with_truth, without):
                p.command_thruster(0, True, 1.0e-4)
        if k == 150:
            for p in (with_truth, without):
                p.command_thruster(0, False, 0.0)
        if k == 200:
            for p in (with_truth, without):
                p.command_dipole([-0.03, 0.04, 0.0])
                p.command_wheels(np.array([1, 1, 1], dtype=np.int8), np.array([10.0, -10.0, 5.0]))
        with_truth.truth()
        if k == 250:
            for p in (with_truth, without):
                p.data.qvel[3] += 1e-4            # after the truth: the stored wrench is stale
        with_truth.step()
        without.step()
        np.testing.assert_array_equal(_state(with_truth), _state(without))
    # a deliberately wrong stored force shows up in the next step: the cache is used
    probe, ref = _plant(), _plant()
    for p in (probe, ref):
        p.step()
        p.truth()
    probe.P[forces.SC_VAL] += 1.0                 # 1 N more along body x, first stage only
    probe.step()
    ref.step()
    # RK4 weighs its first stage by h/6 (Butcher tableau): dv = h/6 * 1 N / m, analytic
    dv = np.linalg.norm(probe.com_state()[1] - ref.com_state()[1])
    assert dv == pytest.approx(probe.dt_s / 6.0 / probe.P[forces.MASS], rel=0.05)


def test_wheel_motors_through_the_callback_equal_mujocos_actuators():
    """The plant's model has MuJoCo's actuation stage off and applies the wheel motors'
    torques in the passive callback; the reference is the same tick with MuJoCo's own
    motor actuators (actuation on, the callback's motor term zeroed): 300 ticks of
    wheel commands in torque and speed mode (clamped at the motor's limit, a wheel run
    to its speed limit), equal to accumulated round-off (the sum order of the
    generalised forces differs): velocities within 1e-13 of the largest (the 650 rad/s
    wheel; measured 6e-15), attitude within 1e-10 (measured 9e-12)."""
    fast, ref = _plant(), _plant()
    ref.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    nw = ref.n_wheels
    for k in range(300):
        if k == 100:
            for p in (fast, ref):
                p.command_wheels(np.array([1, 0, 1], dtype=np.int8), np.array([60.0, 5e-3, -30.0]))
        fast.step()
        P = ref.P
        ref.data.time = forces.pre_6dof(P, ref._qpos, ref._qvel, ref._ctrl, ref.wheel_cmd.mode,
                                        ref.wheel_cmd.value, ref.dipole_cmd)
        torque = P[forces.WHEEL_TORQUE:forces.WHEEL_TORQUE + nw].copy()
        P[forces.WHEEL_TORQUE:forces.WHEEL_TORQUE + nw] = 0.0      # MuJoCo's actuators apply ctrl
        mujoco.mj_step(ref.model, ref.data)
        P[forces.WHEEL_TORQUE:forces.WHEEL_TORQUE + nw] = torque
        flags = forces.post_6dof_env(P, ref._wmm, ref._qpos, ref._qvel)
        if flags:
            ref._serve(flags, P[forces.T_US])
        assert np.max(np.abs(fast.data.qvel - ref.data.qvel)) <= 1e-13 * np.max(np.abs(ref.data.qvel))
    np.testing.assert_allclose(fast.data.qpos, ref.data.qpos, rtol=0.0, atol=1e-10)
    assert np.max(np.abs(fast.data.qvel[6:9])) > 1.0          # the wheels were really driven
