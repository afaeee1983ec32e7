"""Reaction-wheel tachometer emulator (CAN messages TACH_0 for wheels 0..2, TACH_1 for 3..5).

Reports each wheel's rate relative to the body (``TruthSample.wheel_speed_radps``) with
per-wheel scale factor, bias, optional Gauss-Markov drift and white noise (the jitter of
counting encoder or Hall edges over one sample period), quantised to the 0.05 rad/s LSB of a 16-bit signed
signal. Wheels beyond the spacecraft's count read 0 in their slot. One sample is
`tach_sample_kernel` over the model block (`tach_model_dtype`: gain, quantisation) and
the data block (`TACH_DATA`: the error cursor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import (ChannelErrorSpec, CountField, ensure_block, make_error_spec, make_error_state, measure_into,
                     quantise_into)
from .kernels import block_dtype, count_rows, fill_count, freeze, new_block

TACH_FIELD = CountField(lsb=0.05, bits=16, signed=True)  # TACH w_i: i16, factor 0.05 rad/s
MAX_WHEELS = 6

_PARAMS = ("n_wheels", "noise_radps", "bias_radps", "gm_sigma_radps", "gm_tau_s", "scale")


TACH_DATA = block_dtype((("row", (), np.int64, "next unused row of the pre-drawn errors"),))
TACH_COUNTS = block_dtype((("w", (MAX_WHEELS,), np.int64, "TACH w_0..w_5 (0 beyond n_wheels)"),))


def tach_model_dtype(n_wheels: int) -> np.dtype:
    """Model block of a tachometer set of `n_wheels` wheels (sized per device)."""
    return block_dtype((
        ("gain", (n_wheels, n_wheels), np.float64, "wheel rate -> reported rate: scale"),
        *count_rows("w", "TACH w_i (rad/s)"),
    ))


@njit(cache=True)
def tach_sample_kernel(model, data, wheel_speed_radps, rand, available, out):
    """One tachometer sample: wheel rates in, TACH counts out (zero when not
    ``available``; the sample's row of errors is consumed either way)."""
    m = model[0]
    d = data[0]
    o = out[0]
    n = m.gain.shape[0]
    speed = np.empty(n)
    d.row = measure_into(m.gain, wheel_speed_radps[:n], rand, d.row, speed)
    o.w[:] = 0
    if available:
        quantise_into(speed, m.w_lsb, m.w_lo, m.w_hi, o.w[:n])


@dataclass(frozen=True)
class TachometerSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    errors: ChannelErrorSpec   # n_wheels channels, rad/s -> rad/s
    n_wheels: int


def tach_model(spec: TachometerSpec) -> np.ndarray:
    """The frozen model block of a tachometer spec."""
    model = new_block(tach_model_dtype(spec.n_wheels))
    model["gain"] = spec.errors.gain
    fill_count(model, "w", TACH_FIELD)
    return freeze(model)


class Tachometers(Sensor):
    device_class = "tach"
    cursor_fields = {"speed": "row"}

    def __init__(self, spec: TachometerSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))
        self.model = tach_model(spec)
        self.data = new_block(TACH_DATA)
        self.out = new_block(TACH_COUNTS)
        self._bind_blocks()
        # load (or compile) the kernel now, on scratch blocks, not at the first sample inside a tick loop
        tach_sample_kernel(self.model, new_block(TACH_DATA), np.zeros(spec.n_wheels), np.zeros((1, spec.n_wheels)),
                           False, new_block(TACH_COUNTS))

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
        if truth.wheel_speed_radps.shape[0] < n:
            raise ValueError(f"{self.name}: n_wheels is {n} but the truth carries {truth.wheel_speed_radps.shape[0]} "
                             f"wheel speeds: set n_wheels to the wheels fitted")
        ensure_block(self.spec.errors, self.err)
        tach_sample_kernel(self.model, self.data, truth.wheel_speed_radps, self.err.block_total, available, self.out)
        counts = self.out_counts.tolist()
        status = {"valid": int(available), **trailer}
        frames = [("TACH_0", {"w_0": counts[0], "w_1": counts[1], "w_2": counts[2], **status})]
        if n > 3:
            frames.append(("TACH_1", {"w_3": counts[3], "w_4": counts[4], "w_5": counts[5], **status}))
        return frames
