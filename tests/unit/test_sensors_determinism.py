"""Random streams: same seed -> identical counts, different seed -> different noise,
adding or removing a sensor leaves the others' outputs unchanged.

Reference: DESIGN.md "Randomness" (one seed per run, independent streams per device,
numpy.random.SeedSequence) and the sensors issue (streams keyed by the sensor's name
through a stable hash, CRC-32, so independent of the set of sensors and of the process).
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from sensors import SensorSuite, default_suite, default_suite_config, sensor_rng, stable_hash
from sensors.synthetic import synthetic_truth

TICK_US = 100_000


def run_suite(suite, n_ticks=60):
    return [suite.step(synthetic_truth(k, TICK_US)) for k in range(n_ticks)]


def frames_of(run, msg_prefixes):
    return [[f for f in tick if f[0].startswith(msg_prefixes)] for tick in run]


def test_same_seed_identical_different_seed_different():
    """Two default suites with seed 1234 give identical frames over 60 ticks (six seconds,
    every device sampled); seed 1235 changes the noisy devices' counts."""
    a = run_suite(default_suite(1234, TICK_US))
    b = run_suite(default_suite(1234, TICK_US))
    c = run_suite(default_suite(1235, TICK_US))
    assert a == b
    for prefix in ("MAG", "GPS_POS", "GYRO", "FSS", "CSS"):
        assert frames_of(a, prefix) != frames_of(c, prefix), prefix


def test_adding_and_removing_sensors_leaves_others_unchanged():
    """The default suite with a second magnetometer inserted first and the GPS removed:
    every remaining device's frames are identical to the plain default suite's."""
    config = default_suite_config()
    plain = run_suite(SensorSuite(config, 77, TICK_US))
    extra = [{"type": "mag", "name": "mag_boom", "params": "rm3100_class"}]
    changed = run_suite(SensorSuite(extra + [e for e in config if e["type"] != "gps"], 77, TICK_US))
    for prefix in ("MAG", "CSS", "FSS", "GYRO", "ACCEL", "TACH"):
        # the extra magnetometer's MAG frames come first in each tick; keep the original one's
        got = [[f for f in tick if f[0].startswith(prefix)][-1:] for tick in changed]
        want = [[f for f in tick if f[0].startswith(prefix)][-1:] for tick in plain]
        assert got == want, prefix


def test_output_order_is_configuration_order():
    """At a tick where all devices sample (tick 0), the frames come device by device in
    configuration order, GPS_TIME opening the GPS group, GYRO before ACCEL."""
    frames = default_suite(0, TICK_US).step(synthetic_truth(0, TICK_US))
    assert [m for m, _ in frames] == ["GPS_TIME", "GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ", "MAG", "CSS_A",
                                      "CSS_B", "FSS", "GYRO", "ACCEL", "TACH_0"]


def test_stream_is_a_function_of_seed_and_names_only():
    """sensor_rng(seed, name, purpose) equals a Generator on
    SeedSequence(seed, spawn_key=(crc32(name), crc32(purpose))) built independently."""
    assert stable_hash("mag") == zlib.crc32(b"mag")
    ss = np.random.SeedSequence(42, spawn_key=(zlib.crc32(b"mag"), zlib.crc32(b"noise")))
    np.testing.assert_array_equal(sensor_rng(42, "mag", "noise").standard_normal(5),
                                  np.random.Generator(np.random.PCG64(ss)).standard_normal(5))


def test_config_validation_and_enabled_flag():
    """A misspelt parameter or config key is refused (it would otherwise silently do
    nothing); ``enabled: False`` leaves the device out, as the scenario's
    ``[sensors.<name>] enabled = false`` means; devices are reachable by name."""
    with pytest.raises(ValueError):
        SensorSuite([{"type": "mag", "name": "mag", "overrides": {"noise_nt": 5.0}}], 0, TICK_US)
    with pytest.raises(ValueError):
        SensorSuite([{"type": "mag", "name": "mag", "rate": 10.0}], 0, TICK_US)
    with pytest.raises(ValueError):
        SensorSuite([{"type": "mag", "name": "a"}, {"type": "imu", "name": "a"}], 0, TICK_US)
    config = default_suite_config()
    config[3]["enabled"] = False
    suite = SensorSuite(config, 0, TICK_US)
    assert [s.name for s in suite.sensors] == ["gps", "mag", "css", "imu", "tach"]
    assert suite["mag"].spec.errors.noise_sigma.tolist() == [1667.0] * 3
