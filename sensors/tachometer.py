"""Reaction-wheel tachometer emulator (CAN messages TACH_0 for wheels 0..2, TACH_1 for 3..5).

Reports each wheel's rate relative to the body (``TruthSample.wheel_speed_radps``) with
per-wheel scale factor, bias, optional Gauss-Markov drift and white noise (the jitter of
counting encoder or Hall edges over one sample period), quantised to the 0.05 rad/s LSB of a 16-bit signed
signal. Wheels beyond the spacecraft's count read 0 in their slot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import ChannelErrorSpec, CountField, make_error_spec, make_error_state, measure, to_counts

TACH_FIELD = CountField(lsb=0.05, bits=16, signed=True)  # TACH w_i: i16, factor 0.05 rad/s
MAX_WHEELS = 6

_PARAMS = ("n_wheels", "noise_radps", "bias_radps", "gm_sigma_radps", "gm_tau_s", "scale")


@dataclass(frozen=True)
class TachometerSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    errors: ChannelErrorSpec   # n_wheels channels, rad/s -> rad/s
    n_wheels: int


class Tachometers(Sensor):
    device_class = "tach"

    def __init__(self, spec: TachometerSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))

    @classmethod
    def from_params(cls, name: str, params: dict, tick_us: int, run_seed: int) -> Tachometers:
        check_params(cls.device_class, params, _PARAMS)
        timing, availability = common_from_params(params, tick_us)
        n = int(params.get("n_wheels", 3))
        if not 1 <= n <= MAX_WHEELS:
            raise ValueError(f"tachometer: n_wheels must be 1..{MAX_WHEELS}")
        errors = make_error_spec(n, timing.dt_s, scale=params.get("scale", 0.0), bias=params.get("bias_radps", 0.0),
                                 noise_sigma=params.get("noise_radps", 0.0), gm_sigma=params.get("gm_sigma_radps", 0.0),
                                 gm_tau_s=params.get("gm_tau_s", np.inf))
        return cls(TachometerSpec(name, timing, availability, errors, n), run_seed)

    def _error_states(self) -> dict:
        return {"speed": self.err}

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        n = self.spec.n_wheels
        speed = measure(self.spec.errors, self.err, truth.wheel_speed_radps[:n])
        counts = to_counts(speed, TACH_FIELD)[0] if available else [0] * n
        counts = counts + [0] * (MAX_WHEELS - n)
        status = {"valid": int(available), **trailer}
        frames = [("TACH_0", {"w_0": counts[0], "w_1": counts[1], "w_2": counts[2], **status})]
        if n > 3:
            frames.append(("TACH_1", {"w_3": counts[3], "w_4": counts[4], "w_5": counts[5], **status}))
        return frames
