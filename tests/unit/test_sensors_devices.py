"""Each device with its noise off reproduces the truth in its own frame to its LSB.

References: rotations by scipy.spatial.transform.Rotation (independent library, scalar-
last quaternions converted); the CAN table definitions (FSS alpha = atan2(s_x, s_z),
beta = atan2(s_y, s_z), 0.005°; CSS cosine law; GPS factors); the published GPS-time
check value 2017-01-01 00:00:00 UTC = GPS week 1930, TOW 18 s (IERS Bulletin C 52,
GPS − UTC = 18 s); the cosine-law quantisation bound (analytic): with one diode of each
opposite pair dark, each axis of (css_+ − css_−) is off by at most 0.5 count, so the
direction error is at most asin(0.5·√3 / G_eff).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from plant.constants import R_EQ_WGS84_M
from sensors import build_sensor
from sensors.synthetic import synthetic_truth

TICK_US = 100_000


def wxyz(rot: Rotation) -> list[float]:
    x, y, z, w = rot.as_quat()
    return [w, x, y, z]


def sample(sensor, tick=0, **truth_fields):
    """One sample (tick must be a sampling tick of the sensor)."""
    return dict(sensor.step(synthetic_truth(tick, TICK_US, **truth_fields)))


def unit_vectors(rng, n):
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_magnetometer_noise_off_reproduces_field_in_sensor_frame():
    """seed001_ideal with a random mount: for 200 random fields of up to 60 µT, the counts
    × 4 nT equal R_sensor_body·b within half an LSB (2 nT)."""
    rng = np.random.default_rng(3)
    mount = Rotation.from_rotvec([0.3, -1.1, 0.7])
    mag = build_sensor({"type": "mag", "name": "mag", "params": "seed001_ideal", "mount": wxyz(mount)},
                       0, TICK_US)
    for k in range(200):
        b = rng.uniform(-60_000.0, 60_000.0, 3)
        m = sample(mag, k, b_body_nT=b)["MAG"]
        got = np.array([m["bx"], m["by"], m["bz"]]) * 4.0
        assert np.all(np.abs(got - mount.apply(b)) <= 2.0 + 1e-9)
        assert m["valid"] == 1 and m["saturated"] == 0


def test_magnetometer_dipole_and_wheel_disturbance():
    """Disturbance fields (body frame, linear): D·m with D = diag(200, 300, 400) nT/(A·m²),
    m = [0.1, −0.2, 0.05] A·m² gives [20, −60, 20] nT; W = 1e5 nT/(N·m) on x for wheel 0,
    torque 1e-3 N·m gives +100 nT. Noise-off, identity mount: counts = (b + dB)/4."""
    mag = build_sensor({"type": "mag", "name": "mag", "params": "seed001_ideal", "overrides": {
        "dipole_nT_per_Am2": np.diag([200.0, 300.0, 400.0]).tolist(),
        "wheel_nT_per_Nm": [[1e5, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}}, 0, TICK_US)
    mag.set_dipole_Am2([0.1, -0.2, 0.05])
    b = np.array([20_000.0, -8_000.0, 4_000.0])
    m = sample(mag, 0, b_body_nT=b, wheel_torque_Nm=np.array([1e-3, 5e-4, 0.0]))["MAG"]
    assert (m["bx"], m["by"], m["bz"]) == ((20_000 + 20 + 100) // 4, (-8_000 - 60) // 4, (4_000 + 20) // 4)


def test_gyro_and_accel_noise_off_in_sensor_frame():
    """seed001_ideal IMU mounted rotated: counts·LSB equal R·w and R·f within half an LSB."""
    mount = Rotation.from_euler("xyz", [10.0, -35.0, 120.0], degrees=True)
    imu = build_sensor({"type": "imu", "name": "imu", "params": "seed001_ideal", "mount": wxyz(mount)}, 0, TICK_US)
    w = np.array([0.05, -0.12, 0.2])
    f = np.array([-3.2e-5, 1.1e-5, 4.0e-3])
    out = sample(imu, 0, w_body_radps=w, f_ng_body_mps2=f)
    got_w = np.array([out["GYRO"]["wx"], out["GYRO"]["wy"], out["GYRO"]["wz"]]) * 1e-5
    got_f = np.array([out["ACCEL"]["ax"], out["ACCEL"]["ay"], out["ACCEL"]["az"]]) * 1e-7
    assert np.all(np.abs(got_w - mount.apply(w)) <= 0.5e-5 + 1e-12)
    assert np.all(np.abs(got_f - mount.apply(f)) <= 0.5e-7 + 1e-14)


@pytest.mark.parametrize("sun_fraction", [1.0, 0.4])
def test_css_recovers_sun_direction_to_quantisation(sun_fraction):
    """Six ideal cosine diodes on ±x, ±y, ±z: ŝ ≈ normalise(css_0 − css_1, css_2 − css_3,
    css_4 − css_5) for 300 random Sun directions, within asin(0.5·√3/G_eff) with
    G_eff = 3500 counts × sun_fraction (penumbra scales every diode alike)."""
    rng = np.random.default_rng(4)
    css = build_sensor({"type": "css", "name": "css", "params": "ideal"}, 0, TICK_US)
    bound = math.asin(0.5 * math.sqrt(3.0) / (3500.0 * sun_fraction))
    for k, s in enumerate(unit_vectors(rng, 300)):
        out = sample(css, k, sun_body_unit=s, sun_fraction=sun_fraction)
        a, b = out["CSS_A"], out["CSS_B"]
        est = np.array([a["css_0"] - a["css_1"], a["css_2"] - a["css_3"], b["css_4"] - b["css_5"]], dtype=float)
        err = math.acos(min(1.0, float(est @ s) / np.linalg.norm(est)))
        assert err <= bound
        assert a["valid"] == b["valid"] == 1 and a["eclipse"] == 0


def test_css_eclipse_no_output_and_invalid():
    """Umbra (sun_fraction 0): every diode reads 0 (no albedo in the ideal set), the
    eclipse flag is set and the sample is invalid."""
    css = build_sensor({"type": "css", "name": "css", "params": "ideal"}, 0, TICK_US)
    out = sample(css, 0, sun_fraction=0.0)
    a, b = out["CSS_A"], out["CSS_B"]
    assert [a["css_0"], a["css_1"], a["css_2"], a["css_3"], b["css_4"], b["css_5"]] == [0] * 6
    assert (a["eclipse"], a["valid"], b["eclipse"], b["valid"]) == (1, 0, 1, 0)


def test_css_albedo_on_nadir_diode():
    """Albedo 0.3 (Lambertian Earth seen at nadir, view factor (R_E/r)², lit as cos of the
    sub-satellite solar zenith): body = inertial, spacecraft on +x at r = 6798 km, Sun on
    +x (zenith): the −x diode reads 3500·0.3·(R_E/r)² counts, the +x diode 3500. With the
    Sun at 60° from zenith the albedo halves; with the Sun below the horizon it vanishes."""
    css = build_sensor({"type": "css", "name": "css", "params": "ideal", "overrides": {"albedo": 0.3}}, 0, TICK_US)
    r = 6.798e6
    view = (R_EQ_WGS84_M / r) ** 2
    out = sample(css, 0, r_eci_m=np.array([r, 0.0, 0.0]), sun_body_unit=np.array([1.0, 0.0, 0.0]))
    assert out["CSS_A"]["css_0"] == 3500
    assert out["CSS_A"]["css_1"] == round(3500 * 0.3 * view)
    s60 = np.array([0.5, 0.0, math.sqrt(3) / 2])
    out = sample(css, 1, r_eci_m=np.array([r, 0.0, 0.0]), sun_body_unit=s60)
    assert out["CSS_A"]["css_1"] == round(3500 * 0.3 * view * 0.5)
    out = sample(css, 2, r_eci_m=np.array([r, 0.0, 0.0]), sun_body_unit=np.array([-0.6, 0.0, 0.8]))
    assert out["CSS_A"]["css_1"] == 2100  # only the direct Sun (cos = 0.6), no albedo


def test_fss_alpha_beta_to_lsb_with_mount():
    """Ideal FSS with its boresight on body −y (mount: rotation of −90° about x maps body
    −y to sensor +z): for 300 random Sun directions in the ±60° field of view, alpha and
    beta × 0.005° equal atan2(s_x, s_z), atan2(s_y, s_z) of the sensor-frame direction
    (scipy rotation) within half an LSB (0.0025°); in_fov = valid = 1."""
    mount = Rotation.from_euler("x", -90.0, degrees=True)
    assert np.allclose(mount.apply([0.0, -1.0, 0.0]), [0.0, 0.0, 1.0])
    fss = build_sensor({"type": "fss", "name": "fss", "params": "ideal", "mount": wxyz(mount)}, 0, TICK_US)
    rng = np.random.default_rng(6)
    n_checked = 0
    for k, s_body in enumerate(unit_vectors(rng, 2000)):
        s = mount.apply(s_body)
        alpha, beta = np.degrees(np.arctan2(s[0], s[2])), np.degrees(np.arctan2(s[1], s[2]))
        inside = s[2] > 0 and abs(alpha) <= 60.0 and abs(beta) <= 60.0
        out = sample(fss, k, sun_body_unit=s_body)["FSS"]
        assert out["in_fov"] == out["valid"] == int(inside)
        if inside:
            assert abs(out["alpha"] * 0.005 - alpha) <= 0.0025 + 1e-9
            assert abs(out["beta"] * 0.005 - beta) <= 0.0025 + 1e-9
            assert out["intensity"] == round(255 * s[2])
            n_checked += 1
    assert n_checked > 300


def test_fss_eclipse_and_out_of_fov():
    """Eclipse: eclipse = 1, in_fov = valid = 0. Sun 70° off boresight: in_fov = valid = 0,
    no eclipse."""
    fss = build_sensor({"type": "fss", "name": "fss", "params": "ideal"}, 0, TICK_US)
    out = sample(fss, 0, sun_body_unit=np.array([0.0, 0.0, 1.0]), sun_fraction=0.0)["FSS"]
    assert (out["eclipse"], out["in_fov"], out["valid"]) == (1, 0, 0)
    s = np.array([math.sin(math.radians(70.0)), 0.0, math.cos(math.radians(70.0))])
    out = sample(fss, 1, sun_body_unit=s)["FSS"]
    assert (out["eclipse"], out["in_fov"], out["valid"]) == (0, 0, 0)


def test_fss_seed001_noise_is_one_degree_per_axis():
    """seed001 FSS: σ = 1° per axis (extract-001 §4), Sun on the boresight: the std of
    alpha and beta over 3000 samples is 1° within 5 % (sample-std error 1.3 %)."""
    fss = build_sensor({"type": "fss", "name": "fss", "params": "seed001"}, 2, TICK_US)
    ab = np.array([[o["FSS"]["alpha"], o["FSS"]["beta"]] for o in
                   (sample(fss, k, sun_body_unit=np.array([0.0, 0.0, 1.0])) for k in range(3000))]) * 0.005
    np.testing.assert_allclose(ab.std(axis=0, ddof=1), 1.0, rtol=0.05)


def test_css_seed001_noise_gives_one_degree_per_axis():
    """seed001 CSS: per-diode σ = G·(1°)/√2 = 43.2 counts, so the difference of a cosine
    pair (√2·σ) is G·1°, i.e. 1° per axis of the recovered direction (σ_sun = 1°,
    extract-001 §4). Sun on the (1,1,1) diagonal: std(css_0) within 5 % over 3000 samples,
    mean within 3σ/√N (+ half an LSB) of G/√3."""
    css = build_sensor({"type": "css", "name": "css", "params": "seed001"}, 2, TICK_US)
    s = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    c0 = np.array([sample(css, k, sun_body_unit=s)["CSS_A"]["css_0"] for k in range(3000)])
    np.testing.assert_allclose(c0.std(ddof=1), 3500.0 * math.radians(1.0) / math.sqrt(2.0), rtol=0.05)
    assert abs(c0.mean() - 3500.0 / math.sqrt(3.0)) < 3 * 43.2 / math.sqrt(3000) + 0.5


def test_gps_time_published_check_value_and_position_counts():
    """2017-01-01 00:00:00 UTC (JD 2457754.5) is GPS week 1930, TOW 18 s (GPS − UTC = 18 s,
    IERS Bulletin C 52): GPS_TIME week 1930, tow_ms 18 000. Noise-off position and velocity
    counts are round(r/0.01 m), round(v/0.001 m/s)."""
    gps = build_sensor({"type": "gps", "name": "gps", "params": "ideal"}, 0, 1_000_000)
    r = np.array([4_123_456.789, -5_012_345.674, 1_234_567.891])
    v = np.array([-1234.5678, 6543.2101, -3210.9876])
    out = dict(gps.step(synthetic_truth(0, 1_000_000, jd_utc=2457754.5, r_ecef_m=r, v_ecef_mps=v)))
    assert (out["GPS_TIME"]["week"], out["GPS_TIME"]["tow_ms"], out["GPS_TIME"]["fix"]) == (1930, 18_000, 2)
    assert (out["GPS_POS_XY"]["x"], out["GPS_POS_XY"]["y"], out["GPS_POS_Z_VX"]["z"]) == (412345679, -501234567,
                                                                                          123456789)
    assert (out["GPS_POS_Z_VX"]["vx"], out["GPS_VEL_YZ"]["vy"], out["GPS_VEL_YZ"]["vz"]) == (-1234568, 6543210,
                                                                                             -3210988)


def test_tachometers_six_wheels_two_frames():
    """Six ideal tachometers: TACH_0 carries wheels 0..2, TACH_1 wheels 3..5, each
    round(ω/0.05); three wheels: TACH_0 only."""
    w = np.array([100.0, -50.0, 10.02, 0.0, 250.0, -1.0])
    tach6 = build_sensor({"type": "tach", "name": "t6", "params": "ideal", "overrides": {"n_wheels": 6}},
                         0, TICK_US)
    out = dict(tach6.step(synthetic_truth(0, TICK_US, wheel_speed_radps=w)))
    assert [out["TACH_0"][f"w_{i}"] for i in range(3)] == [2000, -1000, 200]
    assert [out["TACH_1"][f"w_{i}"] for i in range(3, 6)] == [0, 5000, -20]
    tach3 = build_sensor({"type": "tach", "name": "t3", "params": "ideal"}, 0, TICK_US)
    assert [m for m, _ in tach3.step(synthetic_truth(0, TICK_US, wheel_speed_radps=w[:3]))] == ["TACH_0"]


def test_full_misalignment_matrix():
    """A non-orthogonal axis matrix M (misalignment_matrix) replaces the small-angle form:
    noise-off magnetometer counts × 4 nT = M·b within half an LSB (analytic)."""
    m_axes = [[1.0, 0.01, -0.004], [0.0, 0.998, 0.02], [0.015, 0.0, 1.003]]
    mag = build_sensor({"type": "mag", "name": "mag", "params": "seed001_ideal",
                        "overrides": {"misalignment_matrix": m_axes}}, 0, TICK_US)
    b = np.array([31_000.0, -12_500.0, 41_000.0])
    m = sample(mag, 0, b_body_nT=b)["MAG"]
    assert np.all(np.abs(np.array([m["bx"], m["by"], m["bz"]]) * 4.0 - np.array(m_axes) @ b) <= 2.0)


def test_css_field_of_view_and_mounted_set():
    """A 60° field of view: the +x diode, 70° from the Sun, reads 0 (cosine law alone
    would give 1197); the +y diode, 20° away, reads round(3500·cos 20°). A set mounted
    rotated 90° about z (assembly +x on body +y, q_sensor_body = the inverse rotation,
    built with scipy): the Sun on body +y lights css_0 fully."""
    css = build_sensor({"type": "css", "name": "css", "params": "ideal",
                        "overrides": {"fov_half_angle_rad": math.radians(60.0)}}, 0, TICK_US)
    s = np.array([math.cos(math.radians(70.0)), math.sin(math.radians(70.0)), 0.0])
    out = sample(css, 0, sun_body_unit=s)["CSS_A"]
    assert out["css_0"] == 0                      # 70° from +x: outside the 60° cone
    assert out["css_2"] == round(3500 * math.cos(math.radians(20.0)))
    body_from_assembly = Rotation.from_euler("z", 90.0, degrees=True)
    assert np.allclose(body_from_assembly.apply([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    mounted = build_sensor({"type": "css", "name": "css", "params": "ideal",
                            "mount": wxyz(body_from_assembly.inv())}, 0, TICK_US)
    out = sample(mounted, 0, sun_body_unit=np.array([0.0, 1.0, 0.0]))["CSS_A"]
    assert (out["css_0"], out["css_1"], out["css_2"], out["css_3"]) == (3500, 0, 0, 0)


def test_quaternion_convention_matches_mujoco():
    """q_sensor_body / q_ib are read as MuJoCo reads xquat (Hamilton, scalar first,
    v_parent = q ⊗ v_child ⊗ q*): dcm_from_quat equals mujoco.mju_quat2Mat (independent
    implementation) for random quaternions, to 1e-12."""
    import mujoco

    from sensors.frames import dcm_from_quat
    rng = np.random.default_rng(12)
    for q in rng.standard_normal((20, 4)):
        q = q / np.linalg.norm(q)
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        np.testing.assert_allclose(dcm_from_quat(q), m.reshape(3, 3), atol=1e-12)
