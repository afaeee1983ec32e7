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
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import (ChannelErrorSpec, CountField, gm_sigma_for_bias_instability, make_error_spec, make_error_state,
                     measure, to_counts)
from .frames import dcm_from_quat, misalignment_dcm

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


class Imu(Sensor):
    device_class = "imu"

    def __init__(self, spec: ImuSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.gyro_err = make_error_state(spec.gyro, self.rng("gyro_noise"), self.rng("gyro_init"))
        self.accel_err = make_error_state(spec.accel, self.rng("accel_noise"), self.rng("accel_init"))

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
        w_sensor_radps = measure(self.spec.gyro, self.gyro_err, truth.w_body_radps)
        f_sensor_mps2 = measure(self.spec.accel, self.accel_err, truth.f_ng_body_mps2)
        if available:
            (wx, wy, wz), sat_g = to_counts(w_sensor_radps, GYRO_FIELD)
            (ax, ay, az), sat_a = to_counts(f_sensor_mps2, ACCEL_FIELD)
        else:
            wx = wy = wz = ax = ay = az = 0
            sat_g = sat_a = False
        return [
            ("GYRO", {"wx": wx, "wy": wy, "wz": wz, "valid": int(available),
                      "saturated": int(sat_g or sat_a), **trailer}),
            ("ACCEL", {"ax": ax, "ay": ay, "az": az, "seq": trailer["seq"]}),
        ]
