"""Sensor faults of a fault plan, on every device: what reaches the wire while each is armed.

References: the fault definitions of docs/scenarios.md ([[faults]]) and sensors.faults
(PX4's FAILURE_TYPE: off, stuck, garbage, wrong, slow, delayed, intermittent; Basilisk's
per-axis stuck / spiking magnetometer and stuck-at-max / stuck-at-random coarse sun
sensor); the unfaulted twin (same device, same seed) as the expected value, since a
fault never draws from the device's own streams; the binomial distribution for the
random faults (bounds at 4.5 σ, a false alarm about once in 150 000 runs).
"""

from __future__ import annotations

import pytest

from sensors import build_sensor
from sensors.faults import DATA_CHANNELS, SENSOR_FAULTS, signal_limits
from sensors.synthetic import synthetic_truth

TICK_US = 100_000
DEVICES = tuple(DATA_CHANNELS)
ARM, DISARM, END = 10, 50, 60


def _pair(device: str, seed: int = 5):
    entry = {"type": device, "name": device, "rate_hz": 10.0}
    return build_sensor(entry, seed, TICK_US), build_sensor(entry, seed, TICK_US)


def _series(sensor, ticks) -> list[dict]:
    """Per tick: {message: signals} (empty dict when the device sent nothing)."""
    return [{m: dict(s) for m, s in sensor.step(synthetic_truth(k))} for k in ticks]


def _run(device: str, kind: str, params: dict | None = None, seed: int = 5):
    """(twin series, faulty series) over END ticks, the fault armed on [ARM, DISARM)."""
    twin, faulty = _pair(device, seed)
    ref = _series(twin, range(END))
    out = _series(faulty, range(ARM))
    faulty.add_fault(0, kind, params or {})
    out += _series(faulty, range(ARM, DISARM))
    faulty.remove_fault(0)
    out += _series(faulty, range(DISARM, END))
    return ref, out


def _data(sample: dict, device: str) -> list[int]:
    return [sample[m][s] for m, s in DATA_CHANNELS[device] if m in sample]


def _present(device: str, sample: dict) -> list[tuple[str, str]]:
    return [(m, s) for m, s in DATA_CHANNELS[device] if m in sample]


@pytest.mark.parametrize("device", DEVICES)
def test_off_sends_nothing_and_leaves_the_stream_alone(device):
    """off: no frame while armed; before and after, exactly the twin's frames."""
    ref, out = _run(device, "off")
    assert all(s == {} for s in out[ARM:DISARM])
    assert out[:ARM] == ref[:ARM] and out[DISARM:] == ref[DISARM:]


@pytest.mark.parametrize("device", DEVICES)
def test_stuck_freezes_the_data_while_counters_run(device):
    """stuck: every data channel equals the last sample before the fault; seq and
    epoch_mod go on as the twin's."""
    ref, out = _run(device, "stuck")
    frozen = _data(ref[ARM - 1], device)
    for k in range(ARM, DISARM):
        assert _data(out[k], device) == frozen
        for msg, sig in ref[k].items():
            for live in ("seq", "epoch_mod"):
                if live in sig:
                    assert out[k][msg][live] == sig[live]
    assert out[DISARM:] == ref[DISARM:]


def test_stuck_one_axis_of_the_magnetometer():
    """Per-axis stuck (Basilisk): axis 1 frozen, axes 0 and 2 the twin's (noisy, so
    they do change)."""
    ref, out = _run("mag", "stuck", {"axes": [1]})
    for k in range(ARM, DISARM):
        assert out[k]["MAG"]["by"] == ref[ARM - 1]["MAG"]["by"]
        assert (out[k]["MAG"]["bx"], out[k]["MAG"]["bz"]) == (ref[k]["MAG"]["bx"], ref[k]["MAG"]["bz"])
    assert len({ref[k]["MAG"]["bx"] for k in range(ARM, DISARM)}) > 5


@pytest.mark.parametrize("device", DEVICES)
def test_garbage_is_random_in_range(device):
    """garbage: data uniform over each signal's raw range (DBC limits), so nearly never
    the twin's value (at most 1 in 2^12 per value for the narrowest channel); status
    flags untouched."""
    ref, out = _run(device, "garbage")
    same = total = 0
    for k in range(ARM, DISARM):
        for m, s in _present(device, out[k]):
            lo, hi = signal_limits(m, s)
            assert lo <= out[k][m][s] <= hi
            same += out[k][m][s] == ref[k][m][s]
            total += 1
        for m, sig in ref[k].items():
            if "valid" in sig:
                assert out[k][m]["valid"] == sig["valid"]
    assert total > 0 and same <= 3


@pytest.mark.parametrize("device", DEVICES)
def test_wrong_scales_the_reading(device):
    """wrong, scale 1.5: each data count is the twin's × 1.5, rounded half to even and
    clamped to the signal's range."""
    ref, out = _run(device, "wrong", {"scale": 1.5})
    for k in range(ARM, DISARM):
        for m, s in _present(device, ref[k]):
            lo, hi = signal_limits(m, s)
            assert out[k][m][s] == min(max(round(ref[k][m][s] * 1.5), lo), hi)


@pytest.mark.parametrize("device", DEVICES)
def test_wrong_sign_flips_one_axis(device):
    """wrong_sign on channel 0: that count negated, the others the twin's."""
    ref, out = _run(device, "wrong_sign", {"axes": [0]})
    m0, s0 = DATA_CHANNELS[device][0]
    for k in range(ARM, DISARM):
        lo, hi = signal_limits(m0, s0)
        assert out[k][m0][s0] == min(max(-ref[k][m0][s0], lo), hi)
        for m, s in _present(device, ref[k])[1:]:
            assert out[k][m][s] == ref[k][m][s]


@pytest.mark.parametrize("device", DEVICES)
def test_slow_sends_one_sample_in_factor(device):
    """slow, factor 4: 10 of the 40 samples in the window, the 1st, 5th, ... as the twin's."""
    ref, out = _run(device, "slow", {"factor": 4})
    sent = [k for k in range(ARM, DISARM) if out[k]]
    assert sent == list(range(ARM, DISARM, 4))
    assert all(out[k] == ref[k] for k in sent)


@pytest.mark.parametrize("device", DEVICES)
def test_delayed_samples_leave_later_with_their_old_epoch(device):
    """delayed 0.25 s on 0.1 s ticks: whole ticks rounded up, 3; the frames sent at tick
    k are the twin's of tick k − 3, their epoch_mod included (the staleness is visible)."""
    ref, out = _run(device, "delayed", {"delay_s": 0.25})
    assert all(out[k] == {} for k in range(ARM, ARM + 3))
    for k in range(ARM + 3, DISARM):
        assert out[k] == ref[k - 3]


@pytest.mark.parametrize("device", ("mag", "imu"))
def test_intermittent_loses_samples_at_its_rate(device):
    """intermittent, p = 0.5, 400 samples: kept ~ Binomial(400, 0.5), 200 ± 45 (4.5 σ);
    the samples kept are the twin's."""
    twin, faulty = _pair(device)
    faulty.add_fault(3, "intermittent", {"probability": 0.5})
    ref, out = _series(twin, range(400)), _series(faulty, range(400))
    kept = [k for k in range(400) if out[k]]
    assert abs(len(kept) - 200) <= 45
    assert all(out[k] == ref[k] for k in kept)


def test_spiking_magnetometer_axis():
    """spiking on bz, p = 0.2, factor 10, 400 samples: spikes ~ Binomial(400, 0.2),
    80 ± 36 (4.5 σ); a spike is the twin's bz × 10 (clamped), bx and by the twin's."""
    twin, faulty = _pair("mag")
    faulty.add_fault(0, "spiking", {"axes": [2], "probability": 0.2, "factor": 10.0})
    ref, out = _series(twin, range(400)), _series(faulty, range(400))
    lo, hi = signal_limits("MAG", "bz")
    spikes = 0
    for r, o in zip(ref, out):
        assert (o["MAG"]["bx"], o["MAG"]["by"]) == (r["MAG"]["bx"], r["MAG"]["by"])
        if o["MAG"]["bz"] != r["MAG"]["bz"]:
            assert o["MAG"]["bz"] == min(max(round(r["MAG"]["bz"] * 10.0), lo), hi)
            spikes += 1
    assert abs(spikes - 80) <= 36


@pytest.mark.parametrize("device", DEVICES)
def test_stuck_max_and_stuck_random(device):
    """stuck_max: every data channel at its raw maximum (a coarse sun sensor reads
    4095); stuck_random: one value per channel drawn at the fault's start, in range,
    held for the window, the same for the same seed and fault index."""
    _, out = _run(device, "stuck_max")
    for k in range(ARM, DISARM):
        assert _data(out[k], device) == [signal_limits(m, s)[1] for m, s in _present(device, out[k])]
    _, a = _run(device, "stuck_random")
    _, b = _run(device, "stuck_random")
    held = _data(a[ARM], device)
    assert all(_data(a[k], device) == held for k in range(ARM, DISARM))
    assert a == b
    for (m, s), v in zip(_present(device, a[ARM]), held):
        lo, hi = signal_limits(m, s)
        assert lo <= v <= hi


def test_css_stuck_max_reads_full_adc():
    """Basilisk's CSSFAULT_STUCK_MAX on the six photodiodes: 4095 counts (12-bit ADC)."""
    _, out = _run("css", "stuck_max")
    assert _data(out[ARM], "css") == [4095] * 6


def test_gps_bias_step_and_report_bit():
    """bias_step on the GPS position/velocity channels, +10 m on x: +1000 counts (0.01 m
    LSB) versus the twin; report = true sets the fault bit of GPS_TIME."""
    ref, out = _run("gps", "bias_step", {"bias": [10.0, 0, 0, 0, 0, 0], "report": True})
    for k in range(ARM, DISARM):
        assert out[k]["GPS_POS_XY"]["x"] - ref[k]["GPS_POS_XY"]["x"] == 1000
        assert out[k]["GPS_POS_XY"]["y"] == ref[k]["GPS_POS_XY"]["y"]
        assert out[k]["GPS_TIME"]["fault"] == 1
    assert out[DISARM:] == ref[DISARM:]


def test_faults_add_up_and_are_deterministic():
    """A bias step and an intermittent fault armed together: the samples kept carry the
    bias; the same seed gives the same losses, another seed other ones."""
    def run(seed):
        twin, faulty = _pair("mag", seed)
        faulty.add_fault(0, "bias_step", {"bias": [400.0, 0.0, 0.0]})
        faulty.add_fault(1, "intermittent", {"probability": 0.3})
        return _series(twin, range(200)), _series(faulty, range(200))

    ref, out = run(5)
    kept = [k for k in range(200) if out[k]]
    assert all(out[k]["MAG"]["bx"] - ref[k]["MAG"]["bx"] == 100 for k in kept)
    assert run(5)[1] == out
    assert [bool(s) for s in run(6)[1]] != [bool(s) for s in out]


def test_every_sensor_fault_type_is_covered_here():
    """The catalogue and this file agree: a new type needs its test."""
    tested = {"off", "stuck", "garbage", "wrong", "wrong_sign", "slow", "delayed", "intermittent", "spiking",
              "stuck_max", "stuck_random", "bias_step", "noise_scale"}   # noise_scale: test_sensors_timing
    assert set(SENSOR_FAULTS) == tested


def test_bad_fault_parameters_refused_by_the_device():
    """A bias of the wrong length, unknown channels or parameters are refused by name."""
    mag = build_sensor({"type": "mag", "name": "mag"}, 0, TICK_US)
    with pytest.raises(ValueError, match="3"):
        mag.add_fault(0, "bias_step", {"bias": [1.0, 2.0]})
    with pytest.raises(ValueError, match="channels"):
        mag.add_fault(0, "bias_step", {"bias": 1.0, "channels": "gyro"})
    with pytest.raises(ValueError, match="rate"):
        mag.add_fault(0, "stuck", {"rate": 1.0})
