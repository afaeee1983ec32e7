"""Cases of the sensor byte-for-byte reference: devices, seeds, faults and a varying truth.

`tests/data/sensor_frames_reference.npz` holds the frames these cases produced with the
per-sample Python sensor models that preceded the compiled kernels (recorded by
``python -m tests.sensor_reference_cases`` on that code); `tests/unit/test_sensor_kernel_reference.py`
replays the same cases on the current code and compares every signal of every frame.
The truth varies tick by tick (rates, fields, Sun directions, attitudes, eclipses and
values beyond the signals' ranges) so that quantisation, saturation, fields of view and
eclipse logic are all exercised, not only the quick-start's quiet values.
"""

from __future__ import annotations

import numpy as np

from sensors.suite import build_sensor
from sensors.synthetic import synthetic_truth

TICK_US = 100_000
N_TICKS = 300
SEEDS = (0, 1, 7)

# name -> (sensor config entry, faults: (tick armed, tick removed, kind, params))
CASES = {
    "imu_default": ({"type": "imu", "name": "imu", "latency_ticks": 1}, ()),
    "imu_misaligned": ({"type": "imu", "name": "imu", "mount": [0.9, 0.1, -0.2, 0.3],
                        "overrides": {"gyro_misalignment_rad": [2e-3, -1e-3, 3e-3], "accel_scale": 0.01,
                                      "gyro_rrw_radps_per_sqrt_s": 1e-5}}, ()),
    "imu_faults": ({"type": "imu", "name": "imu", "dropout_frac": 0.1},
                   ((50, 150, "bias_step", {"bias": [0.01, -0.02, 0.03], "channels": "gyro"}),
                    (100, 200, "noise_scale", {"k": 5.0}),
                    (120, 180, "bias_step", {"bias": 1e-3, "channels": "accel"}),
                    (220, 260, "stuck", {}),
                    (230, 280, "wrong_sign", {"axes": [1, 4]}),
                    (240, 290, "spiking", {"probability": 0.3, "factor": 7.0}))),
    "mag_default": ({"type": "mag", "name": "mag", "params": "rm3100_class", "latency_ticks": 2,
                     "overrides": {"dipole_nT_per_Am2": [[50, 5, 0], [0, 40, -3], [2, 0, 60]],
                                   "wheel_nT_per_Nm": [[1e4, 0, 2e3], [0, 8e3, 0], [-3e3, 0, 1e4]],
                                   "gm_sigma_nT": 30.0, "gm_tau_s": 100.0, "rw_nT_per_sqrt_s": 2.0}}, ()),
    "mag_faults": ({"type": "mag", "name": "mag", "overrides": {"outages_s": [[10.0, 14.0]]}},
                   ((40, 90, "bias_step", {"bias": [500.0, -800.0, 100.0]}),
                    (60, 140, "noise_scale", {"k": 0.0}),
                    (200, 240, "delayed", {"delay_s": 0.35}),
                    (240, 280, "stuck", {"axes": [2]}),
                    (260, 290, "garbage", {"axes": [0]}))),
    "css_albedo": ({"type": "css", "name": "css", "params": "photodiode_class",
                    "overrides": {"fov_half_angle_rad": 1.3, "eclipse_fraction": 0.1, "albedo": 0.3,
                                  "full_scale_counts": 4000.0, "gm_sigma_counts": 5.0, "gm_tau_s": 50.0}}, ()),
    "css_mounted": ({"type": "css", "name": "css", "mount": [0.8, 0.2, 0.3, -0.1], "latency_ticks": 1},
                    ((80, 160, "bias_step", {"bias": [10, 20, 30, 40, 50, 60]}),
                     (170, 230, "stuck_max", {"axes": [3]}),
                     (240, 300, "noise_scale", {"k": 3.0}),
                     (250, 295, "stuck_random", {"axes": [0, 5]}))),
    "fss_default": ({"type": "fss", "name": "fss", "params": "digital_60deg_class",
                     "overrides": {"misalignment_rad": [1e-3, 2e-3, -1e-3], "eclipse_fraction": 0.2,
                                   "gm_sigma_rad": 1e-4, "gm_tau_s": 30.0}}, ()),
    "fss_faults": ({"type": "fss", "name": "fss", "mount": [0.7, 0.7, 0.0, 0.1], "dropout_frac": 0.05},
                   ((60, 200, "bias_step", {"bias": [0.01, -0.01]}),
                    (100, 160, "wrong", {"scale": 1.5}),
                    (220, 300, "noise_scale", {"k": 10.0}))),
    "tach_3": ({"type": "tach", "name": "tach", "overrides": {"gm_sigma_radps": 0.2, "gm_tau_s": 20.0,
                                                             "bias_radps": [0.1, -0.2, 0.3]}}, ()),
    "tach_6": ({"type": "tach", "name": "tach", "latency_ticks": 1, "overrides": {"n_wheels": 6}},
               ((30, 130, "bias_step", {"bias": [1, 2, 3, 4, 5, 6]}),
                (150, 250, "intermittent", {"probability": 0.4}),
                (260, 299, "slow", {"factor": 3}))),
}


def _unit(v):
    return v / np.linalg.norm(v)


def truth_sequence(seed: int, n_ticks: int = N_TICKS, n_wheels: int = 6):
    """Truth samples that vary every tick, from their own generator (not the sensors')."""
    rng = np.random.default_rng(10_000 + seed)
    out = []
    for k in range(n_ticks):
        q = _unit(rng.standard_normal(4))
        sun = _unit(rng.standard_normal(3))
        r = _unit(rng.standard_normal(3)) * rng.uniform(6.6e6, 7.4e6)
        frac = float(rng.choice([0.0, 0.05, 0.15, 0.5, 1.0, 1.0, 1.0, 1.0]))
        w_scale = 0.6 if k % 37 == 0 else 0.05       # now and then beyond the gyro's range
        f_scale = 0.08 if k % 41 == 0 else 1e-4      # and the accelerometer's
        b_scale = 1.6e5 if k % 43 == 0 else 4e4      # and the magnetometer's
        out.append(synthetic_truth(
            k, TICK_US,
            q_ib=q, r_eci_m=r, sun_body_unit=sun, sun_fraction=frac,
            solar_flux_Wpm2=float(rng.uniform(1310.0, 1420.0)),
            w_body_radps=rng.standard_normal(3) * w_scale,
            f_ng_body_mps2=rng.standard_normal(3) * f_scale,
            b_body_nT=rng.standard_normal(3) * b_scale,
            wheel_speed_radps=rng.standard_normal(n_wheels) * 400.0,
            wheel_torque_Nm=rng.standard_normal(n_wheels) * 2e-3))
    return out


def run_case(name: str, seed: int) -> list[tuple[int, str, dict]]:
    """Every frame (tick, message, signals) a case's device emits, faults armed and
    removed on their ticks, the magnetometer's dipole changed every few ticks."""
    entry, faults = CASES[name]
    sensor = build_sensor(entry, seed, TICK_US)
    rng = np.random.default_rng(20_000 + seed)
    frames = []
    for truth in truth_sequence(seed):
        for i, (t_on, t_off, kind, params) in enumerate(faults):
            if truth.tick == t_on:
                sensor.add_fault(i, kind, params)
            elif truth.tick == t_off:
                sensor.remove_fault(i)
        if entry["type"] == "mag" and truth.tick % 5 == 0:
            sensor.set_dipole_Am2(rng.standard_normal(3) * 0.2)
        for msg, signals in sensor.step(truth):
            frames.append((truth.tick, msg, dict(signals)))
    return frames


def encode(frames) -> tuple[np.ndarray, list[str]]:
    """Frames as int64 rows (frame number, tick, name id, value), one per signal in
    signal-name order, with the message and signal names the ids index."""
    names: list[str] = []
    ids: dict[str, int] = {}
    rows = []
    for n, (tick, msg, signals) in enumerate(frames):
        for sig in sorted(signals):
            key = f"{msg}.{sig}"
            if key not in ids:
                ids[key] = len(names)
                names.append(key)
            rows.append((n, tick, ids[key], int(signals[sig])))
    return np.asarray(rows, dtype=np.int64).reshape(-1, 4), names


def record(path: str) -> None:
    arrays = {}
    for name in CASES:
        for seed in SEEDS:
            rows, names = encode(run_case(name, seed))
            arrays[f"{name}/{seed}/rows"] = rows
            arrays[f"{name}/{seed}/names"] = np.asarray(names)
    np.savez_compressed(path, **arrays)


if __name__ == "__main__":
    record("tests/data/sensor_frames_reference.npz")
