"""Each sensor's compiled sample kernel, called directly, against an independent expectation.

References: a noise-free sensor reports its truth through its gain, quantised by the
signal's LSB with ties to even and clamped to the DBC range (protocols/cubesat.dbc
factors: gyro 1e-5 rad/s, accelerometer 1e-7 m/s², magnetometer 4 nT, CSS 1 count,
FSS 0.005°, tachometer 0.05 rad/s); mounts and misalignments are rotations computed here
with scipy.spatial.transform (an independent library, scalar-last quaternions); the
cosine law of a photodiode and atan2 angles of a two-axis Sun sensor as the CAN table
defines them; a random walk with increment σ K·√dt has variance N K² dt after N samples
(IEEE Std 952-1997, rate random walk), checked with the chi-square bounds of a sample
variance of independent devices at a known zero mean.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from sensors.errors import draw_errors, ensure_block
from sensors.imu import Imu, IMU_COUNTS, imu_sample_kernel
from sensors.kernels import new_block
from sensors.magnetometer import MAG_COUNTS, Magnetometer, mag_sample_kernel
from sensors.sun import CSS_COUNTS, FSS_COUNTS, CoarseSunSensors, FineSunSensor, css_sample_kernel, fss_sample_kernel
from sensors.synthetic import synthetic_truth
from sensors.tachometer import TACH_COUNTS, Tachometers, tach_sample_kernel

TICK_US = 100_000
ZERO_RAND = np.zeros((4, 6))      # a noise-free sensor's pre-drawn errors


def scipy_dcm(q_wxyz) -> np.ndarray:
    w, x, y, z = q_wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def test_imu_kernel_noise_free_is_truth_rotated_and_quantised():
    q = np.array([0.9, 0.1, -0.2, 0.3])
    q = q / np.linalg.norm(q)
    theta = np.array([2e-3, -1e-3, 3e-3])
    imu = Imu.from_params("imu", {"rate_hz": 10.0, "q_sensor_body": q.tolist(), "gyro_misalignment_rad": theta.tolist(),
                                  "gyro_scale": 0.01}, TICK_US, 0)
    w_body = np.array([0.05, -0.12, 0.2])
    f_body = np.array([1e-4, -3e-3, 2e-5])
    out = new_block(IMU_COUNTS)
    imu_sample_kernel(imu.model, imu.data, w_body, f_body, ZERO_RAND[:, :3], ZERO_RAND[:, :3], True, out)
    r_mount = scipy_dcm(q)
    w_sensor = 1.01 * (Rotation.from_rotvec(theta).as_matrix() @ r_mount @ w_body)
    np.testing.assert_array_equal(out["w"][0], np.rint(w_sensor / 1e-5))
    np.testing.assert_array_equal(out["a"][0], np.rint(r_mount @ f_body / 1e-7))
    assert out["saturated"][0] == 0
    assert imu.data["gyro_row"][0] == 1 and imu.data["accel_row"][0] == 1   # one row of each consumed

    # beyond the i16 range: clamped to +32767 / -32768 and flagged; unavailable: zeros, rows still consumed
    w_fast = np.array([1.0, -1.0, 0.2])
    imu_sample_kernel(imu.model, imu.data, w_fast, f_body, ZERO_RAND[:, :3], ZERO_RAND[:, :3], True, out)
    w_sensor = 1.01 * (Rotation.from_rotvec(theta).as_matrix() @ r_mount @ w_fast)
    assert out["saturated"][0] == 1
    np.testing.assert_array_equal(out["w"][0], np.clip(np.rint(w_sensor / 1e-5), -32768, 32767))
    imu_sample_kernel(imu.model, imu.data, w_body, f_body, ZERO_RAND[:, :3], ZERO_RAND[:, :3], False, out)
    assert out["w"][0].tolist() == [0, 0, 0] and out["a"][0].tolist() == [0, 0, 0]
    assert imu.data["gyro_row"][0] == 3


def test_imu_gyro_random_walk_variance_matches_analytic():
    """Bias random walk K: after N samples of dt its variance is N K² dt (IEEE 952)."""
    k_rrw, n_samples, n_devices = 1e-3, 100, 400
    dt = TICK_US * 1e-6
    final = np.empty(n_devices)
    out = new_block(IMU_COUNTS)
    zero = np.zeros(3)
    for seed in range(n_devices):
        imu = Imu.from_params("imu", {"rate_hz": 10.0, "gyro_rrw_radps_per_sqrt_s": k_rrw}, TICK_US, seed)
        for _ in range(n_samples):
            ensure_block(imu.spec.gyro, imu.gyro_err)
            ensure_block(imu.spec.accel, imu.accel_err)
            imu_sample_kernel(imu.model, imu.data, zero, zero, imu.gyro_err.block_total, imu.accel_err.block_total,
                              True, out)
        final[seed] = out["w"][0, 0] * 1e-5
    var_expected = n_samples * k_rrw**2 * dt
    stat = n_devices * np.mean(final**2) / var_expected   # ~ chi2(n_devices) at zero mean
    assert chi2.ppf(0.001, n_devices) < stat < chi2.ppf(0.999, n_devices)


def test_imu_kernel_reads_the_error_stream_in_order_across_refills():
    """The kernel's cursor is the error state's: 600 samples (two refills of 256) read
    exactly the additive errors `draw_errors` gives a twin device of the same seed."""
    params = {"rate_hz": 10.0, "gyro_arw_rad_per_sqrt_s": 1e-3, "gyro_bias_instability_radps": 1e-4,
              "gyro_bias_corr_time_s": 5.0}
    imu, twin = (Imu.from_params("imu", params, TICK_US, 3) for _ in range(2))
    zero = np.zeros(3)
    out = new_block(IMU_COUNTS)
    got = []
    for _ in range(600):
        ensure_block(imu.spec.gyro, imu.gyro_err)
        ensure_block(imu.spec.accel, imu.accel_err)
        imu_sample_kernel(imu.model, imu.data, zero, zero, imu.gyro_err.block_total, imu.accel_err.block_total, True,
                          out)
        got.append(out["w"][0].copy())
    expected = np.rint(draw_errors(twin.spec.gyro, twin.gyro_err, 600) / 1e-5)
    np.testing.assert_array_equal(np.array(got), expected)
    assert imu.gyro_err.row == imu.data["gyro_row"][0] == 600 - 2 * 256


def test_mag_kernel_adds_the_dipole_and_wheel_fields_then_rotates():
    q = np.array([0.7, 0.0, 0.7, 0.1])
    q = q / np.linalg.norm(q)
    dipole_map = np.array([[50.0, 5.0, 0.0], [0.0, 40.0, -3.0], [2.0, 0.0, 60.0]])
    wheel_map = np.array([[1e4, 0.0], [0.0, 8e3], [-3e3, 2e3]])
    mag = Magnetometer.from_params("mag", {"rate_hz": 10.0, "q_sensor_body": q.tolist(),
                                           "dipole_nT_per_Am2": dipole_map.tolist(),
                                           "wheel_nT_per_Nm": wheel_map.tolist()}, TICK_US, 0)
    dipole = np.array([0.1, -0.2, 0.05])
    mag.set_dipole_Am2(dipole)
    b_body = np.array([2.1e4, -1.3e4, 3.6e4])
    torque = np.array([2e-3, -1e-3])
    out = new_block(MAG_COUNTS)
    mag_sample_kernel(mag.model, mag.data, b_body, torque, ZERO_RAND[:, :3], True, out)
    b_sensor = scipy_dcm(q) @ (b_body + dipole_map @ dipole + wheel_map @ torque)
    np.testing.assert_allclose(out["b"][0], b_sensor / 4.0, atol=0.5 + 1e-9)
    np.testing.assert_array_equal(out["b"][0], np.rint(b_sensor / 4.0))
    mag_sample_kernel(mag.model, mag.data, np.array([2e5, 0.0, -2e5]), torque, ZERO_RAND[:, :3], True, out)
    assert out["saturated"][0] == 1


def test_css_kernel_is_the_cosine_law_with_field_of_view_and_saturation():
    fov = math.radians(70.0)
    css = CoarseSunSensors.from_params("css", {"rate_hz": 10.0, "full_scale_counts": 4000.0,
                                               "fov_half_angle_rad": fov, "eclipse_fraction": 0.1}, TICK_US, 0)
    normals = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    out = new_block(CSS_COUNTS)
    oblique = np.array([0.6, -0.3, 0.2]) / np.linalg.norm([0.6, -0.3, 0.2])
    for sun, flux, frac in ((oblique, 1361.0, 1.0), (oblique, 1361.0, 0.5), (np.array([1.0, 0.0, 0.0]), 1420.0, 1.0),
                            (oblique, 1361.0, 0.05)):
        css_sample_kernel(css.model, css.data, sun, frac, flux, np.array([7e6, 0.0, 0.0]), np.array([1.0, 0, 0, 0]),
                          ZERO_RAND, True, out)
        cosine = normals @ sun
        lit = np.where(cosine >= math.cos(fov), np.maximum(cosine, 0.0), 0.0)
        expected = np.rint(4000.0 * flux / 1361.0 * frac * lit)
        np.testing.assert_array_equal(out["css"][0], np.minimum(expected, 4095))
        assert out["saturated"][0] == int(expected.max() > 4095)
        assert out["eclipse"][0] == int(frac <= 0.1)
    # the +z diode sees the oblique Sun at 73.4° (outside 70°): dark though its cosine is positive
    assert (normals @ oblique)[4] > 0.0 and out["css"][0][4] == 0
    # at 1420 W/m² along +x the +x diode wants 4173 counts: clamped to 4095 and flagged (checked in the loop)


def test_css_kernel_albedo_lights_the_nadir_diode():
    """Sun at the zenith of the sub-satellite point: the −x (nadir) diode reads
    G · a · (R_E/r)² (a Lambertian Earth at full phase), the +x one the direct Sun."""
    css = CoarseSunSensors.from_params("css", {"rate_hz": 10.0, "albedo": 0.3}, TICK_US, 0)
    r_m = 6.9e6
    out = new_block(CSS_COUNTS)
    css_sample_kernel(css.model, css.data, np.array([1.0, 0.0, 0.0]), 1.0, css.spec.flux_ref_Wpm2,
                      np.array([r_m, 0.0, 0.0]), np.array([1.0, 0.0, 0.0, 0.0]), ZERO_RAND, True, out)
    g = 3500.0
    assert out["css"][0][0] == round(g)
    assert abs(out["css"][0][1] - g * 0.3 * (6378137.0 / r_m) ** 2) <= 0.5
    assert out["css"][0][2:].tolist() == [0, 0, 0, 0]


def test_fss_kernel_angles_are_atan2_in_the_sensor_frame():
    q = np.array([0.95, 0.05, -0.1, 0.2])
    q = q / np.linalg.norm(q)
    fss = FineSunSensor.from_params("fss", {"rate_hz": 10.0, "q_sensor_body": q.tolist(),
                                            "fov_half_angle_rad": math.radians(60.0)}, TICK_US, 0)
    sun_body = scipy_dcm(q).T @ np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    out = new_block(FSS_COUNTS)
    fss_sample_kernel(fss.model, fss.data, sun_body, 1.0, 1361.0, ZERO_RAND[:, :2], True, out)
    s = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    lsb = math.radians(0.005)
    assert out["valid"][0] == 1 and out["in_fov"][0] == 1 and out["eclipse"][0] == 0
    np.testing.assert_allclose(out["angles"][0], [math.atan2(s[0], s[2]) / lsb, math.atan2(s[1], s[2]) / lsb],
                               atol=0.5 + 1e-6)
    assert out["intensity"][0] == round(255.0 * 1361.0 / fss.spec.flux_ref_Wpm2 * s[2])
    # 70° off the boresight in x: outside ±60°, reported invalid with zero angles
    off = scipy_dcm(q).T @ np.array([math.sin(math.radians(70.0)), 0.0, math.cos(math.radians(70.0))])
    fss_sample_kernel(fss.model, fss.data, off, 1.0, 1361.0, ZERO_RAND[:, :2], True, out)
    assert out["valid"][0] == 0 and out["in_fov"][0] == 0 and out["angles"][0].tolist() == [0, 0]


@pytest.mark.parametrize("n_wheels", [3, 6])
def test_tach_kernel_scales_quantises_clamps_and_pads(n_wheels):
    tach = Tachometers.from_params("tach", {"rate_hz": 10.0, "n_wheels": n_wheels, "scale": 2e-3}, TICK_US, 0)
    speed = np.array([120.0, -80.0, 35.0, 2000.0, -0.024, 0.026])[:n_wheels]
    out = new_block(TACH_COUNTS)
    tach_sample_kernel(tach.model, tach.data, speed, ZERO_RAND, True, out)
    expected = np.clip(np.rint(1.002 * speed / 0.05), -32768, 32767)
    assert out["w"][0].tolist() == expected.tolist() + [0] * (6 - n_wheels)


def test_faults_act_through_the_kernel_path():
    """bias_step adds its bias (one LSB = 1e-5 rad/s) to the kernel's input errors,
    noise_scale 0 leaves the truth, wrong_sign flips the frame's channel: the one
    implementation of each (error block, frame faults) behind the kernel."""
    params = {"rate_hz": 10.0, "gyro_arw_rad_per_sqrt_s": 1e-3}
    truth = synthetic_truth(0, TICK_US, w_body_radps=np.array([0.01, -0.02, 0.03]))
    imu = Imu.from_params("imu", params, TICK_US, 0)
    imu.set_fault("noise_scale", k=0.0)
    assert [imu.step(truth)[0][1][a] for a in ("wx", "wy", "wz")] == [1000, -2000, 3000]
    imu.add_fault(1, "bias_step", {"bias": [5e-5, 0.0, -1e-4], "channels": "gyro"})
    assert [imu.step(truth)[0][1][a] for a in ("wx", "wy", "wz")] == [1005, -2000, 2990]
    imu.add_fault(2, "wrong_sign", {"axes": [1]})
    assert [imu.step(truth)[0][1][a] for a in ("wx", "wy", "wz")] == [1005, 2000, 2990]
    imu.clear_fault()
    noisy = imu.step(truth)[0][1]
    assert noisy["wx"] != 1000 or noisy["wy"] != -2000   # the noise is back (σ = 3.2e-3 rad/s, 316 LSB)


@pytest.mark.parametrize("copier", ["deepcopy", "pickle"])
def test_a_copied_device_goes_on_with_its_own_blocks(copier):
    """A copy (deepcopy, pickle) mid-run continues exactly as the original: the error
    cursors and the counts view point into the copy's own blocks, not stale buffers."""
    import copy
    import pickle

    from sensors import default_suite

    suite = default_suite(run_seed=5)
    truths = [synthetic_truth(k, TICK_US, w_body_radps=np.array([0.01, -0.02, 0.03]) * (1 + k % 7))
              for k in range(700)]
    for truth in truths[:300]:
        suite.step(truth)
    twin = copy.deepcopy(suite) if copier == "deepcopy" else pickle.loads(pickle.dumps(suite))
    for truth in truths[300:]:      # past the next refill of every 10 Hz device's error block
        assert twin.step(truth) == suite.step(truth)
    assert twin["imu"].gyro_err.row == twin["imu"].data["gyro_row"][0] == suite["imu"].gyro_err.row
