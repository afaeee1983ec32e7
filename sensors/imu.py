"""IMU emulator: three-axis rate gyro and accelerometer (CAN messages GYRO then ACCEL).

Gyro: body rate w.r.t. inertial (``TruthSample.w_body_radps``) in the sensor frame with
the IEEE Std 952-1997 noise terms: angle random walk N (white rate noise of σ = N/√dt per
sample, Allan deviation N/√τ), rate random walk K (bias random walk, K√dt per sample),
bias instability B (a first-order Gauss-Markov bias with correlation time T_c whose
Allan-deviation peak equals the flicker floor 0.664·B, see `errors.gm_sigma_for_bias_
instability`), plus constant and turn-on biases, scale factor and misalignment.
Accelerometer: the non-gravitational specific force (``f_ng_body_mps2``: drag, lift,
SRP, thrust) with the same error terms (velocity random walk instead of ARW). Centripetal
terms of a sensor off the centre of mass are not modelled. Gyro LSB 1e-5 rad/s (i16),
accelerometer LSB 1e-7 m/s² (i20). GYRO.saturated is set when either triad clamps.
One sample is `imu_sample_kernel` over the device's model block (`IMU_MODEL`: both
triads' gains and quantisation) and data block (`IMU_DATA`: the cursors into both
triads' pre-drawn errors), counts out in `IMU_COUNTS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numba import njit

from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import (ChannelErrorSpec, CountField, ensure_block, gm_sigma_for_bias_instability, make_error_spec,
                     make_error_state, measure_into, quantise_into)
from .frames import dcm_from_quat, misalignment_dcm
from .kernels import block_dtype, count_rows, fill_count, freeze, new_block

GYRO_FIELD = CountField(lsb=1e-5, bits=16, signed=True)    # GYRO wx/wy/wz: i16, factor 1e-5 rad/s
ACCEL_FIELD = CountField(lsb=1e-7, bits=20, signed=True)   # ACCEL ax/ay/az: i20, factor 1e-7 m/s²

# Parameter names of one triad by role (gyro in rad/s, accelerometer in m/s²); each triad
# also takes <prefix>misalignment_rad or <prefix>misalignment_matrix.
_GYRO_KEYS = MappingProxyType({
    "white_density": "gyro_arw_rad_per_sqrt_s", "rw_density": "gyro_rrw_radps_per_sqrt_s",
    "bias_instability": "gyro_bias_instability_radps", "bias_corr_time_s": "gyro_bias_corr_time_s",
    "bias": "gyro_bias_radps", "turn_on_bias_sigma": "gyro_turn_on_bias_sigma_radps", "scale": "gyro_scale"})
_ACCEL_KEYS = MappingProxyType({
    "white_density": "accel_vrw_mps_per_sqrt_s", "rw_density": "accel_rw_mps2_per_sqrt_s",
    "bias_instability": "accel_bias_instability_mps2", "bias_corr_time_s": "accel_bias_corr_time_s",
    "bias": "accel_bias_mps2", "turn_on_bias_sigma": "accel_turn_on_bias_sigma_mps2", "scale": "accel_scale"})
_PARAMS = (*_GYRO_KEYS.values(), *_ACCEL_KEYS.values(), "gyro_misalignment_rad", "gyro_misalignment_matrix",
           "accel_misalignment_rad", "accel_misalignment_matrix", "q_sensor_body")


IMU_MODEL = block_dtype((
    ("gyro_gain", (3, 3), np.float64, "body rate -> sensor-frame rate: scale · misalignment · mount"),
    ("accel_gain", (3, 3), np.float64, "body specific force -> sensor frame, the same for the accelerometer"),
    *count_rows("gyro", "GYRO wx/wy/wz (rad/s)"),
    *count_rows("accel", "ACCEL ax/ay/az (m/s²)"),
))
IMU_DATA = block_dtype((
    ("gyro_row", (), np.int64, "next unused row of the gyro's pre-drawn errors"),
    ("accel_row", (), np.int64, "next unused row of the accelerometer's"),
))
IMU_COUNTS = block_dtype((
    ("w", (3,), np.int64, "GYRO wx, wy, wz"),
    ("a", (3,), np.int64, "ACCEL ax, ay, az"),
    ("saturated", (), np.int64, "1: either triad clamped"),
))


@njit(cache=True)
def imu_sample_kernel(model, data, w_body_radps, f_ng_body_mps2, gyro_rand, accel_rand, available, out):
    """One IMU sample: body rate and specific force in, GYRO and ACCEL counts out (zero
    when not ``available``); each triad consumes its row of pre-drawn errors either way."""
    m = model[0]
    d = data[0]
    o = out[0]
    w_sensor_radps = np.empty(3)
    f_sensor_mps2 = np.empty(3)
    d.gyro_row = measure_into(m.gyro_gain, w_body_radps, gyro_rand, d.gyro_row, w_sensor_radps)
    d.accel_row = measure_into(m.accel_gain, f_ng_body_mps2, accel_rand, d.accel_row, f_sensor_mps2)
    if available:
        sat_g = quantise_into(w_sensor_radps, m.gyro_lsb, m.gyro_lo, m.gyro_hi, o.w)
        sat_a = quantise_into(f_sensor_mps2, m.accel_lsb, m.accel_lo, m.accel_hi, o.a)
        o.saturated = 1 if (sat_g or sat_a) else 0
    else:
        o.w[:] = 0
        o.a[:] = 0
        o.saturated = 0


def _triad_errors(params: dict, keys: MappingProxyType, prefix: str, r_sensor_body: np.ndarray,
                  dt_s: float) -> ChannelErrorSpec:
    b = np.asarray(params.get(keys["bias_instability"], 0.0), dtype=float)
    return make_error_spec(
        3, dt_s,
        gain=misalignment_dcm(params, prefix) @ r_sensor_body,
        scale=params.get(keys["scale"], 0.0),
        bias=params.get(keys["bias"], 0.0),
        turn_on_sigma=params.get(keys["turn_on_bias_sigma"], 0.0),
        noise_sigma=np.asarray(params.get(keys["white_density"], 0.0), dtype=float) / np.sqrt(dt_s),
        gm_sigma=gm_sigma_for_bias_instability(b),
        gm_tau_s=params.get(keys["bias_corr_time_s"], np.inf),
        rw_density=params.get(keys["rw_density"], 0.0))


@dataclass(frozen=True)
class ImuSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    gyro: ChannelErrorSpec     # body rate (rad/s) -> sensor-frame rate (rad/s)
    accel: ChannelErrorSpec    # body specific force (m/s²) -> sensor-frame specific force (m/s²)


def imu_model(spec: ImuSpec) -> np.ndarray:
    """The frozen model block of an IMU spec."""
    model = new_block(IMU_MODEL)
    model["gyro_gain"] = spec.gyro.gain
    model["accel_gain"] = spec.accel.gain
    fill_count(model, "gyro", GYRO_FIELD)
    fill_count(model, "accel", ACCEL_FIELD)
    return freeze(model)


class Imu(Sensor):
    device_class = "imu"
    cursor_fields = {"gyro": "gyro_row", "accel": "accel_row"}

    def __init__(self, spec: ImuSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.gyro_err = make_error_state(spec.gyro, self.rng("gyro_noise"), self.rng("gyro_init"))
        self.accel_err = make_error_state(spec.accel, self.rng("accel_noise"), self.rng("accel_init"))
        self.model = imu_model(spec)
        self.data = new_block(IMU_DATA)
        self.out = new_block(IMU_COUNTS)
        self._bind_blocks()
        # load (or compile) the kernel now, on scratch blocks, not at the first sample inside a tick loop
        z = np.zeros(3)
        imu_sample_kernel(self.model, new_block(IMU_DATA), z, z, np.zeros((1, 3)), np.zeros((1, 3)), False,
                          new_block(IMU_COUNTS))

    @classmethod
    def from_params(cls, name: str, params: dict, tick_us: int, run_seed: int) -> Imu:
        check_params(cls.device_class, params, _PARAMS)
        timing, availability = common_from_params(params, tick_us)
        r_sensor_body = dcm_from_quat(params.get("q_sensor_body", (1.0, 0.0, 0.0, 0.0)))
        spec = ImuSpec(name, timing, availability,
                       gyro=_triad_errors(params, _GYRO_KEYS, "gyro_", r_sensor_body, timing.dt_s),
                       accel=_triad_errors(params, _ACCEL_KEYS, "accel_", r_sensor_body, timing.dt_s))
        return cls(spec, run_seed)

    def _error_states(self) -> dict:
        return {"gyro": self.gyro_err, "accel": self.accel_err}

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        ensure_block(self.spec.gyro, self.gyro_err)
        ensure_block(self.spec.accel, self.accel_err)
        imu_sample_kernel(self.model, self.data, truth.w_body_radps, truth.f_ng_body_mps2,
                          self.gyro_err.block_total, self.accel_err.block_total, available, self.out)
        wx, wy, wz, ax, ay, az, saturated = self.out_counts.tolist()
        return [
            ("GYRO", {"wx": wx, "wy": wy, "wz": wz, "valid": int(available), "saturated": saturated, **trailer}),
            ("ACCEL", {"ax": ax, "ay": ay, "az": az, "seq": trailer["seq"]}),
        ]
