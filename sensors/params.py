"""Named parameter sets of the emulated devices: seed-thesis values and datasheet-like parts.

``PARAMETER_SETS[device_class][set_name]`` is a plain dict of parameters in SI units
(the key names carry the unit), the same keys a scenario may override. Each device
class has the seed theses' values and at least one set shaped like a commercial
CubeSat part; the "_class" sets are representative of a part of that kind, not a
copy of one datasheet. ``DEFAULT_SETS`` names the set used when a config gives none.
Datasheet units are converted here, once, with the constants below.
"""

from __future__ import annotations

import copy
import math
from types import MappingProxyType

from plant.spacecraft import shown

DEG = math.pi / 180.0
DEG_PER_SQRT_H = DEG / 60.0          # ARW: 1 °/√h = (π/180)/60 rad/√s
DEG_PER_H = DEG / 3600.0             # rate: 1 °/h in rad/s
MICRO_G = 9.80665e-6                 # 1 µg in m/s² (standard gravity, CGPM 1901)

_GPS = {
    # Seed thesis 000 (§4.5, B5.4; extract-000 §4): SGR-05U RMS errors 12.35 m and 0.154 m/s
    # are magnitudes, so the per-axis σ is value/√3 (the initial-error convention of
    # the thesis, confirmed by the extract's EKF reproduction). 1 Hz.
    "sgr05u": {"rate_hz": 1.0, "pos_noise_m": 12.35 / math.sqrt(3.0), "vel_noise_mps": 0.154 / math.sqrt(3.0)},
    # Seed thesis 001 (§2.9 of extract-001): "perfect GPS measurement at one second intervals".
    "ideal": {"rate_hz": 1.0},
    # A modern dual-frequency CubeSat receiver: ~1.5 m and 0.05 m/s per axis, most of the
    # position error slowly correlated (ionosphere-free solution wander, τ ≈ 5 min):
    # sqrt(0.5² + 1.41²) ≈ 1.5 m.
    "dual_freq_class": {"rate_hz": 1.0, "pos_noise_m": 0.5, "pos_gm_sigma_m": 1.41, "pos_gm_tau_s": 300.0,
                        "vel_noise_mps": 0.05, "ttff_s": 0.0},
}

_MAG = {
    # Seed thesis 001 §6.1.3 (extract-001 §4): σ_mag = 1667 nT, applied per axis, 10 Hz.
    "seed001_noisy": {"rate_hz": 10.0, "noise_nT": 1667.0},
    "seed001_ideal": {"rate_hz": 10.0},
    # An RM3100-class magneto-inductive part: ~15 nT noise at ~10 Hz output, small
    # residual offset after calibration, 0.2 % scale, 1 mrad axis non-orthogonality.
    "rm3100_class": {"rate_hz": 10.0, "noise_nT": 15.0, "bias_nT": [40.0, -25.0, 30.0], "scale": 0.002,
                     "misalignment_rad": [1e-3, -1e-3, 0.5e-3]},
}

# Full-scale gain of the coarse photodiodes: 3500 counts at 1 au, normal incidence,
# leaving headroom below 4095 for albedo and the solar flux at perihelion (+3.4 %).
_CSS_FULL_SCALE = 3500.0

_CSS = {
    # Seed thesis 001 §6.1.3: σ_sun = 1°. On a cosine pair the per-axis direction error is
    # √2·σ_counts/G rad, so σ_counts = G·(1°)/√2 ≈ 43 counts gives 1° per axis.
    "seed001": {"rate_hz": 10.0, "full_scale_counts": _CSS_FULL_SCALE,
                "noise_counts": _CSS_FULL_SCALE * DEG / math.sqrt(2.0)},
    "ideal": {"rate_hz": 10.0, "full_scale_counts": _CSS_FULL_SCALE},
    # Bare cosine photodiodes with a 12-bit ADC: a few counts of noise, 1 % gain spread,
    # Earth albedo 0.3 seen by the nadir-facing diodes.
    "photodiode_class": {"rate_hz": 10.0, "full_scale_counts": _CSS_FULL_SCALE, "noise_counts": 3.0,
                         "scale": [0.01, -0.008, 0.005, -0.012, 0.009, -0.004], "albedo": 0.3},
}

_FSS = {
    # Seed thesis 001 §6.1.3: σ_sun = 1° (per axis), field of view ±60°.
    "seed001": {"rate_hz": 10.0, "noise_rad": 1.0 * DEG, "fov_half_angle_rad": 60.0 * DEG},
    "ideal": {"rate_hz": 10.0, "fov_half_angle_rad": 60.0 * DEG},
    # A two-axis digital fine sun sensor, ±60°: 0.1° noise, 0.05° residual bias.
    "digital_60deg_class": {"rate_hz": 10.0, "noise_rad": 0.1 * DEG, "bias_rad": [0.05 * DEG, -0.03 * DEG],
                            "fov_half_angle_rad": 60.0 * DEG},
}

_IMU = {
    # Seed thesis 001 (extract-001 §2.9): the gyro is effectively perfect, no accelerometer
    # model; only quantisation and range remain.
    "seed001_ideal": {"rate_hz": 10.0},
    # An ADIS16505-class MEMS gyro (ARW 0.1 °/√h, bias instability 2 °/h, correlation time
    # taken as 100 s, 0.1 % scale, 1 mrad misalignment) with a precision accelerometer
    # (1 µg/√Hz white noise, 1 µg bias instability over 300 s) able to see LEO drag.
    "adis16505_class": {
        "rate_hz": 10.0,
        "gyro_arw_rad_per_sqrt_s": 0.1 * DEG_PER_SQRT_H,
        "gyro_bias_instability_radps": 2.0 * DEG_PER_H,
        "gyro_bias_corr_time_s": 100.0,
        "gyro_scale": 1e-3,
        "gyro_misalignment_rad": [1e-3, -0.5e-3, 0.8e-3],
        "accel_vrw_mps_per_sqrt_s": 1.0 * MICRO_G,
        "accel_bias_instability_mps2": 1.0 * MICRO_G,
        "accel_bias_corr_time_s": 300.0,
        "accel_scale": 1e-3,
    },
}

_TACH = {
    "ideal": {"rate_hz": 10.0, "n_wheels": 3},
    # Hall-sensor commutation counting over 0.1 s: ~0.1 rad/s jitter, 0.1 % scale.
    "hall_class": {"rate_hz": 10.0, "n_wheels": 3, "noise_radps": 0.1, "scale": 1e-3},
}

def _frozen(sets: dict) -> MappingProxyType:
    """Read-only view of a table of parameter sets (lists become tuples)."""
    def freeze_value(v):
        return tuple(freeze_value(x) for x in v) if isinstance(v, list) else v
    return MappingProxyType({name: MappingProxyType({k: freeze_value(v) for k, v in p.items()})
                             for name, p in sets.items()})


PARAMETER_SETS = MappingProxyType({
    "gps": _frozen(_GPS),
    "mag": _frozen(_MAG),
    "css": _frozen(_CSS),
    "fss": _frozen(_FSS),
    "imu": _frozen(_IMU),
    "tach": _frozen(_TACH),
})

DEFAULT_SETS = MappingProxyType({
    "gps": "sgr05u",
    "mag": "seed001_noisy",
    "css": "seed001",
    "fss": "seed001",
    "imu": "adis16505_class",
    "tach": "hall_class",
})


class ParamsError(ValueError):
    """A parameter value a device cannot use; ``device_class`` and ``key`` name it."""

    def __init__(self, device_class: str, key: str, message: str):
        super().__init__(f"{device_class}: {key}: {message}")
        self.device_class, self.key, self.message = device_class, key, message


# Sign rules by key name (the unit is in the name): noise, sigma, random walk, time
# constant and full-scale values are magnitudes; fractions and the albedo lie in [0, 1].
_NON_NEGATIVE = ("noise", "sigma", "arw", "vrw", "rw_", "instability", "ttff_s", "phase_ticks", "latency_ticks")
# a rate, a full scale, a field of view, a time constant or a reference flux of zero
# means nothing (and divides by zero downstream): strictly positive
_POSITIVE = ("rate_hz", "full_scale", "fov_half_angle_rad", "_tau_s", "corr_time_s", "flux_ref")
_UNIT_INTERVAL = ("dropout_frac", "albedo", "eclipse_fraction")
# No parameter of a CubeSat part is 1e15 in its SI unit: such a value is a unit slip.
_MAX_MAGNITUDE = 1.0e15




def _numbers(value, key: str, device_class: str) -> list[float]:
    """Every number of a value (a number or nested lists of numbers), each finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float, list, tuple)):
        raise ParamsError(device_class, key, f"expected a number or a list of numbers, got "
                                             f"{type(value).__name__} {shown(value)}")
    if isinstance(value, (list, tuple)):
        return [x for item in value for x in _numbers(item, key, device_class)]
    if abs(value) > _MAX_MAGNITUDE or not math.isfinite(value):  # abs first: a huge int has no float
        raise ParamsError(device_class, key, f"{shown(value)} is not a finite number of sensible size — expected a "
                                             f"finite number within +-{_MAX_MAGNITUDE:g} (SI, the unit in the name)")
    return [float(value)]


def _shape(value) -> tuple:
    if isinstance(value, (list, tuple)):
        inner = {_shape(v) for v in value}
        return (len(value),) + (inner.pop() if len(inner) == 1 else ("ragged",))
    return ()


def _shape_in_sets(device_class: str, key: str) -> tuple | None:
    """The shape a parameter has in the device's parameter sets (None: in no set)."""
    for params in PARAMETER_SETS.get(device_class, {}).values():
        if key in params:
            return _shape(params[key])
    return None


def check_values(device_class: str, params: dict) -> None:
    """Refuse values a device cannot use, naming the key: not a number, NaN or infinite,
    a negative magnitude, a zero rate or time constant, a fraction outside [0, 1], a
    shape other than the parameter sets give it. Values are only read, never changed."""
    for key, value in params.items():
        numbers = _numbers(value, key, device_class)
        if key == "rate_hz" and not (len(numbers) == 1 and numbers[0] > 0.0):
            raise ParamsError(device_class, key, f"{shown(value)} — expected one rate > 0 Hz")
        if key == "n_wheels" and not (isinstance(value, int) and 1 <= value <= 6):
            raise ParamsError(device_class, key, f"{shown(value)} — expected an integer 1..6 (the tachometer "
                                                 "frames carry six wheels)")
        if any(word in key for word in _NON_NEGATIVE) and min(numbers, default=0.0) < 0.0:
            raise ParamsError(device_class, key, f"{shown(value)} is negative — expected values >= 0")
        if any(word in key for word in _POSITIVE) and min(numbers, default=1.0) <= 0.0:
            raise ParamsError(device_class, key, f"{shown(value)} — expected values > 0")
        if key == "q_sensor_body" and not (len(numbers) == 4 and abs(math.sqrt(sum(x * x for x in numbers)) - 1.0)
                                            <= 1e-3):
            raise ParamsError(device_class, key, f"{shown(value)} — expected a unit quaternion [w, x, y, z] (norm "
                                                 "within 1e-3 of 1), the mounting of the sensor in the body")
        if key in ("normals_body",) and not all(any(x != 0.0 for x in _numbers(row, key, device_class))
                                                 for row in (value if isinstance(value, (list, tuple)) else [value])):
            raise ParamsError(device_class, key, f"{shown(value)} — expected non-zero normal vectors")
        shape = _shape_in_sets(device_class, key)
        if shape is not None and _shape(value) != shape:
            wanted = "one number" if shape == () else f"a list of {shape[0]} numbers" if len(shape) == 1 \
                else f"a {' x '.join(map(str, shape))} table of numbers"
            raise ParamsError(device_class, key, f"{shown(value)} has the wrong shape — expected {wanted}, as in "
                                                 f"the {device_class} parameter sets")
        if key in _UNIT_INTERVAL and not all(0.0 <= x <= 1.0 for x in numbers):
            raise ParamsError(device_class, key, f"{shown(value)} — expected values in [0, 1]")


def resolve_params(device_class: str, set_name: str | None = None, overrides: dict | None = None) -> dict:
    """A fresh parameter dict: the named set (default set if None) updated by overrides.

    Raises KeyError for an unknown class or set, ParamsError (a ValueError) for an
    override the device cannot use."""
    if device_class not in PARAMETER_SETS:
        raise KeyError(f"no device class {device_class!r}; known: {sorted(PARAMETER_SETS)}")
    sets = PARAMETER_SETS[device_class]
    name = DEFAULT_SETS[device_class] if set_name is None else set_name
    if name not in sets:
        raise KeyError(f"{device_class}: no parameter set {name!r}; known: {sorted(sets)}")
    check_values(device_class, dict(overrides or {}))
    params = copy.deepcopy(dict(sets[name]))
    params.update(copy.deepcopy(overrides or {}))
    return params
