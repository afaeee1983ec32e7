"""Sun sensor emulators: six coarse cosine photodiodes (CSS_A, CSS_B) and a two-axis
fine sun sensor (FSS).

Coarse sun sensors: each photodiode with outward normal n_i (body frame) reads
    counts_i = G · (Φ/Φ_ref) · f_sun · max(n_i·ŝ, 0)      (zero outside its field of view)
             + G · (Φ/Φ_ref) · a (R_E/r)² max(ŝ·r̂, 0) · max(n_i·(−r̂), 0)   (optional albedo)
with G the full-scale gain (counts at Φ_ref, normal incidence), Φ the solar flux at the
spacecraft, f_sun the visible fraction of the solar disc (penumbra), ŝ the Sun direction
and r̂ the zenith, both in body. The albedo term is a first-order model: the Earth a
Lambertian disc of albedo a (0.3 typical) seen at nadir, with the view factor (R_E/r)² of
a sphere from a plate facing its centre, lit as the cosine of the solar zenith angle at
the sub-satellite point (dark when that point is in night); it is not a reflectivity map.
Readings go through a per-channel error model and a 12-bit ADC (0..4095, saturation
flagged).

Fine sun sensor: the Sun direction in the sensor frame (boresight +z) gives
alpha = atan2(s_x, s_z), beta = atan2(s_y, s_z) (CAN table definition), with angle
noise, bias and scale per axis, quantised to 0.005°; the Sun is in the field of view
when s_z > 0 and |alpha|, |beta| are within the half-angle. Intensity 255 = full Sun at
normal incidence.

Both report the eclipse flag (and valid = 0) when f_sun is at or below ``eclipse_fraction``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant.constants import R_EQ_WGS84_M, SOLAR_FLUX_1AU_WPM2
from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import ChannelErrorSpec, CountField, make_error_spec, make_error_state, measure, to_counts
from .frames import dcm_from_quat, misalignment_dcm

CSS_FIELD = CountField(lsb=1.0, bits=12, signed=False)               # CSS_A/B css_i: u12 ADC counts
FSS_ANGLE_FIELD = CountField(lsb=np.deg2rad(0.005), bits=16, signed=True)  # FSS alpha/beta: i16, 0.005°
FSS_INTENSITY_FIELD = CountField(lsb=1.0, bits=8, signed=False)           # FSS intensity: u8 counts, 255 = full Sun

# css_0..css_5 face +x, −x, +y, −y, +z, −z.
CSS_DEFAULT_NORMALS_BODY = ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0),
                            (0.0, 0.0, -1.0))

_CSS_PARAMS = ("normals_body", "q_sensor_body", "full_scale_counts", "fov_half_angle_rad", "noise_counts",
               "bias_counts", "turn_on_bias_sigma_counts", "gm_sigma_counts", "gm_tau_s", "scale", "albedo",
               "eclipse_fraction", "flux_ref_Wpm2")
_FSS_PARAMS = ("q_sensor_body", "misalignment_rad", "misalignment_matrix", "fov_half_angle_rad", "noise_rad",
               "bias_rad", "turn_on_bias_sigma_rad", "gm_sigma_rad", "gm_tau_s", "scale", "eclipse_fraction",
               "flux_ref_Wpm2")


def _inertial_to_body(q_ib: np.ndarray, v_i: np.ndarray) -> np.ndarray:
    """v_b = q_ib* ⊗ v_i ⊗ q_ib (inverse of the body -> inertial rotation)."""
    return dcm_from_quat(q_ib).T @ v_i


@dataclass(frozen=True)
class CoarseSunSensorsSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    errors: ChannelErrorSpec       # 6 channels, counts -> counts
    normals_body: np.ndarray       # (6, 3) unit outward normals
    full_scale_counts: float       # G: counts at flux_ref, normal incidence
    cos_fov: float                 # cosine of the field-of-view half-angle
    albedo: float                  # Earth's Bond albedo seen by the diodes (0 = off)
    eclipse_fraction: float
    flux_ref_Wpm2: float


class CoarseSunSensors(Sensor):
    device_class = "css"

    def __init__(self, spec: CoarseSunSensorsSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))

    @classmethod
    def from_params(cls, name: str, params: dict, tick_us: int, run_seed: int) -> CoarseSunSensors:
        check_params(cls.device_class, params, _CSS_PARAMS)
        timing, availability = common_from_params(params, tick_us)
        normals = np.asarray(params.get("normals_body", CSS_DEFAULT_NORMALS_BODY), dtype=float).reshape(6, 3)
        normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
        # A mount rotates the whole set: normals are then given in the assembly's frame,
        # n_body = R_sensor_body^T n_sensor (row vectors: n_sensor R).
        normals = normals @ dcm_from_quat(params.get("q_sensor_body", (1.0, 0.0, 0.0, 0.0)))
        errors = make_error_spec(
            6, timing.dt_s, scale=params.get("scale", 0.0), bias=params.get("bias_counts", 0.0),
            turn_on_sigma=params.get("turn_on_bias_sigma_counts", 0.0), noise_sigma=params.get("noise_counts", 0.0),
            gm_sigma=params.get("gm_sigma_counts", 0.0), gm_tau_s=params.get("gm_tau_s", np.inf))
        spec = CoarseSunSensorsSpec(
            name, timing, availability, errors, normals,
            full_scale_counts=float(params.get("full_scale_counts", 3500.0)),
            cos_fov=float(np.cos(params.get("fov_half_angle_rad", np.pi / 2))),
            albedo=float(params.get("albedo", 0.0)),
            eclipse_fraction=float(params.get("eclipse_fraction", 0.0)),
            flux_ref_Wpm2=float(params.get("flux_ref_Wpm2", SOLAR_FLUX_1AU_WPM2)))
        return cls(spec, run_seed)

    def _error_states(self) -> dict:
        return {"counts": self.err}

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        spec = self.spec
        flux_ratio = truth.solar_flux_Wpm2 / spec.flux_ref_Wpm2
        cos_sun = spec.normals_body @ truth.sun_body_unit
        lit = np.where(cos_sun >= spec.cos_fov, np.maximum(cos_sun, 0.0), 0.0)
        counts = spec.full_scale_counts * flux_ratio * truth.sun_fraction * lit
        if spec.albedo > 0.0:
            r_m = float(np.linalg.norm(truth.r_eci_m))
            zenith_body = _inertial_to_body(truth.q_ib, truth.r_eci_m / r_m)
            sunlit_below = max(float(truth.sun_body_unit @ zenith_body), 0.0)
            cos_nadir = np.maximum(-(spec.normals_body @ zenith_body), 0.0)
            counts = counts + (spec.full_scale_counts * flux_ratio * spec.albedo * (R_EQ_WGS84_M / r_m) ** 2
                               * sunlit_below) * cos_nadir
        reading = np.maximum(measure(spec.errors, self.err, counts), 0.0)  # a photodiode cannot go negative
        eclipse = truth.sun_fraction <= spec.eclipse_fraction
        if available:
            css, saturated = to_counts(reading, CSS_FIELD)
        else:
            css, saturated = [0] * 6, False
        valid = int(available and not eclipse)
        status = {"valid": valid, "eclipse": int(eclipse), "saturated": int(saturated), **trailer}
        return [
            ("CSS_A", {"css_0": css[0], "css_1": css[1], "css_2": css[2], "css_3": css[3], **status}),
            ("CSS_B", {"css_4": css[4], "css_5": css[5], **status}),
        ]


@dataclass(frozen=True)
class FineSunSensorSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    errors: ChannelErrorSpec       # 2 channels: alpha, beta (rad)
    r_sensor_body: np.ndarray      # (3, 3) mounting and misalignment, body -> sensor
    tan_fov: float                 # tangent of the per-axis field-of-view half-angle
    eclipse_fraction: float
    flux_ref_Wpm2: float


class FineSunSensor(Sensor):
    device_class = "fss"

    def __init__(self, spec: FineSunSensorSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))

    @classmethod
    def from_params(cls, name: str, params: dict, tick_us: int, run_seed: int) -> FineSunSensor:
        check_params(cls.device_class, params, _FSS_PARAMS)
        timing, availability = common_from_params(params, tick_us)
        r_sensor_body = (misalignment_dcm(params) @ dcm_from_quat(params.get("q_sensor_body", (1.0, 0.0, 0.0, 0.0))))
        errors = make_error_spec(
            2, timing.dt_s, scale=params.get("scale", 0.0), bias=params.get("bias_rad", 0.0),
            turn_on_sigma=params.get("turn_on_bias_sigma_rad", 0.0), noise_sigma=params.get("noise_rad", 0.0),
            gm_sigma=params.get("gm_sigma_rad", 0.0), gm_tau_s=params.get("gm_tau_s", np.inf))
        spec = FineSunSensorSpec(
            name, timing, availability, errors, r_sensor_body,
            tan_fov=float(np.tan(params.get("fov_half_angle_rad", np.deg2rad(60.0)))),
            eclipse_fraction=float(params.get("eclipse_fraction", 0.0)),
            flux_ref_Wpm2=float(params.get("flux_ref_Wpm2", SOLAR_FLUX_1AU_WPM2)))
        return cls(spec, run_seed)

    def _error_states(self) -> dict:
        return {"angles": self.err}

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        spec = self.spec
        s_x, s_y, s_z = (spec.r_sensor_body @ truth.sun_body_unit).tolist()
        angles_rad = measure(spec.errors, self.err, np.array([math.atan2(s_x, s_z), math.atan2(s_y, s_z)]))
        eclipse = truth.sun_fraction <= spec.eclipse_fraction
        in_fov = (not eclipse and s_z > 0.0
                  and abs(s_x) <= spec.tan_fov * s_z and abs(s_y) <= spec.tan_fov * s_z)
        valid = available and in_fov
        if valid:
            (alpha, beta), _ = to_counts(angles_rad, FSS_ANGLE_FIELD)
            intensity_counts = 255.0 * truth.sun_fraction * truth.solar_flux_Wpm2 / spec.flux_ref_Wpm2 * s_z
            intensity = min(round(intensity_counts), FSS_INTENSITY_FIELD.hi)
        else:
            alpha = beta = intensity = 0
        return [("FSS", {"alpha": alpha, "beta": beta, "intensity": intensity,
                         "valid": int(valid), "in_fov": int(in_fov), "eclipse": int(eclipse), **trailer})]
