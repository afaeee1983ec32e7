"""Quantisation to the LSB and saturation at the signal range, exactly as the CAN table says.

References: the team's CAN message table (signal widths and factors: MAG i16 × 4 nT,
GYRO i16 × 1e-5 rad/s, ACCEL i20 × 1e-7 m/s², CSS u12 counts, TACH i16 × 0.05 rad/s,
FSS i16 × 0.005°); round-to-nearest is checked against hand-computed integers
(analytic), saturation against the two's-complement range limits 2^(n−1) − 1 / −2^(n−1).
"""

from __future__ import annotations

import numpy as np
import pytest

from sensors import build_sensor
from sensors.errors import CountField, to_counts
from sensors.synthetic import synthetic_truth

TICK_US = 100_000


def first_sample(entry, **truth_fields):
    sensor = build_sensor(entry, 1, TICK_US)
    return dict(sensor.step(synthetic_truth(0, TICK_US, **truth_fields)))


def test_to_counts_rounds_to_nearest_and_clamps():
    """Hand-computed: 10.9 nT / 4 nT = 2.725 -> 3; −6.1/4 = −1.525 -> −2; 131068 nT = 32767
    LSB exactly (the top of i16); 131072 nT -> clamps to 32767, saturated."""
    f = CountField(lsb=4.0, bits=16, signed=True)
    assert (f.lo, f.hi) == (-32768, 32767)
    assert to_counts(np.array([10.9, -6.1, 131068.0]), f) == ([3, -2, 32767], False)
    assert to_counts(np.array([131072.0, 0.0, -131080.0]), f) == ([32767, 0, -32768], True)
    u12 = CountField(lsb=1.0, bits=12, signed=False)
    assert (u12.lo, u12.hi) == (0, 4095)
    assert to_counts(np.array([4095.4, 4095.6]), u12) == ([4095, 4095], True)


def test_magnetometer_quantisation_and_saturation_flag():
    """Noise-off magnetometer: b = [10.9, −6.1, 150 000] nT -> [3, −2, 32767] with the
    saturated flag set (150 µT exceeds the ±131 µT range); an in-range field clears it."""
    entry = {"type": "mag", "name": "mag", "params": "seed001_ideal"}
    mag = first_sample(entry, b_body_nT=np.array([10.9, -6.1, 150_000.0]))["MAG"]
    assert (mag["bx"], mag["by"], mag["bz"], mag["saturated"], mag["valid"]) == (3, -2, 32767, 1, 1)
    mag = first_sample(entry, b_body_nT=np.array([10.9, -6.1, -131_000.0]))["MAG"]
    assert (mag["bz"], mag["saturated"]) == (-32750, 0)


def test_gyro_and_accel_range_limits():
    """Ideal IMU: rate 0.4 rad/s > 32767·1e-5 = 0.32767 rad/s -> clamps to 32767, saturated;
    −0.1234567 rad/s -> −12346 LSB; specific force 0.06 m/s² > (2^19 − 1)·1e-7 -> 524287 and
    GYRO.saturated set (the IMU's status covers both triads); −1.23456e-5 m/s² -> −123."""
    out = first_sample({"type": "imu", "name": "imu", "params": "seed001_ideal"},
                       w_body_radps=np.array([0.4, -0.1234567, 0.0]),
                       f_ng_body_mps2=np.array([0.06, -1.23456e-5, 0.0]))
    assert (out["GYRO"]["wx"], out["GYRO"]["wy"], out["GYRO"]["wz"]) == (32767, -12346, 0)
    assert out["GYRO"]["saturated"] == 1
    assert (out["ACCEL"]["ax"], out["ACCEL"]["ay"]) == (524287, -123)
    out = first_sample({"type": "imu", "name": "imu", "params": "seed001_ideal"},
                       w_body_radps=np.array([0.3, -0.3, 0.0]), f_ng_body_mps2=np.array([0.05, -0.05, 0.0]))
    assert out["GYRO"]["saturated"] == 0
    assert (out["GYRO"]["wx"], out["ACCEL"]["ay"]) == (30000, -500000)


def test_css_adc_saturates_at_4095():
    """Coarse sun sensors with a full-scale gain of 5000 counts (override) and the Sun
    on +x: css_0 = 5000 clamps to 4095 with the saturated flag; the others read 0."""
    out = first_sample({"type": "css", "name": "css", "params": "ideal", "overrides": {"full_scale_counts": 5000.0}},
                       sun_body_unit=np.array([1.0, 0.0, 0.0]))
    assert out["CSS_A"]["css_0"] == 4095 and out["CSS_A"]["saturated"] == 1 and out["CSS_B"]["saturated"] == 1
    assert [out["CSS_A"]["css_1"], out["CSS_A"]["css_2"], out["CSS_A"]["css_3"],
            out["CSS_B"]["css_4"], out["CSS_B"]["css_5"]] == [0, 0, 0, 0, 0]


@pytest.mark.parametrize("speed, counts", [(100.024, 2000), (-80.026, -1601), (2000.0, 32767), (-2000.0, -32768)])
def test_tachometer_lsb_and_range(speed, counts):
    """TACH: 0.05 rad/s LSB, i16: 100.024/0.05 = 2000.48 -> 2000, −80.026/0.05 = −1600.52
    -> −1601; ±2000 rad/s beyond ±1638.35 rad/s clamps to the i16 limits."""
    out = first_sample({"type": "tach", "name": "tach", "params": "ideal"},
                       wheel_speed_radps=np.array([speed, 0.0, 0.0]))
    assert out["TACH_0"]["w_0"] == counts
