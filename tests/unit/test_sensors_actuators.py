"""The actuator devices (sensors.wheel_drive, sensors.thruster_unit, sensors.mtq_driver) and
their suite (sensors.actuator_suite).

References: the team's CAN table (protocols/cubesat.dbc, read here with cantools, an
independent reader, for each signal's factor: physical = raw x factor), golden
payloads packed by hand from that table (each raw value, two's complement if signed,
LSB-first at its bit offset of a little-endian 64-bit word, as in
test_protocols_dbc.py), and the ratings of spacecraft/3u.toml (wheels 1.0e-3 N·m and
650 rad/s, thruster 6.0e-5..1.75e-4 N, rods 0.2 A·m² per axis). Most tests drive the
devices into a recording stand-in of the plant's three public command methods; the
last ones drive the real Plant and the magnetometer of a built run.
"""

from __future__ import annotations

from pathlib import Path

import cantools
import numpy as np
import pytest

from plant.spacecraft import load_spacecraft
from protocols.can_codec import CanCodec
from sensors import ActuatorSuite, ActuatorTiming, MtqDriver, ThrusterUnit, WheelDrive

ROOT = Path(__file__).resolve().parents[2]
SPEC = load_spacecraft(ROOT / "spacecraft" / "3u.toml")
CODEC = CanCodec()
DB = cantools.database.load_file(str(ROOT / "protocols" / "cubesat.dbc"))
TICK_US = 100_000


def factor(message: str, signal: str) -> float:
    return float(DB.get_message_by_name(message).get_signal_by_name(signal).scale)


class RecordingPlant:
    """The plant's public command methods, recording every call (what reached the plant)."""

    def __init__(self, n_wheels=3, n_thrusters=1):
        self.calls = []
        self.wheel_mode = np.zeros(n_wheels, dtype=np.int8)
        self.wheel_value = np.zeros(n_wheels)
        self.thruster = [(False, 0.0)] * n_thrusters
        self.dipole = np.zeros(3)

    def command_wheels(self, mode, value):
        self.wheel_mode[:], self.wheel_value[:] = mode, value
        self.calls.append("wheels")

    def command_thruster(self, index, on, thrust_N):
        self.thruster[index] = (bool(on), float(thrust_N))
        self.calls.append("thruster")

    def command_dipole(self, dipole_Am2):
        self.dipole[:] = dipole_Am2
        self.calls.append("dipole")


def timing(latency_ticks=0, watchdog_s=1.0):
    return ActuatorTiming(TICK_US, latency_ticks, watchdog_s)


def suite_of(plant=None, **options):
    plant = plant or RecordingPlant()
    return ActuatorSuite.from_spec(SPEC, plant, CODEC, TICK_US, options=options), plant


def frame(message: str, payload_hex: str):
    """Decode a hand-packed payload through the codec, as a received frame would be."""
    d = CODEC.decode_payload(CODEC.ids[message], bytes.fromhex(payload_hex))
    assert d is not None, f"{message} {payload_hex} does not decode"
    return d.name, d.signals


def torque_cmd(torques_Nm, mask=0b111, message="WHEEL_TORQUE_CMD_0"):
    base = 0 if message.endswith("0") else 3
    prefix = "torque_" if "TORQUE" in message else "speed_"
    raw = CODEC.from_physical(message, {f"{prefix}{base + k}": v for k, v in enumerate(torques_Nm)})
    return message, {**raw, "tick_mod": 0, "enable_mask": mask}


def thrust_cmd(thrust_N, on=1, thruster_id=0):
    return "THRUST_CMD", {**CODEC.from_physical("THRUST_CMD", {"thrust": thrust_N}), "thruster_id": thruster_id,
                          "on": on, "tick_mod": 0}


def mtq_cmd(dipole_Am2, enable=1):
    raw = CODEC.from_physical("MTQ_CMD", dict(zip(("dipole_x", "dipole_y", "dipole_z"), dipole_Am2)))
    return "MTQ_CMD", {**raw, "tick_mod": 0, "enable": enable}


# ------------------------------------------------------------------ golden frames

def test_wheel_torque_golden_frame_gives_the_dbc_values():
    # torque_0 = 5000, torque_1 = -2500, torque_2 = 1 counts, tick_mod 0x11, enable_mask 7
    suite, plant = suite_of()
    suite.apply([frame("WHEEL_TORQUE_CMD_0", "88 13 3c f6 01 00 11 07")], 0)
    f = factor("WHEEL_TORQUE_CMD_0", "torque_0")
    assert f == 1e-7
    np.testing.assert_allclose(plant.wheel_value, [5000 * f, -2500 * f, 1 * f], rtol=0, atol=f / 2)
    np.testing.assert_allclose(plant.wheel_value, [5e-4, -2.5e-4, 1e-7], rtol=0, atol=f / 2)
    assert list(plant.wheel_mode) == [0, 0, 0]


def test_wheel_speed_golden_frame_gives_the_dbc_values_and_its_mask():
    # speed_0 = 2000, speed_1 = -200, speed_2 = 0 counts, enable_mask 0b011
    suite, plant = suite_of()
    suite.apply([frame("WHEEL_SPEED_CMD_0", "d0 07 38 ff 00 00 00 03")], 0)
    f = factor("WHEEL_SPEED_CMD_0", "speed_0")
    assert f == 0.05
    np.testing.assert_allclose(plant.wheel_value, [100.0, -10.0, 0.0], rtol=0, atol=f / 2)
    assert list(plant.wheel_mode) == [1, 1, 0]   # slot 2 switched off: torque mode, zero torque


def test_thrust_golden_frame_gives_the_dbc_value():
    # thrust = 100000 counts, thruster_id 0, on 1, tick_mod 0x2a
    suite, plant = suite_of()
    suite.apply([frame("THRUST_CMD", "a0 86 01 00 10 2a 00 00")], 0)
    f = factor("THRUST_CMD", "thrust")
    assert f == 1e-9
    on, level = plant.thruster[0]
    assert on
    assert level == pytest.approx(1e-4, abs=f / 2)


def test_mtq_golden_frame_gives_the_dbc_values():
    # dipole = (10000, -5000, 20000) counts, tick_mod 0x63, enable 1
    suite, plant = suite_of()
    suite.apply([frame("MTQ_CMD", "10 27 78 ec 20 4e 63 01")], 0)
    f = factor("MTQ_CMD", "dipole_x")
    assert f == 1e-5
    np.testing.assert_allclose(plant.dipole, [0.1, -0.05, 0.2], rtol=0, atol=f / 2)


@pytest.mark.parametrize("value", [3.3e-4, -7.77777e-4, 1.23456789e-5])
def test_wheel_command_quantised_to_half_an_lsb_by_the_codec(value):
    suite, plant = suite_of()
    suite.apply([torque_cmd([value, 0.0, 0.0])], 0)
    assert abs(plant.wheel_value[0] - value) <= factor("WHEEL_TORQUE_CMD_0", "torque_0") / 2 * (1 + 1e-9)


# ------------------------------------------------------------------ latency

@pytest.mark.parametrize("latency", [0, 1, 3])
def test_command_at_tick_k_acts_at_tick_k_plus_latency(latency):
    suite, plant = suite_of(wheel_drive={"latency_ticks": latency}, thruster_unit={"latency_ticks": latency},
                            mtq_driver={"latency_ticks": latency})
    k = 5
    for tick in range(k + latency + 2):
        cmds = [torque_cmd([4e-4, 0, 0]), thrust_cmd(1e-4), mtq_cmd([0.1, 0, 0])] if tick == k else []
        suite.apply(cmds, tick * TICK_US)
        acting = tick >= k + latency
        assert (plant.wheel_value[0] == pytest.approx(4e-4, abs=5e-8)) == acting, tick
        assert plant.thruster[0][0] == acting, tick
        assert (plant.dipole[0] == pytest.approx(0.1, abs=5e-6)) == acting, tick


def test_commands_keep_their_order_through_the_latency():
    suite, plant = suite_of(wheel_drive={"latency_ticks": 2})
    seen = []
    for tick in range(8):
        suite.apply([torque_cmd([tick * 1e-5, 0, 0])], tick * TICK_US)
        seen.append(round(plant.wheel_value[0] / 1e-5))
    assert seen == [0, 0, 0, 1, 2, 3, 4, 5]


# ------------------------------------------------------------------ saturation

def test_wheel_value_rounded_past_the_rating_saturates_at_it():
    # a rating off the 1e-7 N·m grid: 0.99996e-3 rounds to 10000 counts = 1.0e-3 N·m
    plant = RecordingPlant()
    drive = WheelDrive("wd", [0.99996e-3] * 3, [650.0] * 3, timing(), CODEC, plant)
    assert drive.receive(*torque_cmd([0.99996e-3, -0.99996e-3, 0.0]), 0)
    drive.tick(0)
    assert list(plant.wheel_value) == [0.99996e-3, -0.99996e-3, 0.0]


def test_thrust_saturates_to_the_thrusters_range_when_the_valve_is_open():
    suite, plant = suite_of()
    t_min = SPEC.thrusters[0].thrust_min_N
    suite.apply([thrust_cmd(3e-5)], 0)
    assert plant.thruster[0] == (True, t_min)           # 6.0e-5 N: the lowest level of an open valve
    suite.apply([thrust_cmd(0.0, on=0)], TICK_US)
    assert plant.thruster[0] == (False, 0.0)            # closed: the level is not raised


def test_mtq_value_rounded_past_the_rating_saturates_at_it():
    plant = RecordingPlant()
    drv = MtqDriver("mtq", [0.099996, 0.2, 0.2], timing(), CODEC, plant)
    assert drv.receive(*mtq_cmd([0.099996, 0.0, -0.2]), 0)
    drv.tick(0)
    assert list(plant.dipole) == [0.099996, 0.0, -0.2]


# ------------------------------------------------------------------ refusals

def test_out_of_rating_commands_are_refused_counted_and_not_applied():
    suite, plant = suite_of()
    suite.apply([torque_cmd([2e-4, 0, 0]), thrust_cmd(1e-4), mtq_cmd([0.05, 0, 0])], 0)
    before = (plant.wheel_value.copy(), plant.thruster[0], plant.dipole.copy())
    # one count past each rating: 1.0e-3 N·m + 1e-7, 1.75e-4 N + 1e-9, 0.2 A·m² + 1e-5
    suite.apply([torque_cmd([1.0e-3 + 1e-7, 0, 0]), thrust_cmd(1.75e-4 + 1e-9), mtq_cmd([0.0, 0.0, -0.2 - 1e-5])],
                TICK_US)
    np.testing.assert_array_equal(plant.wheel_value, before[0])
    assert plant.thruster[0] == before[1]
    np.testing.assert_array_equal(plant.dipole, before[2])
    for name in ("wheel_drive", "thruster_unit", "mtq_driver"):
        tm = suite[name].telemetry()
        assert (tm["received"], tm["accepted"], tm["refused"], tm["refused_out_of_rating"]) == (2, 1, 1, 1), name


def test_speed_command_beyond_the_wheels_max_speed_is_refused():
    suite, plant = suite_of()
    suite.apply([torque_cmd([650.0, -650.0, 0.0], message="WHEEL_SPEED_CMD_0")], 0)
    assert list(plant.wheel_mode) == [1, 1, 1] and plant.wheel_value[0] == 650.0
    suite.apply([torque_cmd([650.05, 0.0, 0.0], message="WHEEL_SPEED_CMD_0")], TICK_US)
    assert plant.wheel_value[0] == 650.0
    assert suite["wheel_drive"].telemetry()["refused_out_of_rating"] == 1


def test_commands_for_devices_that_are_not_fitted_are_refused_and_counted():
    suite, plant = suite_of()
    # 3u.toml: three wheels, one thruster
    suite.apply([torque_cmd([1e-4, 0, 0], mask=0b001, message="WHEEL_TORQUE_CMD_1"), thrust_cmd(1e-4, thruster_id=1)],
                0)
    assert plant.calls == []
    assert suite["wheel_drive"].telemetry()["refused_unknown_index"] == 1
    assert suite["thruster_unit"].telemetry()["refused_unknown_index"] == 1
    # a frame for wheels 3..5 with every slot off addresses nothing that exists: harmless
    suite.apply([torque_cmd([0, 0, 0], mask=0, message="WHEEL_TORQUE_CMD_1")], TICK_US)
    assert suite["wheel_drive"].telemetry()["refused"] == 1


def test_a_frame_enabling_a_missing_wheel_is_refused_as_a_whole():
    plant = RecordingPlant(n_wheels=2)
    drive = WheelDrive("wd", [1e-3] * 2, [650.0] * 2, timing(), CODEC, plant)
    assert not drive.receive(*torque_cmd([1e-4, 1e-4, 0.0], mask=0b111), 0)
    assert drive.receive(*torque_cmd([1e-4, 2e-4, 0.0], mask=0b011), 0)
    drive.tick(0)
    np.testing.assert_allclose(plant.wheel_value, [1e-4, 2e-4], atol=5e-8)


def test_a_spacecraft_without_rods_refuses_a_dipole_but_takes_zero():
    plant = RecordingPlant()
    drv = MtqDriver("mtq", [0.0, 0.0, 0.0], timing(), CODEC, plant)
    assert not drv.receive(*mtq_cmd([1e-5, 0.0, 0.0]), 0)
    assert drv.receive(*mtq_cmd([0.0, 0.0, 0.0]), 0)
    assert drv.stats["refused_out_of_rating"] == 1


def test_malformed_and_unowned_messages_are_counted_and_dropped():
    suite, plant = suite_of()
    name, raw = torque_cmd([1e-4, 0, 0])
    del raw["enable_mask"]
    suite.apply([(name, raw), ("MAG", {"bx": 1, "by": 2, "bz": 3}), ("NOT_A_MESSAGE", {})], 0)
    assert plant.calls == []
    assert suite["wheel_drive"].telemetry()["refused_malformed"] == 1
    assert suite.telemetry()["unrouted"] == 2


# ------------------------------------------------------------------ enable masks

@pytest.mark.parametrize("mask", range(8))
def test_enable_mask_switches_each_slot(mask):
    suite, plant = suite_of()
    suite.apply([torque_cmd([1e-4, 2e-4, 3e-4], mask=mask)], 0)
    expected = [(1e-4, 2e-4, 3e-4)[k] if (mask >> k) & 1 else 0.0 for k in range(3)]
    np.testing.assert_allclose(plant.wheel_value, expected, rtol=0, atol=5e-8)


def test_mtq_enable_off_is_zero_dipole():
    suite, plant = suite_of()
    suite.apply([mtq_cmd([0.1, 0.1, 0.1])], 0)
    suite.apply([mtq_cmd([0.1, 0.1, 0.1], enable=0)], TICK_US)
    assert list(plant.dipole) == [0.0, 0.0, 0.0]


# ------------------------------------------------------------------ watchdog

def test_watchdog_returns_every_device_to_its_safe_output():
    suite, plant = suite_of(wheel_drive={"watchdog_s": 0.5}, thruster_unit={"watchdog_s": 0.5},
                            mtq_driver={"watchdog_s": 0.5})
    suite.apply([torque_cmd([4e-4, -4e-4, 1e-4]), thrust_cmd(1e-4), mtq_cmd([0.1, -0.1, 0.05])], 0)
    for tick in range(1, 5):     # 0.4 s of silence: still held
        suite.apply([], tick * TICK_US)
    assert plant.wheel_value[0] != 0.0 and plant.thruster[0][0] and plant.dipole[0] != 0.0
    suite.apply([], 5 * TICK_US)  # 0.5 s: safe
    assert list(plant.wheel_value) == [0.0, 0.0, 0.0] and list(plant.wheel_mode) == [0, 0, 0]
    assert plant.thruster[0] == (False, 0.0)
    assert list(plant.dipole) == [0.0, 0.0, 0.0]
    n_calls = len(plant.calls)
    for tick in range(6, 20):     # it stays safe, without commanding the plant again
        suite.apply([], tick * TICK_US)
    assert len(plant.calls) == n_calls
    assert all(suite[n].telemetry()["timeouts"] == 1 for n in ("wheel_drive", "thruster_unit", "mtq_driver"))
    suite.apply([thrust_cmd(1e-4)], 20 * TICK_US)   # a new command re-arms it
    assert plant.thruster[0][0] and not suite["thruster_unit"].timed_out


def test_commands_every_tick_never_trip_the_default_watchdog():
    suite, plant = suite_of()
    for tick in range(100):
        suite.apply([torque_cmd([1e-4, 0, 0]), thrust_cmd(1e-4), mtq_cmd([0.1, 0, 0])], tick * TICK_US)
    assert all(suite[n].telemetry()["timeouts"] == 0 for n in ("wheel_drive", "thruster_unit", "mtq_driver"))


def test_refused_commands_do_not_feed_the_watchdog():
    suite, plant = suite_of(thruster_unit={"watchdog_s": 0.3})
    suite.apply([thrust_cmd(1e-4)], 0)
    for tick in range(1, 4):
        suite.apply([thrust_cmd(1e-4, thruster_id=2)], tick * TICK_US)
    assert plant.thruster[0] == (False, 0.0)
    assert suite["thruster_unit"].telemetry()["timeouts"] == 1


# ------------------------------------------------------------------ construction

@pytest.mark.parametrize("options, field", [
    ({"wheel_drive": {"latency_ticks": -1}}, "latency_ticks"),
    ({"thruster_unit": {"watchdog_s": 0.2, "latency_ticks": 2}}, "watchdog_s"),
    ({"mtq_driver": {"latency": 1}}, "latency"),
    ({"reaction_wheels": {}}, "reaction_wheels"),
])
def test_bad_options_are_refused_by_name(options, field):
    with pytest.raises(ValueError, match=field):
        ActuatorSuite.from_spec(SPEC, RecordingPlant(), CODEC, TICK_US, options=options)


def test_two_devices_owning_one_message_are_refused():
    p = RecordingPlant()
    with pytest.raises(ValueError, match="THRUST_CMD"):
        ActuatorSuite([ThrusterUnit("a", [0.0], [1e-3], timing(), CODEC, p),
                       ThrusterUnit("b", [0.0], [1e-3], timing(), CODEC, p)])


def test_every_fsw_command_message_of_the_dbc_has_one_owner():
    suite, _ = suite_of()
    commands = [m.name for m in DB.messages if "FSW" in m.senders and "_CMD" in m.name]
    assert len(commands) == 6
    assert sorted(commands) == sorted(m for d in suite.devices for m in d.messages)


# ------------------------------------------------------------------ the real plant and magnetometer

def test_devices_drive_the_real_plant_and_the_magnetometer_hears_the_rods():
    from bench.run.build import build_actuators, build_plant, build_sensors, spacecraft_of
    from bench.scenario import load_scenario
    scn = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    spec = spacecraft_of(scn)
    plant = build_plant(scn, spec)
    sensors = build_sensors(scn, spec)
    suite = build_actuators(spec, plant, sensors, CODEC)
    suite.apply([torque_cmd([3e-4, -2e-4, 1e-4], mask=0b011), thrust_cmd(1e-4), mtq_cmd([0.1, -0.05, 0.2])],
                plant.t_us)
    np.testing.assert_allclose(plant.wheel_cmd.value, [3e-4, -2e-4, 0.0], rtol=0, atol=5e-8)
    assert list(plant.wheel_cmd.mode) == [0, 0, 0]
    assert bool(plant.thrusters.on[0]) and plant.thrusters.command_N[0] == pytest.approx(1e-4, abs=5e-10)
    np.testing.assert_allclose(plant.dipole_cmd, [0.1, -0.05, 0.2], rtol=0, atol=5e-6)
    np.testing.assert_array_equal(sensors["mag"].dipole_body_Am2, plant.dipole_cmd)
