"""Bus faults of a fault plan (bench.run.faults.FaultLayer) on the frames that cross the bus.

The frames are the quick-start sensor suite's on synthetic truth (sensors.synthetic),
the commands a flight software would send; the expected values: the binomial
distribution for the random losses and hits (bounds at 4.5 σ), the Hamming distance of
a flipped payload (the number of bits asked for), the schedule for delays (whole
ticks, rounded up) and CAN arbitration for a babbling node (a lower id wins, so every
frame of a higher id in the same direction is lost).
"""

from __future__ import annotations

import pytest

from bench.run.faults import FaultLayer
from bench.scenario.faults import FaultEntry
from protocols.can_codec import CanCodec
from sensors import default_suite
from sensors.synthetic import synthetic_truth

TICK_US = 100_000
CODEC = CanCodec()


def _layer(*entries, seed=3, actuators=None):
    plan = [FaultEntry.model_validate(e) for e in entries]
    return FaultLayer(plan, suite=None, actuators=actuators, run_seed=seed, tick_us=TICK_US)


def _frames(n_ticks: int, seed: int = 1) -> list[list]:
    suite = default_suite(seed)
    return [suite.step(synthetic_truth(k)) for k in range(n_ticks)]


def _through(layer, ticks_frames, direction="to_fsw"):
    out = []
    for k, frames in enumerate(ticks_frames):
        layer.at_tick(k, k * TICK_US)
        cross = layer.to_fsw if direction == "to_fsw" else layer.to_devices
        out.append(cross(k, list(frames)))
    return out


def test_loss_at_half_rate_within_binomial_bound():
    """loss 0.5 on MAG over 500 ticks: MAG frames kept ~ Binomial(500, 0.5), 250 ± 51
    (4.5 σ); no other message touched; the summary counts the lost ones."""
    ticks = _frames(500)
    layer = _layer({"unit": "bus", "type": "loss", "start_s": 0.0, "parameters": {"rate": 0.5, "messages": ["MAG"]}})
    out = _through(layer, ticks)
    kept = sum(name == "MAG" for frames in out for name, _ in frames)
    assert abs(kept - 250) <= 51
    others_in = [f for frames in ticks for f in frames if f[0] != "MAG"]
    others_out = [f for frames in out for f in frames if f[0] != "MAG"]
    assert others_in == others_out
    assert layer.summary()["bus_frames"]["lost"] == 500 - kept


def test_loss_is_deterministic_per_seed():
    """The same run seed gives the same losses, another seed other ones."""
    ticks = _frames(100)
    entry = {"unit": "bus", "type": "loss", "start_s": 0.0, "parameters": {"rate": 0.3}}
    a, b, c = (_through(_layer(entry, seed=s), ticks) for s in (3, 3, 4))
    assert a == b and a != c


def test_bit_flip_changes_exactly_the_bits_asked_for():
    """bit_flip, 2 distinct bits, every GYRO frame: each frame that decodes again differs
    from the original payload in 2 bits, or 1 where a flip hit GYRO's one spare bit
    (63 of 64 bits carry signals: 2 × 1/64 of the frames, ~3 %, bounded here at 10 %);
    where a flip leaves the DBC's limits the frame is lost and counted."""
    ticks = _frames(200)
    layer = _layer({"unit": "bus", "type": "bit_flip", "start_s": 0.0,
                    "parameters": {"bits": 2, "messages": ["GYRO"]}})
    out = _through(layer, ticks)
    n_in = n_out = one_bit = 0
    for before, after in zip(ticks, out):
        gin = [raw for name, raw in before if name == "GYRO"]
        gout = [raw for name, raw in after if name == "GYRO"]
        n_in += len(gin)
        n_out += len(gout)
        if len(gin) == len(gout):
            for a, b in zip(gin, gout):
                pa, pb = CODEC.encode_payload("GYRO", a), CODEC.encode_payload("GYRO", b)
                d = sum(bin(x ^ y).count("1") for x, y in zip(pa, pb))
                assert d in (1, 2)
                one_bit += d == 1
    assert one_bit <= 0.1 * n_out
    counts = layer.summary()["bus_frames"]
    assert counts["flipped"] == n_out and counts.get("undecodable", 0) == n_in - n_out and n_in == 200


def test_delay_and_jitter_in_whole_ticks():
    """delay 0.25 s: every MAG frame leaves 3 ticks later (0.25 s rounded up to 0.1 s
    ticks); with jitter 0.2 s each leaves 3 to 5 ticks later, in order of its due tick."""
    ticks = _frames(60)
    layer = _layer({"unit": "bus", "type": "delay", "start_s": 0.0,
                    "parameters": {"delay_s": 0.25, "messages": ["MAG"]}})
    out = _through(layer, ticks)
    mag_in = [[raw for n, raw in f if n == "MAG"] for f in ticks]
    mag_out = [[raw for n, raw in f if n == "MAG"] for f in out]
    assert mag_out[:3] == [[], [], []]
    assert mag_out[3:] == mag_in[:-3]
    layer = _layer({"unit": "bus", "type": "delay", "start_s": 0.0,
                    "parameters": {"delay_s": 0.25, "jitter_s": 0.2, "messages": ["MAG"]}})
    out = _through(layer, ticks)
    sent_at = {raw["epoch_mod"]: k for k, f in enumerate(out) for n, raw in f if n == "MAG"}
    lags = [sent_at[e] - e for e in sent_at]
    assert set(lags) <= {3, 4, 5} and len(set(lags)) > 1


def test_babbling_node_floods_and_starves_lower_priority():
    """A babbling node on MAG: 10 MAG frames of random content each tick (in the DBC
    limits), and every frame of a higher id lost in arbitration; lower ids pass."""
    ticks = _frames(20)
    layer = _layer({"unit": "bus", "type": "babbling", "start_s": 0.0, "parameters": {"message": "MAG"}})
    out = _through(layer, ticks)
    mag_id = CODEC.ids["MAG"]
    for before, after in zip(ticks, out):
        assert sum(n == "MAG" for n, _ in after) == sum(n == "MAG" for n, _ in before) + 10
        assert all(CODEC.ids[n] <= mag_id for n, _ in after)
        assert [f for f in before if CODEC.ids[f[0]] < mag_id] == [f for f in after if CODEC.ids[f[0]] < mag_id]
        for n, raw in after:
            CODEC.encode_payload(n, raw)   # in range: raises otherwise


def test_bus_off_of_a_sensor_node_and_of_an_actuator():
    """bus_off of the IMU: no GYRO or ACCEL frame reaches the flight software; bus_off
    of the wheel drive: no wheel command reaches it, the thruster's still does."""
    ticks = _frames(20)
    layer = _layer({"unit": "bus", "type": "bus_off", "start_s": 0.5, "parameters": {"node": "imu"}})
    out = _through(layer, ticks)
    assert any(n == "GYRO" for n, _ in out[4])
    assert all(n not in ("GYRO", "ACCEL") for f in out[5:] for n, _ in f)

    class Drive:
        messages = ("WHEEL_TORQUE_CMD_0", "WHEEL_TORQUE_CMD_1", "WHEEL_SPEED_CMD_0", "WHEEL_SPEED_CMD_1")

    layer = _layer({"unit": "bus", "type": "bus_off", "start_s": 0.0, "parameters": {"node": "wheel_drive"}},
                   actuators={"wheel_drive": Drive()})
    cmds = [("WHEEL_TORQUE_CMD_0", {"torque_0": 5, "torque_1": 0, "torque_2": 0, "tick_mod": 0, "enable_mask": 7}),
            ("THRUST_CMD", {"thrust": 100000, "thruster_id": 0, "on": 1, "tick_mod": 0})]
    out = _through(layer, [cmds] * 3, direction="to_devices")
    assert all([n for n, _ in f] == ["THRUST_CMD"] for f in out)


def test_fault_window_and_records():
    """A fault armed at start_s and disarmed at end_s on tick boundaries (rounded up to
    the next tick): one record with the times, its parameters filled and its count."""
    ticks = _frames(40)
    layer = _layer({"unit": "bus", "type": "loss", "start_s": 0.95, "end_s": 2.0,
                    "parameters": {"rate": 1.0, "messages": ["MAG"]}})
    out = _through(layer, ticks)
    has_mag = [any(n == "MAG" for n, _ in f) for f in out]
    assert has_mag[:10] == [True] * 10 and has_mag[10:20] == [False] * 10 and has_mag[20:] == [True] * 20
    (row,) = layer.records()
    assert (row["t_start_s"], row["t_end_s"], row["affected"]) == (pytest.approx(1.0), pytest.approx(2.0), 10)
    assert '"direction": "both"' in row["parameters"]


def test_bit_flip_in_a_command_reaches_the_device_changed():
    """bit_flip on the command frames (direction to_devices): a wheel-torque command the
    devices hear differs from the one sent in at most the one bit flipped (none when it
    hit a spare bit), or is lost where the flip leaves the DBC's limits; sensor frames
    are untouched."""
    cmd = ("WHEEL_TORQUE_CMD_0", {"torque_0": 5000, "torque_1": -3000, "torque_2": 0, "tick_mod": 0,
                                  "enable_mask": 7})
    layer = _layer({"unit": "bus", "type": "bit_flip", "start_s": 0.0, "parameters": {"direction": "to_devices"}})
    out = _through(layer, [[cmd]] * 100, direction="to_devices")
    sent = CODEC.encode_payload(*cmd)
    changed = 0
    for frames in out:
        for name, raw in frames:
            d = sum(bin(x ^ y).count("1") for x, y in zip(sent, CODEC.encode_payload(name, raw)))
            assert d <= 1
            changed += d
    assert changed >= 80   # 100 flips, a few in spare bits or refused by the limits
    fresh = _layer({"unit": "bus", "type": "bit_flip", "start_s": 0.0, "parameters": {"direction": "to_devices"}})
    assert _through(fresh, _frames(5)) == _frames(5)
