"""Unit tests of the CAN database and codec (protocols/cubesat.dbc, protocols/can_codec.py).

References: the team's CAN message table (ids, bit widths, factors, order of
fields; quoted in docs/interface.md); golden payload bytes computed by hand from
that table, independently of cantools, by placing each raw value (two's
complement for signed fields) LSB-first at its bit offset in a little-endian
64-bit word; the worst-case classic frame length formula 8n + 44 +
floor((34 + 8n - 1)/4) (Tindell & Burns 1994).
"""
import math

import can
import cantools
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from protocols.can_codec import (CanCodec, DBC_PATH, bus_load, classic_frame_bits_worst)
from protocols.traffic import DEFAULT_TRAFFIC, with_rate

CODEC = CanCodec()

# name -> (raw signals, expected payload bytes), expected bytes hand-packed (see module doc).
GOLDEN = {
    "SYNC": ({'t_us': 123456789012, 'tick_mod': 48879}, "14 1a 99 be 1c 00 ef be"),
    "TICK_ACK": ({'t_us': 100000, 'fsw_mode': 3, 'degraded': 1, 'n_cmds': 5}, "a0 86 01 00 00 00 13 05"),
    "TICK_END": ({'tick_mod': 1234, 'n_frames': 12, 't_lo_us': 2309737967}, "d2 04 0c 00 ef cd ab 89"),
    "BENCH_CONFIG": ({'tick_us': 100000, 'epoch_mjd_day': 60676}, "a0 86 01 00 04 ed 00 00"),
    "BENCH_EPOCH": ({'epoch_tod_us': 43200000000, 'run_id': 11259375}, "00 b0 eb 0e 0a ef cd ab"),
    "PLANT_HEARTBEAT": ({'uptime_s': 3600, 'frames_dropped': 2, 'malformed': 1}, "10 0e 00 00 02 00 01 00"),
    "FSW_HEARTBEAT": ({'uptime_s': 86400, 'frames_dropped': 4660, 'malformed': 65535}, "80 51 01 00 34 12 ff ff"),
    "FSW_HEALTH": ({'mode': 5, 'degraded': 1, 'stale_sensor_mask': 69, 'missed_ticks': 70000}, "15 45 00 70 11 01 00 00"),
    "WHEEL_TORQUE_CMD_0": ({'torque_0': -1, 'torque_1': 32767, 'torque_2': -32768, 'tick_mod': 200, 'enable_mask': 5}, "ff ff ff 7f 00 80 c8 05"),
    "WHEEL_TORQUE_CMD_1": ({'torque_3': 1000, 'torque_4': -1000, 'torque_5': 0, 'tick_mod': 7, 'enable_mask': 3}, "e8 03 18 fc 00 00 07 03"),
    "WHEEL_SPEED_CMD_0": ({'speed_0': 2000, 'speed_1': -2000, 'speed_2': 1, 'tick_mod': 255, 'enable_mask': 7}, "d0 07 30 f8 01 00 ff 07"),
    "WHEEL_SPEED_CMD_1": ({'speed_3': -2, 'speed_4': 300, 'speed_5': -300, 'tick_mod': 0, 'enable_mask': 1}, "fe ff 2c 01 d4 fe 00 01"),
    "THRUST_CMD": ({'thrust': 1000000000, 'thruster_id': 9, 'on': 1, 'tick_mod': 42}, "00 ca 9a 3b 19 2a 00 00"),
    "MTQ_CMD": ({'dipole_x': 10000, 'dipole_y': -10000, 'dipole_z': -1, 'tick_mod': 99, 'enable': 1}, "10 27 f0 d8 ff ff 63 01"),
    "GPS_TIME": ({'week': 2345, 'tow_ms': 345600000, 'epoch_mod': 17, 'seq': 15, 'valid': 1, 'fix': 2, 'fault': 0}, "29 09 00 70 99 14 11 5f"),
    "GPS_POS_XY": ({'x': 687812345, 'y': -12345678}, "f9 2e ff 28 b2 9e 43 ff"),
    "GPS_POS_Z_VX": ({'z': -1, 'vx': -7612345}, "ff ff ff ff 47 d8 8b ff"),
    "GPS_VEL_YZ": ({'vy': 1234567, 'vz': -2147483648}, "87 d6 12 00 00 00 00 80"),
    "MAG": ({'bx': 5000, 'by': -5000, 'bz': -32768, 'epoch_mod': 255, 'seq': 9, 'valid': 1, 'saturated': 1, 'fault': 0}, "88 13 78 ec 00 80 ff 39"),
    "CSS_A": ({'css_0': 2748, 'css_1': 291, 'css_2': 4095, 'css_3': 0, 'epoch_mod': 128, 'seq': 3, 'valid': 1, 'eclipse': 0, 'saturated': 1, 'fault': 1}, "bc 3a 12 ff 0f 00 80 d3"),
    "CSS_B": ({'css_4': 2048, 'css_5': 2047, 'epoch_mod': 1, 'seq': 4, 'valid': 0, 'eclipse': 1, 'saturated': 0, 'fault': 0}, "00 f8 7f 01 24 00 00 00"),
    "FSS": ({'alpha': -2000, 'beta': 2000, 'intensity': 255, 'epoch_mod': 64, 'seq': 10, 'valid': 1, 'in_fov': 1, 'eclipse': 0, 'fault': 1}, "30 f8 d0 07 ff 00 40 ba"),
    "GYRO": ({'wx': 1, 'wy': -1, 'wz': 12345, 'epoch_mod': 33, 'seq': 0, 'valid': 1, 'saturated': 0, 'fault': 1}, "01 00 ff ff 39 30 21 90"),
    "ACCEL": ({'ax': -524288, 'ay': 524287, 'az': -1, 'seq': 6}, "00 00 f8 ff 7f ff ff 6f"),
    "TACH_0": ({'w_0': 4000, 'w_1': -4000, 'w_2': 0, 'epoch_mod': 250, 'seq': 14, 'valid': 1, 'fault': 0}, "a0 0f 60 f0 00 00 fa 1e"),
    "TACH_1": ({'w_3': -32768, 'w_4': 32767, 'w_5': 100, 'epoch_mod': 5, 'seq': 1, 'valid': 1, 'fault': 1}, "00 80 ff 7f 64 00 05 91"),
}

# The table: id, sender, factor of the first signal (physical = raw * factor).
TABLE = {
    "SYNC": (0x010, "PLANT", 1e-6), "TICK_ACK": (0x011, "FSW", 1e-6),
    "BENCH_CONFIG": (0x012, "PLANT", 1), "BENCH_EPOCH": (0x013, "PLANT", 1),
    "TICK_END": (0x014, "PLANT", 1),
    "PLANT_HEARTBEAT": (0x018, "PLANT", 1), "FSW_HEARTBEAT": (0x019, "FSW", 1),
    "FSW_HEALTH": (0x01A, "FSW", 1),
    "WHEEL_TORQUE_CMD_0": (0x080, "FSW", 1e-7), "WHEEL_TORQUE_CMD_1": (0x081, "FSW", 1e-7),
    "WHEEL_SPEED_CMD_0": (0x082, "FSW", 0.05), "WHEEL_SPEED_CMD_1": (0x083, "FSW", 0.05),
    "THRUST_CMD": (0x084, "FSW", 1e-9), "MTQ_CMD": (0x085, "FSW", 1e-5),
    "GPS_TIME": (0x100, "PLANT", 1), "GPS_POS_XY": (0x101, "PLANT", 0.01),
    "GPS_POS_Z_VX": (0x102, "PLANT", 0.01), "GPS_VEL_YZ": (0x103, "PLANT", 0.001),
    "MAG": (0x110, "PLANT", 4), "CSS_A": (0x120, "PLANT", 1), "CSS_B": (0x121, "PLANT", 1),
    "FSS": (0x128, "PLANT", 0.005), "GYRO": (0x130, "PLANT", 1e-5), "ACCEL": (0x131, "PLANT", 1e-7),
    "TACH_0": (0x140, "PLANT", 0.05), "TACH_1": (0x141, "PLANT", 0.05),
}


def test_dbc_matches_table():
    """Every message of the table, with its id, sender, 8-byte length, first factor."""
    assert set(CODEC.messages) == set(TABLE)
    for name, (frame_id, sender, factor) in TABLE.items():
        spec = CODEC.messages[name]
        assert spec.frame_id == frame_id
        assert spec.senders == (sender,)
        assert spec.length == 8
        assert spec.signals[0].factor == pytest.approx(factor, rel=1e-12)
        assert spec.comment.startswith("Sender ")


def test_dbc_loads_with_plain_cantools_and_limits_match_bit_widths():
    """A foreign tool loading only the DBC sees min/max equal to the bit-field range times factor."""
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    for m in db.messages:
        assert not m.is_extended_frame
        for s in m.signals:
            assert s.byte_order == "little_endian"
            lo = -(2 ** (s.length - 1)) if s.is_signed else 0
            hi = 2 ** (s.length - 1) - 1 if s.is_signed else 2 ** s.length - 1
            if (m.name, s.name) == ("GPS_TIME", "fix"):
                hi = 2  # 0 none, 1 2D, 2 3D
            assert s.minimum == pytest.approx(lo * s.scale, rel=1e-12, abs=1e-15)
            assert s.maximum == pytest.approx(hi * s.scale, rel=1e-12, abs=1e-15)


def test_selected_physical_ranges_from_table():
    """Ranges quoted in the table: torque +-3.28e-3 N.m, MAG +-131 uT, GYRO +-0.328 rad/s,
    ACCEL +-0.0524 m/s^2, MTQ +-0.327 A.m^2, thrust 0..4.29 N."""
    def rng(msg, sig):
        s = next(x for x in CODEC.messages[msg].signals if x.name == sig)
        return s.raw_min * s.factor, s.raw_max * s.factor
    assert rng("WHEEL_TORQUE_CMD_0", "torque_0")[1] == pytest.approx(3.28e-3, abs=1e-5)
    assert rng("MAG", "bx")[0] == pytest.approx(-131072.0, abs=1e-9)  # nT
    assert rng("GYRO", "wx")[1] == pytest.approx(0.328, abs=5e-4)
    assert rng("ACCEL", "ax")[1] == pytest.approx(0.0524, abs=1e-4)
    assert rng("MTQ_CMD", "dipole_z")[1] == pytest.approx(0.327, abs=1e-3)
    assert rng("THRUST_CMD", "thrust") == pytest.approx((0.0, 4.294967295), abs=1e-12)


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_bytes(name):
    """Encoding pins the wire bytes; decoding them gives back the same raw ints."""
    raw, hexbytes = GOLDEN[name]
    msg = CODEC.encode(name, raw)
    assert msg.arbitration_id == TABLE[name][0]
    assert not msg.is_extended_id
    assert bytes(msg.data) == bytes.fromhex(hexbytes)
    back = CODEC.decode(can.Message(arbitration_id=TABLE[name][0], data=bytes.fromhex(hexbytes),
                                    is_extended_id=False))
    assert back is not None and back.name == name and dict(back.signals) == raw


def _limits_strategy(name):
    sigs = CODEC.messages[name].signals
    return st.fixed_dictionaries({
        s.name: st.one_of(st.sampled_from([s.raw_min, s.raw_max, 0 if s.raw_min <= 0 <= s.raw_max else s.raw_min]),
                          st.integers(s.raw_min, s.raw_max))
        for s in sigs})


@pytest.mark.parametrize("name", sorted(TABLE))
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_round_trip_at_limits(name, data):
    """Random valid raw values (biased to the field limits) survive encode -> decode exactly."""
    raw = data.draw(_limits_strategy(name))
    d = CODEC.decode(CODEC.encode(name, raw))
    assert d is not None and dict(d.signals) == raw


def test_encode_rejects_bad_input():
    """Producer errors raise: missing signal, out-of-range raw, float raw, unknown signal."""
    good = dict(GOLDEN["MAG"][0])
    with pytest.raises(ValueError):
        CODEC.encode("MAG", {k: v for k, v in good.items() if k != "bx"})
    with pytest.raises(ValueError):
        CODEC.encode("MAG", {**good, "bx": 32768})
    with pytest.raises(ValueError):
        CODEC.encode("MAG", {**good, "bx": 1.5})
    with pytest.raises(ValueError):
        CODEC.encode("MAG", {**good, "bogus": 1})
    with pytest.raises(ValueError):
        CODEC.encode("GPS_TIME", {**GOLDEN["GPS_TIME"][0], "fix": 3})
    # spare keys with value 0 are accepted and ignored; numpy ints are integers
    assert bytes(CODEC.encode("MAG", {**good, "spare": 0, "bx": np.int16(5000)}).data) == \
        bytes.fromhex(GOLDEN["MAG"][1])


def test_malformed_frames_are_counted_and_dropped():
    """Wrong length, unknown id, out-of-range value, extended id: None and counted, never raised."""
    codec = CanCodec()
    ok = bytes.fromhex(GOLDEN["GPS_TIME"][1])
    bad = [
        (can.Message(arbitration_id=0x110, data=b"\x00" * 7, is_extended_id=False), "wrong_length"),
        (can.Message(arbitration_id=0x110, data=b"", is_extended_id=False), "wrong_length"),
        (can.Message(arbitration_id=0x7FF, data=b"\x00" * 8, is_extended_id=False), "unknown_id"),
        # GPS_TIME.fix = 3 (bits 61-62 set): outside the DBC range 0..2
        (can.Message(arbitration_id=0x100, data=ok[:7] + bytes([ok[7] | 0x60]), is_extended_id=False), "out_of_range"),
        (can.Message(arbitration_id=0x110, data=b"\x00" * 8, is_extended_id=True), "extended_or_remote"),
    ]
    for msg, _ in bad:
        assert codec.decode(msg) is None
    expected = {}
    for _, reason in bad:
        expected[reason] = expected.get(reason, 0) + 1
    assert {k: v for k, v in codec.stats.items() if k != "decoded"} == expected
    assert codec.decode(object()) is None  # not even a frame
    assert codec.stats["undecodable"] == 1


def test_physical_conversion_deterministic_and_rounding():
    """physical = raw * factor + offset (the DBC rule); from_physical rounds to nearest
    (ties away from zero) and clamps by default, raises with clamp=False."""
    phys = CODEC.to_physical("GYRO", {"wx": 12345, "wy": -1, "wz": 0})
    assert phys["wx"] == 12345 * 1e-5 and phys["wy"] == -1e-5 and phys["wz"] == 0.0
    assert CODEC.to_physical("MAG", {"bx": -32768})["bx"] == -131072.0
    assert CODEC.from_physical("WHEEL_TORQUE_CMD_0", {"torque_0": 1.23456e-3})["torque_0"] == 12346
    assert CODEC.from_physical("WHEEL_TORQUE_CMD_0", {"torque_0": -0.25e-7})["torque_0"] == 0
    assert CODEC.from_physical("FSS", {"alpha": 0.0025})["alpha"] == 1      # tie, away from zero
    assert CODEC.from_physical("FSS", {"alpha": -0.0025})["alpha"] == -1
    assert CODEC.from_physical("WHEEL_TORQUE_CMD_0", {"torque_0": 1.0})["torque_0"] == 32767
    assert CODEC.from_physical("THRUST_CMD", {"thrust": -1.0})["thrust"] == 0
    with pytest.raises(ValueError):
        CODEC.from_physical("WHEEL_TORQUE_CMD_0", {"torque_0": 1.0}, clamp=False)
    with pytest.raises(ValueError):
        CODEC.from_physical("MTQ_CMD", {"dipole_x": math.nan})
    # physical -> raw -> physical is within half a quantum
    for x in np.linspace(-3e-3, 3e-3, 101):
        raw = CODEC.from_physical("WHEEL_TORQUE_CMD_0", {"torque_0": x})
        assert abs(CODEC.to_physical("WHEEL_TORQUE_CMD_0", raw)["torque_0"] - x) <= 0.5e-7 + 1e-18


def test_frame_bits_formula():
    """8n + 44 + floor((34 + 8n - 1)/4) (the team's formula; Tindell & Burns 1994):
    132 bits for 8 bytes, 52 for 0 bytes."""
    assert classic_frame_bits_worst(8) == 132
    assert classic_frame_bits_worst(0) == 52
    assert classic_frame_bits_worst(1) == 8 + 44 + (34 + 8 - 1) // 4 == 62


def test_default_bus_load_below_half_at_1mbps():
    """Default traffic at 1 Mbit/s must stay below 50 %.  Hand sum of DEFAULT_TRAFFIC:
    GPS 4x1 + MAG 10 + CSS 2x10 + FSS 10 + GYRO+ACCEL 2x10 + TACH 2x10 + SYNC 10 + TICK_END 10
    + TICK_ACK 10 + 4 command frames x10 + 3 heartbeat/health x1 + BENCH_CONFIG/EPOCH 2x0.1
    = 157.2 frames/s, x 132 bits = 2.075 % (4.451 % with the IMU pair at 100 Hz)."""
    fps = sum(DEFAULT_TRAFFIC.values())
    load = bus_load(DEFAULT_TRAFFIC)
    assert load == pytest.approx(fps * 132 / 1e6, rel=1e-12)
    assert load < 0.5
    assert load == pytest.approx(0.0207504, rel=1e-6)
    imu100 = bus_load(with_rate(DEFAULT_TRAFFIC, ["GYRO", "ACCEL"], 100.0))
    assert imu100 == pytest.approx(load + 2 * 90 * 132 / 1e6, rel=1e-12)
    assert imu100 == pytest.approx(0.0445104, rel=1e-6)
    assert imu100 < 0.5
