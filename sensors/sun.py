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
One sample of each is a compiled kernel (`css_sample_kernel`, `fss_sample_kernel`) over
the device's model block (`CSS_MODEL`, `FSS_MODEL`) and data block (its error cursor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from plant.constants import R_EQ_WGS84_M, SOLAR_FLUX_1AU_WPM2
from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import (ChannelErrorSpec, CountField, ensure_block, make_error_spec, make_error_state, measure_into,
                     quantise_into)
from .frames import dcm_from_quat, dcm_from_quat_into, misalignment_dcm
from .kernels import block_dtype, count_rows, fill_count, freeze, new_block, power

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


# the error cursor: the whole data block of either Sun sensor
SUN_DATA = block_dtype((("row", (), np.int64, "next unused row of the pre-drawn errors"),))

CSS_MODEL = block_dtype((
    ("gain", (6, 6), np.float64, "diode counts -> reported counts: scale"),
    ("normals_body", (6, 3), np.float64, "unit outward normals, body"),
    ("full_scale_counts", (), np.float64, "G: counts at flux_ref, normal incidence"),
    ("cos_fov", (), np.float64, "cosine of the field-of-view half-angle"),
    ("albedo", (), np.float64, "Earth's Bond albedo seen by the diodes (0 = off)"),
    ("r_earth_m", (), np.float64, "radius of the Earth's disc in the view factor"),
    ("view_exponent", (), np.float64, "2: the view factor (R_E/r)², a block value so the kernel calls pow"),
    ("eclipse_fraction", (), np.float64, "f_sun at or below which the device reports eclipse"),
    ("flux_ref_Wpm2", (), np.float64, "solar flux of the full-scale gain"),
    *count_rows("css", "CSS css_i (ADC counts)"),
))
CSS_COUNTS = block_dtype((
    ("css", (6,), np.int64, "CSS_A css_0..3, CSS_B css_4..5"),
    ("saturated", (), np.int64, "1: a diode clamped"),
    ("eclipse", (), np.int64, "1: f_sun at or below eclipse_fraction"),
))


@njit(cache=True)
def css_sample_kernel(model, data, sun_body_unit, sun_fraction, solar_flux_Wpm2, r_eci_m, q_ib, rand, available,
                      out):
    """One sample of the six photodiodes: Sun, albedo and attitude in, counts out (zero
    when not ``available``; the sample's row of errors is consumed either way)."""
    m = model[0]
    d = data[0]
    o = out[0]
    flux_ratio = solar_flux_Wpm2 / m.flux_ref_Wpm2
    cos_sun = np.dot(m.normals_body, sun_body_unit)
    sun_gain = m.full_scale_counts * flux_ratio * sun_fraction
    counts = np.empty(6)
    for i in range(6):
        c = cos_sun[i]
        counts[i] = sun_gain * ((c if c >= 0.0 else 0.0) if c >= m.cos_fov else 0.0)
    if m.albedo > 0.0:
        r_m = np.sqrt(np.dot(r_eci_m, r_eci_m))
        r_ib = np.empty((3, 3))
        dcm_from_quat_into(q_ib, r_ib)
        zenith_body = np.dot(r_ib.T, r_eci_m / r_m)   # v_b = q_ib* ⊗ v_i ⊗ q_ib
        sunlit_below = np.dot(sun_body_unit, zenith_body)
        if sunlit_below < 0.0:
            sunlit_below = 0.0
        cos_zenith = np.dot(m.normals_body, zenith_body)
        albedo_gain = (m.full_scale_counts * flux_ratio * m.albedo * power(m.r_earth_m / r_m, m.view_exponent)
                       * sunlit_below)
        for i in range(6):
            c = -cos_zenith[i]
            counts[i] = counts[i] + albedo_gain * (c if c >= 0.0 else 0.0)
    reading = np.empty(6)
    d.row = measure_into(m.gain, counts, rand, d.row, reading)
    for i in range(6):
        if reading[i] < 0.0:
            reading[i] = 0.0   # a photodiode cannot go negative
    o.eclipse = 1 if sun_fraction <= m.eclipse_fraction else 0
    if available:
        o.saturated = 1 if quantise_into(reading, m.css_lsb, m.css_lo, m.css_hi, o.css) else 0
    else:
        o.css[:] = 0
        o.saturated = 0


FSS_MODEL = block_dtype((
    ("gain", (2, 2), np.float64, "alpha, beta -> reported angles: scale"),
    ("r_sensor_body", (3, 3), np.float64, "mounting and misalignment, body -> sensor"),
    ("tan_fov", (), np.float64, "tangent of the per-axis field-of-view half-angle"),
    ("eclipse_fraction", (), np.float64, "f_sun at or below which the device reports eclipse"),
    ("flux_ref_Wpm2", (), np.float64, "solar flux of intensity 255 at normal incidence"),
    *count_rows("angle", "FSS alpha/beta (rad)"),
    *count_rows("intensity", "FSS intensity (counts)"),
))
FSS_COUNTS = block_dtype((
    ("angles", (2,), np.int64, "FSS alpha, beta"),
    ("intensity", (), np.int64, "FSS intensity"),
    ("valid", (), np.int64, "1: available and the Sun in the field of view"),
    ("in_fov", (), np.int64, "1: the Sun in the field of view, not eclipsed"),
    ("eclipse", (), np.int64, "1: f_sun at or below eclipse_fraction"),
))


@njit(cache=True)
def fss_sample_kernel(model, data, sun_body_unit, sun_fraction, solar_flux_Wpm2, rand, available, out):
    """One fine-Sun-sensor sample: Sun direction and flux in, FSS counts out (zero unless
    valid; the sample's row of errors is consumed either way)."""
    m = model[0]
    d = data[0]
    o = out[0]
    s = np.dot(m.r_sensor_body, sun_body_unit)
    s_x = s[0]
    s_y = s[1]
    s_z = s[2]
    angles_true_rad = np.empty(2)
    angles_true_rad[0] = math.atan2(s_x, s_z)
    angles_true_rad[1] = math.atan2(s_y, s_z)
    angles_rad = np.empty(2)
    d.row = measure_into(m.gain, angles_true_rad, rand, d.row, angles_rad)
    eclipse = sun_fraction <= m.eclipse_fraction
    in_fov = (not eclipse and s_z > 0.0
              and abs(s_x) <= m.tan_fov * s_z and abs(s_y) <= m.tan_fov * s_z)
    valid = available and in_fov
    o.eclipse = 1 if eclipse else 0
    o.in_fov = 1 if in_fov else 0
    o.valid = 1 if valid else 0
    if valid:
        quantise_into(angles_rad, m.angle_lsb, m.angle_lo, m.angle_hi, o.angles)
        intensity = np.rint(255.0 * sun_fraction * solar_flux_Wpm2 / m.flux_ref_Wpm2 * s_z)
        o.intensity = m.intensity_hi if intensity > m.intensity_hi else int(intensity)
    else:
        o.angles[:] = 0
        o.intensity = 0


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


def css_model(spec: CoarseSunSensorsSpec) -> np.ndarray:
    """The frozen model block of a coarse-Sun-sensor spec."""
    model = new_block(CSS_MODEL)
    model["gain"] = spec.errors.gain
    model["normals_body"] = spec.normals_body
    model["full_scale_counts"] = spec.full_scale_counts
    model["cos_fov"] = spec.cos_fov
    model["albedo"] = spec.albedo
    model["r_earth_m"] = R_EQ_WGS84_M
    model["view_exponent"] = 2.0
    model["eclipse_fraction"] = spec.eclipse_fraction
    model["flux_ref_Wpm2"] = spec.flux_ref_Wpm2
    fill_count(model, "css", CSS_FIELD)
    return freeze(model)


class CoarseSunSensors(Sensor):
    device_class = "css"
    cursor_fields = {"counts": "row"}

    def __init__(self, spec: CoarseSunSensorsSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))
        self.model = css_model(spec)
        self.data = new_block(SUN_DATA)
        self.out = new_block(CSS_COUNTS)
        self._bind_blocks()
        # load (or compile) the kernel now, on scratch blocks, not at the first sample inside a tick loop
        css_sample_kernel(self.model, new_block(SUN_DATA), np.array([0.0, 0.0, 1.0]), 1.0, 1.0,
                          np.array([7e6, 0.0, 0.0]), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros((1, 6)), False,
                          new_block(CSS_COUNTS))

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
        ensure_block(self.spec.errors, self.err)
        css_sample_kernel(self.model, self.data, truth.sun_body_unit, float(truth.sun_fraction),
                          float(truth.solar_flux_Wpm2), truth.r_eci_m, truth.q_ib, self.err.block_total, available,
                          self.out)
        css_0, css_1, css_2, css_3, css_4, css_5, saturated, eclipse = self.out_counts.tolist()
        status = {"valid": int(available and not eclipse), "eclipse": eclipse, "saturated": saturated, **trailer}
        return [
            ("CSS_A", {"css_0": css_0, "css_1": css_1, "css_2": css_2, "css_3": css_3, **status}),
            ("CSS_B", {"css_4": css_4, "css_5": css_5, **status}),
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


def fss_model(spec: FineSunSensorSpec) -> np.ndarray:
    """The frozen model block of a fine-Sun-sensor spec."""
    model = new_block(FSS_MODEL)
    model["gain"] = spec.errors.gain
    model["r_sensor_body"] = spec.r_sensor_body
    model["tan_fov"] = spec.tan_fov
    model["eclipse_fraction"] = spec.eclipse_fraction
    model["flux_ref_Wpm2"] = spec.flux_ref_Wpm2
    fill_count(model, "angle", FSS_ANGLE_FIELD)
    fill_count(model, "intensity", FSS_INTENSITY_FIELD)
    return freeze(model)


class FineSunSensor(Sensor):
    device_class = "fss"
    cursor_fields = {"angles": "row"}

    def __init__(self, spec: FineSunSensorSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))
        self.model = fss_model(spec)
        self.data = new_block(SUN_DATA)
        self.out = new_block(FSS_COUNTS)
        self._bind_blocks()
        # load (or compile) the kernel now, on scratch blocks, not at the first sample inside a tick loop
        fss_sample_kernel(self.model, new_block(SUN_DATA), np.array([0.0, 0.0, 1.0]), 1.0, 1.0, np.zeros((1, 2)),
                          False, new_block(FSS_COUNTS))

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
        ensure_block(self.spec.errors, self.err)
        fss_sample_kernel(self.model, self.data, truth.sun_body_unit, float(truth.sun_fraction),
                          float(truth.solar_flux_Wpm2), self.err.block_total, available, self.out)
        alpha, beta, intensity, valid, in_fov, eclipse = self.out_counts.tolist()
        return [("FSS", {"alpha": alpha, "beta": beta, "intensity": intensity,
                         "valid": valid, "in_fov": in_fov, "eclipse": eclipse, **trailer})]
