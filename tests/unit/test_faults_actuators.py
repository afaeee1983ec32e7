"""Actuator faults of a fault plan: what the plant does while each is armed.

The devices are driven as the bench drives them (command frames in raw counts, one
`apply` per tick, then the plant steps) on the quick-start 3U (spacecraft/3u.toml:
wheel rotor inertia J = 1.9e-5 kg m², Coulomb friction c = 2e-7 N m, viscous
v = 1e-9 N m s, max torque 1e-3 N m; thruster 0.060-0.175 mN, noise ±0.2 %; rods
0.2 A m²), started at rest so the body's rate does not couple into the wheel speeds.
References: the rotor equation J dω/dt = τ_motor − c·tanh(ω/0.01) − v·ω (the plant's
bearing model, plant.forces), solved in closed form for each case below; the tilt of
a misaligned thrust by its angle; a reversed rod's dipole is the negated command.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.run.build import build_actuators, build_plant, build_sensors, spacecraft_of
from bench.scenario import load_scenario
from plant import forces as plant_forces
from protocols.can_codec import CanCodec

J_ROTOR, COULOMB, VISCOUS = 1.9e-5, 2e-7, 1e-9


@pytest.fixture
def bench():
    scn = load_scenario("scenarios/quickstart.toml", ["attitude.w_body_degps=[0.0, 0.0, 0.0]"])
    spec = spacecraft_of(scn)
    plant = build_plant(scn, spec)
    codec = CanCodec()
    suite = build_sensors(scn, spec)
    return plant, build_actuators(spec, plant, suite, codec), codec, suite


def _wheel_cmd(codec, mode: str, values, mask=0b111):
    msg = "WHEEL_TORQUE_CMD_0" if mode == "torque" else "WHEEL_SPEED_CMD_0"
    prefix = "torque_" if mode == "torque" else "speed_"
    raw = codec.from_physical(msg, {f"{prefix}{i}": v for i, v in enumerate(values)})
    return msg, {**raw, "tick_mod": 0, "enable_mask": mask}


def _fly(plant, actuators, commands, ticks: int):
    for _ in range(ticks):
        actuators.apply(commands, plant.t_us)
        plant.step()


def _spin_up(plant, actuators, codec, speed=100.0):
    """Wheel 1 to `speed` rad/s with its own speed loop (time constant J / 2e-5 ~ 1 s)."""
    _fly(plant, actuators, [_wheel_cmd(codec, "speed", [0.0, speed, 0.0])], 200)
    assert plant.wheel_speeds()[1] == pytest.approx(speed, abs=0.5)


def test_wheel_off_ignores_torque_and_coasts_down_under_friction(bench):
    """off on wheel 1 at 100 rad/s, commanded +1e-3 N m for 10 s: the speed falls by
    (c + v ω) t / J = (2e-7 + 1e-7) × 10 / 1.9e-5 = 0.158 rad/s (±3 %: ω drifts 0.2 %
    and the body's reaction is J/I ~ 1e-3), where a working wheel would gain 526 rad/s."""
    plant, actuators, codec, _ = bench
    _spin_up(plant, actuators, codec)
    w0 = plant.wheel_speeds()[1]
    actuators["wheel_drive"].add_fault(0, "off", {"wheel": 1})
    _fly(plant, actuators, [_wheel_cmd(codec, "torque", [0.0, 1e-3, 0.0])], 100)
    expected = -(COULOMB + VISCOUS * w0) * 10.0 / J_ROTOR
    assert plant.wheel_speeds()[1] - w0 == pytest.approx(expected, rel=0.03)
    assert plant.wheel_torque[1] == 0.0
    actuators["wheel_drive"].remove_fault(0)
    _fly(plant, actuators, [_wheel_cmd(codec, "torque", [0.0, 1e-3, 0.0])], 1)
    assert plant.wheel_torque[1] == pytest.approx(1e-3)


def test_wheel_friction_times_k(bench):
    """friction × 100 on wheel 1, zero torque commanded for 10 s: J dω/dt = −(C + V ω)
    with C = 100 c, V = 100 v gives ω(t) = (ω0 + C/V) e^(−V t / J) − C/V; ±0.5 %."""
    plant, actuators, codec, _ = bench
    _spin_up(plant, actuators, codec)
    w0 = plant.wheel_speeds()[1]
    actuators["wheel_drive"].add_fault(0, "friction", {"wheel": 1, "k": 100.0})
    _fly(plant, actuators, [_wheel_cmd(codec, "torque", [0.0, 0.0, 0.0])], 100)
    C, V = 100 * COULOMB, 100 * VISCOUS
    expected = (w0 + C / V) * math.exp(-V * 10.0 / J_ROTOR) - C / V
    assert plant.wheel_speeds()[1] == pytest.approx(expected, rel=0.005)
    actuators["wheel_drive"].remove_fault(0)
    base = plant_forces.WHEEL_FRICTION + 2
    assert (plant.P[base], plant.P[base + 1]) == (COULOMB, VISCOUS)   # restored


def test_wheel_stiction_holds_it_at_rest_until_breakaway(bench):
    """stiction 5e-4 N m on wheel 0, 4e-4 N m commanded for 5 s from rest: below the
    breakaway torque the rotor does not start (|ω| < 0.01 rad/s: only the body's reaction
    to wheel 2 moves it); the healthy wheel 2, same command, reaches 4e-4 × 5 / J =
    105 rad/s (±2 %). Then 6e-4 N m breaks it free: (6e-4 − c) × 1 s / J = 31.6 rad/s
    (±2 %)."""
    plant, actuators, codec, _ = bench
    actuators["wheel_drive"].add_fault(0, "stiction", {"wheel": 0, "torque_Nm": 5e-4})
    _fly(plant, actuators, [_wheel_cmd(codec, "torque", [4e-4, 0.0, 4e-4])], 50)
    w = plant.wheel_speeds()
    assert abs(w[0]) < 0.01
    assert w[2] == pytest.approx(4e-4 * 5.0 / J_ROTOR, rel=0.02)
    _fly(plant, actuators, [_wheel_cmd(codec, "torque", [6e-4, 0.0, 0.0])], 10)
    assert plant.wheel_speeds()[0] == pytest.approx((6e-4 - COULOMB) * 1.0 / J_ROTOR, rel=0.02)


def test_wheel_power_limited(bench):
    """power_limited 0.01 W on wheel 1 at 100 rad/s, full torque commanded for 1 s:
    J ω dω/dt = P gives ω(1 s) = sqrt(ω0² + 2 P t / J) = 105.1 rad/s (±0.5 %: the limit
    is set at each tick's starting speed), not the 152 rad/s of full torque."""
    plant, actuators, codec, _ = bench
    _spin_up(plant, actuators, codec)
    w0 = plant.wheel_speeds()[1]
    actuators["wheel_drive"].add_fault(0, "power_limited", {"wheel": 1, "power_W": 0.01})
    _fly(plant, actuators, [_wheel_cmd(codec, "torque", [0.0, 1e-3, 0.0])], 10)
    assert plant.wheel_speeds()[1] == pytest.approx(math.sqrt(w0 ** 2 + 2 * 0.01 * 1.0 / J_ROTOR), rel=0.005)


def _thrust(codec, on: bool, level_N: float):
    raw = codec.from_physical("THRUST_CMD", {"thrust": level_N})
    return "THRUST_CMD", {**raw, "thruster_id": 0, "on": int(on), "tick_mod": 0}


def test_thruster_stuck_on_and_stuck_off(bench):
    """stuck_on: the valve open at thrust_max_N = 0.175 mN (±0.2 % noise) while the
    flight software commands it off; stuck_off: no thrust while commanded 0.15 mN."""
    plant, actuators, codec, _ = bench
    unit = actuators["thruster_unit"]
    unit.add_fault(0, "stuck_on", {"thruster": 0, "level_N": None})
    _fly(plant, actuators, [_thrust(codec, False, 0.0)], 5)
    assert plant.thrusters.thrust_N[0] == pytest.approx(1.75e-4, rel=0.002)
    assert unit.telemetry()["on"] == [False]      # what was commanded
    unit.remove_fault(0)
    unit.add_fault(1, "stuck_off", {"thruster": 0})
    _fly(plant, actuators, [_thrust(codec, True, 1.5e-4)], 5)
    assert plant.thrusters.thrust_N[0] == 0.0


def test_thruster_degraded_and_misaligned(bench):
    """degraded 0.5: 0.15 mN commanded, 0.075 mN delivered (±0.2 % noise; below the
    healthy 0.060 mN floor, as the degraded range is scaled too); misaligned 10°: the
    body force makes 10° (±1e-9 rad) with the nominal +z; both undone on removal."""
    plant, actuators, codec, _ = bench
    unit = actuators["thruster_unit"]
    unit.add_fault(0, "degraded", {"thruster": 0, "factor": 0.5})
    unit.add_fault(1, "misaligned", {"thruster": 0, "angle_deg": 10.0, "azimuth_deg": 0.0})
    _fly(plant, actuators, [_thrust(codec, True, 1.5e-4)], 3)
    assert plant.thrusters.thrust_N[0] == pytest.approx(0.75e-4, rel=0.002)
    f = plant.P[plant_forces.F_THR:plant_forces.F_THR + 3]
    assert math.acos(f[2] / np.linalg.norm(f)) == pytest.approx(math.radians(10.0), abs=1e-9)
    unit.remove_fault(0)
    unit.remove_fault(1)
    _fly(plant, actuators, [_thrust(codec, True, 1.5e-4)], 3)
    f = plant.P[plant_forces.F_THR:plant_forces.F_THR + 3]
    assert plant.thrusters.thrust_N[0] == pytest.approx(1.5e-4, rel=0.002)
    assert f[0] == 0.0 and f[1] == 0.0


def _dipole(codec, d):
    raw = codec.from_physical("MTQ_CMD", {"dipole_x": d[0], "dipole_y": d[1], "dipole_z": d[2]})
    return "MTQ_CMD", {**raw, "tick_mod": 0, "enable": 1}


def test_magnetorquer_reversed_and_off(bench):
    """reversed on x: the plant and the magnetometer get (−0.1, 0.05, −0.02) A m² for a
    command (0.1, 0.05, −0.02) (to the 1e-5 A m² LSB); off on every rod: zero."""
    plant, actuators, codec, suite = bench
    mtq = actuators["mtq_driver"]
    mtq.add_fault(0, "reversed", {"axes": [0]})
    _fly(plant, actuators, [_dipole(codec, (0.1, 0.05, -0.02))], 1)
    np.testing.assert_allclose(plant.dipole_cmd, [-0.1, 0.05, -0.02], atol=1e-5)
    np.testing.assert_allclose(suite["mag"].dipole_body_Am2, [-0.1, 0.05, -0.02], atol=1e-5)
    mtq.remove_fault(0)
    mtq.add_fault(1, "off", {"axes": None})
    _fly(plant, actuators, [_dipole(codec, (0.1, 0.05, -0.02))], 1)
    assert list(plant.dipole_cmd) == [0.0, 0.0, 0.0]


def test_actuator_fault_beyond_what_is_fitted_refused(bench):
    """A wheel or thruster index beyond the spacecraft's is refused, naming the fix."""
    _, actuators, _, _ = bench
    with pytest.raises(ValueError, match="wheel = 0..2"):
        actuators["wheel_drive"].add_fault(0, "off", {"wheel": 3})
    with pytest.raises(ValueError, match="thruster 2 is not fitted"):
        actuators["thruster_unit"].add_fault(0, "stuck_off", {"thruster": 2})
    with pytest.raises(ValueError, match="implemented"):
        actuators["mtq_driver"].add_fault(0, "stuck", {})
