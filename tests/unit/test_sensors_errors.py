"""Error statistics of the emulated sensors match their settings.

References: the seed parameter values (extract-000 §4: SGR-05U 12.35 m / 0.154 m/s RMS
magnitude, per-axis σ = value/√3; extract-001 §4: σ_mag = 1667 nT); the sampling
distribution of a Gaussian sample standard deviation (relative standard error
1/sqrt(2N)); the IEEE Std 952-1997 Allan-variance laws (ARW: σ(τ) = N/√τ, RRW:
σ(τ) = K sqrt(τ/3), flicker floor 0.664·B) and the closed-form Allan variance of a
first-order Gauss-Markov process (IEEE Std 952-1997 annex C; El-Sheimy et al. 2008,
eq. 14). Rotations are checked against scipy.spatial.transform (independent library).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sensors import build_sensor
from sensors.errors import (FLICKER_FLOOR_FACTOR, draw_errors, gm_sigma_for_bias_instability, make_error_spec,
                            make_error_state)
from sensors.params import DEG_PER_H, DEG_PER_SQRT_H, PARAMETER_SETS
from sensors.synthetic import synthetic_truth

TICK_US = 100_000


def run_sensor(sensor, n_ticks, tick_us=TICK_US, **truth_fields):
    """Frames per emitting tick of ``sensor`` stepped with a constant synthetic truth."""
    base = synthetic_truth(0, tick_us, **truth_fields)
    out = []
    for k in range(n_ticks):
        frames = sensor.step(dataclasses.replace(base, tick=k, t_us=k * tick_us))
        if frames:
            out.append(dict(frames))
    return base, out


def overlapping_adev(rate: np.ndarray, dt_s: float, m_list) -> np.ndarray:
    """Overlapping Allan deviation of rate samples (IEEE Std 952-1997, eq. C.9 form):
    σ²(τ) = Σ (θ_(k+2m) − 2θ_(k+m) + θ_k)² / (2 τ² (N − 2m)), θ = ∫ rate dt, τ = m·dt."""
    theta = np.concatenate([np.zeros((1,) + rate.shape[1:]), np.cumsum(rate, axis=0) * dt_s])
    n = theta.shape[0]
    out = []
    for m in m_list:
        tau = m * dt_s
        d = theta[2 * m:] - 2 * theta[m:n - m] + theta[:n - 2 * m]
        out.append(np.sqrt(np.mean(d**2) / (2 * tau**2)))
    return np.array(out)


def gm_adev(sigma, t_c, tau):
    """Closed-form Allan deviation of a first-order Gauss-Markov process (annex C)."""
    x = tau / t_c
    return sigma * np.sqrt((2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x**2)


def test_magnetometer_seed001_noise_std_and_zero_mean():
    """seed001_noisy: σ = 1667 nT per axis (extract-001 §4). 4000 samples: the sample std
    has a relative standard error 1/sqrt(8000) = 1.1 %, so 5 % is a > 4σ band; the mean
    error must lie within 3σ/√N of zero (no bias in this set). Quantisation (4 nT LSB)
    adds 4²/12 nT² of variance, negligible."""
    mag = build_sensor({"type": "mag", "name": "mag", "params": "seed001_noisy"}, 7, TICK_US)
    truth, out = run_sensor(mag, 4000)
    b = np.array([[f["MAG"]["bx"], f["MAG"]["by"], f["MAG"]["bz"]] for f in out]) * 4.0
    err = b - truth.b_body_nT
    assert len(err) == 4000
    np.testing.assert_allclose(err.std(axis=0, ddof=1), 1667.0, rtol=0.05)
    assert np.all(np.abs(err.mean(axis=0)) < 3 * 1667.0 / math.sqrt(len(err)))


def test_magnetometer_bias_scale_misalignment_mount():
    """rm3100_class (bias [40, −25, 30] nT, 0.2 % scale, 1 mrad misalignment, 15 nT noise),
    mounted rotated 30° about body z. Expected mean reading = diag(1+s)·R_mis·R_mount·b + bias
    with the rotations built by scipy (independent); the mean must be within 3σ/√N
    (σ = sqrt(15² + 4²/12) nT, white noise plus quantisation), the std within 5 %."""
    params = PARAMETER_SETS["mag"]["rm3100_class"]
    q_mount_xyzw = Rotation.from_euler("z", 30, degrees=True).as_quat()
    q_mount = [q_mount_xyzw[3], *q_mount_xyzw[:3]]
    mag = build_sensor({"type": "mag", "name": "mag", "params": "rm3100_class", "mount": q_mount},
                       3, TICK_US)
    truth, out = run_sensor(mag, 4000)
    b = np.array([[f["MAG"]["bx"], f["MAG"]["by"], f["MAG"]["bz"]] for f in out]) * 4.0
    r = Rotation.from_rotvec(params["misalignment_rad"]) * Rotation.from_euler("z", 30, degrees=True)
    expected = (1.0 + params["scale"]) * r.apply(truth.b_body_nT) + np.array(params["bias_nT"])
    sigma = math.sqrt(15.0**2 + 4.0**2 / 12)
    assert np.all(np.abs(b.mean(axis=0) - expected) < 3 * sigma / math.sqrt(len(b)))
    np.testing.assert_allclose(b.std(axis=0, ddof=1), sigma, rtol=0.05)


def test_gps_sgr05u_per_axis_sigma_and_rms_magnitude():
    """SGR-05U (seed 000, extract-000 §4): per-axis σ = 12.35/√3 m and 0.154/√3 m/s, so
    the RMS error magnitudes are 12.35 m and 0.154 m/s. 3000 fixes at 1 Hz; 5 % bands
    (> 3.8σ of the std estimate). Position LSB 0.01 m, velocity 0.001 m/s: negligible."""
    gps = build_sensor({"type": "gps", "name": "gps", "params": "sgr05u"}, 11, 1_000_000)
    truth, out = run_sensor(gps, 3000, tick_us=1_000_000)
    r = np.array([[f["GPS_POS_XY"]["x"], f["GPS_POS_XY"]["y"], f["GPS_POS_Z_VX"]["z"]] for f in out]) * 0.01
    v = np.array([[f["GPS_POS_Z_VX"]["vx"], f["GPS_VEL_YZ"]["vy"], f["GPS_VEL_YZ"]["vz"]] for f in out]) * 0.001
    dr, dv = r - truth.r_ecef_m, v - truth.v_ecef_mps
    np.testing.assert_allclose(dr.std(axis=0, ddof=1), 12.35 / math.sqrt(3), rtol=0.05)
    np.testing.assert_allclose(dv.std(axis=0, ddof=1), 0.154 / math.sqrt(3), rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(np.sum(dr**2, axis=1))), 12.35, rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(np.sum(dv**2, axis=1))), 0.154, rtol=0.05)
    assert np.all(np.abs(dr.mean(axis=0)) < 3 * 12.35 / math.sqrt(3) / math.sqrt(len(dr)))


def test_gauss_markov_drift_std_and_correlation():
    """First-order Gauss-Markov x_k = φ x_(k−1) + σ sqrt(1−φ²) w_k (Brown & Hwang 2012,
    eq. 4.2.16): stationary std σ and lag-1 autocorrelation φ = exp(−dt/τ). σ = 2, τ = 5 s,
    dt = 1 s, 200 000 samples (≈ 20 000 correlation times: std estimate error ≈ 0.5 %);
    bands 3 % on σ and 0.01 on φ."""
    spec = make_error_spec(1, 1.0, gm_sigma=2.0, gm_tau_s=5.0)
    st = make_error_state(spec, np.random.default_rng(1), np.random.default_rng(2))
    x = draw_errors(spec, st, 200_000)[:, 0]
    np.testing.assert_allclose(x.std(), 2.0, rtol=0.03)
    rho1 = np.corrcoef(x[1:], x[:-1])[0, 1]
    assert abs(rho1 - math.exp(-1.0 / 5.0)) < 0.01


def test_allan_arw_slope_and_level():
    """Angle random walk N = 0.1 °/√h at 10 Hz (ADIS16505-class): white rate noise of
    σ = N/√dt per sample. Overlapping Allan deviation must follow σ(τ) = N/√τ within 10 %
    for τ = 0.1 .. 10 s, and the log-log slope fitted there must be −1/2 within 10 %.
    3 axes × 100 000 samples (10 000 s)."""
    n_arw = 0.1 * DEG_PER_SQRT_H
    dt = 0.1
    spec = make_error_spec(3, dt, noise_sigma=n_arw / math.sqrt(dt))
    st = make_error_state(spec, np.random.default_rng(5), np.random.default_rng(6))
    rate = draw_errors(spec, st, 100_000)
    m_list = np.array([1, 2, 5, 10, 20, 50, 100])
    taus = m_list * dt
    adev = overlapping_adev(rate, dt, m_list)
    np.testing.assert_allclose(adev, n_arw / np.sqrt(taus), rtol=0.10)
    slope = np.polyfit(np.log(taus), np.log(adev), 1)[0]
    assert abs(slope + 0.5) < 0.05


def test_allan_bias_instability_floor():
    """Bias instability B = 2 °/h modelled as a Gauss-Markov bias (T_c = 100 s) scaled so that
    its Allan-deviation peak equals the flicker floor 0.664·B (IEEE Std 952-1997 table C.1).
    Compared: the maximum of the measured overlapping Allan deviation over τ = 50 .. 500 s
    against 0.664·B, within 10 %; and the whole measured curve against the closed-form
    Gauss-Markov Allan deviation within 10 %. 3 axes × 400 000 samples at 10 Hz."""
    b = 2.0 * DEG_PER_H
    dt, t_c = 0.1, 100.0
    sigma_gm = gm_sigma_for_bias_instability(b)
    spec = make_error_spec(3, dt, gm_sigma=sigma_gm, gm_tau_s=t_c)
    st = make_error_state(spec, np.random.default_rng(8), np.random.default_rng(9))
    rate = draw_errors(spec, st, 400_000)
    m_list = np.array([500, 1000, 1500, 1890, 2500, 3500, 5000])
    adev = overlapping_adev(rate, dt, m_list)
    assert abs(adev.max() / (FLICKER_FLOOR_FACTOR * b) - 1.0) < 0.10
    np.testing.assert_allclose(adev, gm_adev(sigma_gm, t_c, m_list * dt), rtol=0.10)


def test_allan_rate_random_walk():
    """Rate random walk K: Allan deviation σ(τ) = K sqrt(τ/3) (IEEE Std 952-1997, table C.1),
    slope +1/2. K = 1e-5 rad/s/√s, dt = 1 s, 3 axes × 100 000 samples; τ = 100 .. 2000 s,
    10 % band."""
    k_rrw, dt = 1e-5, 1.0
    spec = make_error_spec(3, dt, rw_density=k_rrw)
    st = make_error_state(spec, np.random.default_rng(10), np.random.default_rng(11))
    rate = draw_errors(spec, st, 100_000)
    m_list = np.array([100, 200, 500, 1000, 2000])
    adev = overlapping_adev(rate, dt, m_list)
    np.testing.assert_allclose(adev, k_rrw * np.sqrt(m_list * dt / 3.0), rtol=0.10)


def test_imu_gyro_counts_allan_matches_adis_model():
    """The whole gyro path (adis16505_class, mount identity, 10 Hz, through integer counts):
    Allan deviation of (counts·1e-5 − truth rate) over τ = 0.1 .. 20 s equals the analytic
    sum of ARW (N²/τ), the Gauss-Markov bias-instability term and white quantisation noise
    (LSB²/12 per sample) within 10 %. Scale factor and misalignment only shift the mean.
    The accelerometer likewise (velocity random walk 1 µg/√s, 1 µg Gauss-Markov bias
    instability over 300 s, 1e-7 m/s² LSB)."""
    imu = build_sensor({"type": "imu", "name": "imu", "params": "adis16505_class"}, 21, TICK_US)
    truth, out = run_sensor(imu, 50_000)
    w = np.array([[f["GYRO"]["wx"], f["GYRO"]["wy"], f["GYRO"]["wz"]] for f in out]) * 1e-5
    a = np.array([[f["ACCEL"]["ax"], f["ACCEL"]["ay"], f["ACCEL"]["az"]] for f in out]) * 1e-7
    p = PARAMETER_SETS["imu"]["adis16505_class"]
    dt = 0.1
    m_list = np.array([1, 3, 10, 30, 100, 200])
    taus = m_list * dt
    adev = overlapping_adev(w - w.mean(axis=0), dt, m_list)
    n_arw = p["gyro_arw_rad_per_sqrt_s"]
    sigma_gm = gm_sigma_for_bias_instability(p["gyro_bias_instability_radps"])
    avar = (n_arw**2 / taus + gm_adev(sigma_gm, p["gyro_bias_corr_time_s"], taus) ** 2
            + (1e-5) ** 2 / 12 * dt / taus)
    np.testing.assert_allclose(adev, np.sqrt(avar), rtol=0.10)
    adev_a = overlapping_adev(a - a.mean(axis=0), dt, m_list)
    sigma_gm_a = gm_sigma_for_bias_instability(p["accel_bias_instability_mps2"])
    avar_a = (p["accel_vrw_mps_per_sqrt_s"] ** 2 / taus + gm_adev(sigma_gm_a, p["accel_bias_corr_time_s"], taus) ** 2
              + (1e-7) ** 2 / 12 * dt / taus)
    np.testing.assert_allclose(adev_a, np.sqrt(avar_a), rtol=0.10)


@pytest.mark.parametrize("device_class", sorted(PARAMETER_SETS))
def test_every_parameter_set_builds_and_has_a_rate(device_class):
    """Every named set builds at a 10 Hz plant tick and declares a rate of 1 or 10 Hz
    (the CAN table's defaults: GPS 1 Hz, the others 10 Hz)."""
    for name, params in PARAMETER_SETS[device_class].items():
        sensor = build_sensor({"type": device_class, "name": f"{device_class}_{name}", "params": name}, 0, TICK_US)
        expected_hz = 1.0 if device_class == "gps" else 10.0
        assert params["rate_hz"] == expected_hz
        assert sensor.spec.timing.period_ticks == round(1e6 / (expected_hz * TICK_US))
