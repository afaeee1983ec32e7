"""Sample timing, latency, counters, dropouts, outages and injected faults.

References: the CAN table's trailer definitions (epoch_mod = (k − L) mod 256 for a
sample sent at tick k with latency L; seq a per-message 4-bit rolling counter shared by
the frames of one sample); analytic expectations for noise-off sensors; the binomial
distribution for the dropout count; the fault definitions of the sensors issue.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sensors import build_sensor
from sensors.synthetic import synthetic_truth

TICK_US = 100_000


def field_at(tick):
    """A magnetic field that changes every tick, so a latency of L ticks is visible."""
    return np.array([1000.0 + 40.0 * tick, -2000.0 - 8.0 * tick, 30000.0 + 4.0 * (tick % 7)])


def test_latency_sample_equals_truth_of_k_minus_l():
    """Noise-off magnetometer, latency 3 ticks: the sample sent at tick k carries
    epoch_mod = (k − 3) mod 256 and the truth field of tick k − 3 to the 4 nT LSB (exact
    here: the field is a multiple of 4 nT); nothing is sent before 3 ticks of history."""
    mag = build_sensor({"type": "mag", "name": "mag", "params": "seed001_ideal", "latency_ticks": 3},
                       0, TICK_US)
    sent = {}
    for k in range(300):
        frames = mag.step(synthetic_truth(k, TICK_US, b_body_nT=field_at(k)))
        if frames:
            sent[k] = frames[0][1]
    assert min(sent) == 3 and len(sent) == 297
    for k, m in sent.items():
        assert m["epoch_mod"] == (k - 3) % 256
        np.testing.assert_array_equal(np.array([m["bx"], m["by"], m["bz"]]) * 4.0, field_at(k - 3))


def test_rate_phase_and_shared_seq_counter():
    """IMU at 2 Hz on a 10 Hz tick with phase 3: samples at ticks 3, 8, 13, ...; GYRO and
    ACCEL of one sample carry the same seq, which counts 0..15 and wraps."""
    imu = build_sensor({"type": "imu", "name": "imu", "params": "seed001_ideal", "rate_hz": 2.0, "phase": 3},
                       0, TICK_US)
    ticks, seqs = [], []
    for k in range(200):
        frames = imu.step(synthetic_truth(k, TICK_US))
        if frames:
            assert [m for m, _ in frames] == ["GYRO", "ACCEL"]
            assert frames[0][1]["seq"] == frames[1][1]["seq"]
            ticks.append(k)
            seqs.append(frames[0][1]["seq"])
    assert ticks == list(range(3, 200, 5))
    assert seqs == [i % 16 for i in range(len(ticks))]


def test_rate_must_be_whole_ticks():
    """3 Hz is not a whole number of 0.1 s ticks: refused (the table's rates are whole ticks)."""
    with pytest.raises(ValueError):
        build_sensor({"type": "mag", "name": "mag", "rate_hz": 3.0}, 0, TICK_US)


def test_dropout_fraction_and_visible_seq_gaps():
    """dropout_frac 0.3 over 4000 samples: the number lost is Binomial(4000, 0.3), mean
    1200, σ = 29; accept ±4σ. Lost samples still advance seq, so the receiver sees the
    gaps: the seq step between consecutive received samples equals 1 + samples lost."""
    mag = build_sensor({"type": "mag", "name": "mag", "params": "seed001_ideal",
                        "overrides": {"dropout_frac": 0.3}}, 5, TICK_US)
    received = []
    for k in range(4000):
        frames = mag.step(synthetic_truth(k, TICK_US))
        if frames:
            received.append((k, frames[0][1]["seq"]))
    lost = 4000 - len(received)
    assert abs(lost - 1200) < 4 * math.sqrt(4000 * 0.3 * 0.7)
    for (k0, s0), (k1, s1) in zip(received, received[1:]):
        assert (s1 - s0) % 16 == (k1 - k0) % 16


def test_gps_outage_window_and_time_to_first_fix():
    """GPS with ttff 5 s and an outage [20 s, 30 s): no fix (fix 0, valid 0, zero position)
    before 5 s and inside the window, 3D fix (fix 2, valid 1) elsewhere; GPS_TIME still
    carries the time of week (the receiver clock runs)."""
    gps = build_sensor({"type": "gps", "name": "gps", "params": "ideal",
                        "overrides": {"ttff_s": 5.0, "outages_s": [[20.0, 30.0]]}}, 0, 1_000_000)
    for k in range(40):
        frames = dict(gps.step(synthetic_truth(k, 1_000_000)))
        has_fix = 5 <= k < 20 or k >= 30
        assert frames["GPS_TIME"]["fix"] == (2 if has_fix else 0)
        assert frames["GPS_TIME"]["valid"] == int(has_fix)
        assert (frames["GPS_POS_XY"]["x"] != 0) == has_fix
        assert frames["GPS_TIME"]["tow_ms"] > 0


def _mag_series(mag, ticks):
    out = []
    for k in ticks:
        frames = mag.step(synthetic_truth(k, TICK_US))
        out.append(frames[0][1] if frames else None)
    return out


def test_faults_stuck_bias_step_noise_scale_dead_and_clear():
    """seed001_noisy magnetometer (σ 1667 nT), same seed twice, one with faults:
    stuck -> data equal to the last sample before the fault while seq/epoch_mod advance;
    bias_step [+10 000, 0, −4 000] nT -> exactly +2500 / −1000 counts versus the unfaulted
    twin (same noise draws); noise_scale k = 3 -> (faulted − truth) = 3 × (twin − truth)
    to one LSB; dead -> no frames; report=True sets the fault bit; after clear_fault the
    outputs are identical to the twin (faults never shift the random stream)."""
    entry = {"type": "mag", "name": "mag", "params": "seed001_noisy"}
    twin, faulty = build_sensor(entry, 9, TICK_US), build_sensor(entry, 9, TICK_US)
    truth_counts = synthetic_truth(0).b_body_nT / 4.0

    ref = _mag_series(twin, range(0, 50))
    assert _mag_series(faulty, range(0, 10)) == ref[:10]

    faulty.set_fault("stuck")
    stuck = _mag_series(faulty, range(10, 20))
    for m in stuck:
        assert (m["bx"], m["by"], m["bz"]) == (ref[9]["bx"], ref[9]["by"], ref[9]["bz"])
    assert [m["seq"] for m in stuck] == [k % 16 for k in range(10, 20)]
    assert [m["epoch_mod"] for m in stuck] == list(range(10, 20))

    faulty.set_fault("bias_step", bias=[10_000.0, 0.0, -4_000.0], report=True)
    for m, r in zip(_mag_series(faulty, range(20, 30)), ref[20:30]):
        assert (m["bx"] - r["bx"], m["by"] - r["by"], m["bz"] - r["bz"]) == (2500, 0, -1000)
        assert m["fault"] == 1 and r["fault"] == 0

    faulty.set_fault("noise_scale", k=3.0)
    for m, r in zip(_mag_series(faulty, range(30, 40)), ref[30:40]):
        got = np.array([m["bx"], m["by"], m["bz"]]) - truth_counts
        expected = 3.0 * (np.array([r["bx"], r["by"], r["bz"]]) - truth_counts)
        assert np.all(np.abs(got - expected) <= 2.0)  # two roundings of 0.5 LSB, the twin's ×3

    faulty.set_fault("dead")
    assert _mag_series(faulty, range(40, 45)) == [None] * 5

    faulty.clear_fault()
    assert _mag_series(faulty, range(45, 50)) == ref[45:50]


def test_unknown_fault_kind_refused():
    """Only the four fault kinds of the sensors issue are accepted."""
    mag = build_sensor({"type": "mag", "name": "mag"}, 0, TICK_US)
    with pytest.raises(ValueError):
        mag.set_fault("explode")


def test_gyro_bias_step_on_named_channel_set():
    """IMU bias_step on the accelerometer (channels="accel"): +1e-4 m/s² = +1000 counts on
    ax of a noise-free IMU, gyro unchanged."""
    entry = {"type": "imu", "name": "imu", "params": "seed001_ideal"}
    imu = build_sensor(entry, 0, TICK_US)
    base = synthetic_truth(0)
    before = dict(imu.step(base))
    imu.set_fault("bias_step", channels="accel", bias=[1e-4, 0.0, 0.0])
    after = dict(imu.step(dataclasses.replace(base, tick=1, t_us=TICK_US)))
    assert after["ACCEL"]["ax"] - before["ACCEL"]["ax"] == 1000
    assert (after["GYRO"]["wx"], after["GYRO"]["wy"]) == (before["GYRO"]["wx"], before["GYRO"]["wy"])


def test_imu_at_100_hz_on_a_10_ms_tick():
    """IMU up to 100 Hz: on a 10 ms plant tick it samples every tick, epoch_mod = tick."""
    imu = build_sensor({"type": "imu", "name": "imu", "params": "seed001_ideal", "rate_hz": 100.0}, 0, 10_000)
    got = [dict(imu.step(synthetic_truth(k, 10_000)))["GYRO"]["epoch_mod"] for k in range(300)]
    assert got == [k % 256 for k in range(300)]
