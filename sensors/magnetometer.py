"""Three-axis magnetometer emulator (CAN message MAG).

Takes the truth geomagnetic field in the body frame (``TruthSample.b_body_nT``), adds
the spacecraft's own fields at the sensor (a bias proportional to the magnetorquer
dipole, as the driver `sensors.mtq_driver` applies it, and one proportional to each
wheel's motor torque, a proxy of its current), turns it into the sensor frame
(mounting ``q_sensor_body`` and axis misalignment), applies scale factor, bias, drift
and white noise, and quantises to the 4 nT LSB of a 16-bit signed signal (±131 µT),
flagging saturation. One sample is `mag_sample_kernel` over the model block
(`mag_model_dtype`: gain, disturbance matrices, quantisation) and the data block
(`MAG_DATA`: the error cursor and the rods' dipole the driver last set).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import (ChannelErrorSpec, CountField, ensure_block, make_error_spec, make_error_state, measure_into,
                     quantise_into)
from .frames import dcm_from_quat, misalignment_dcm
from .kernels import block_dtype, count_rows, fill_count, freeze, new_block

MAG_FIELD = CountField(lsb=4.0, bits=16, signed=True)  # MAG.bx/by/bz: i16, factor 4 nT

_PARAMS = ("noise_nT", "bias_nT", "turn_on_bias_sigma_nT", "gm_sigma_nT", "gm_tau_s", "rw_nT_per_sqrt_s", "scale",
           "misalignment_rad", "misalignment_matrix", "q_sensor_body", "dipole_nT_per_Am2", "wheel_nT_per_Nm")


MAG_DATA = block_dtype((
    ("row", (), np.int64, "next unused row of the pre-drawn errors"),
    ("dipole_body_Am2", (3,), np.float64, "the rods' dipole, body (set by the magnetorquer driver)"),
))
MAG_COUNTS = block_dtype((
    ("b", (3,), np.int64, "MAG bx, by, bz"),
    ("saturated", (), np.int64, "1: a value was clamped"),
))


def mag_model_dtype(n_wheels: int) -> np.dtype:
    """Model block of a magnetometer disturbed by `n_wheels` wheels (sized per device:
    the kernel's products take whole fields)."""
    return block_dtype((
        ("gain", (3, 3), np.float64, "body-frame field -> sensor-frame reading: scale · misalignment · mount"),
        ("dipole_nT_per_Am2", (3, 3), np.float64, "body-frame field at the sensor per A·m² of dipole"),
        ("wheel_nT_per_Nm", (3, max(n_wheels, 1)), np.float64, "body-frame field per N·m of wheel torque"),
        ("n_wheels", (), np.int64, "wheels whose torque disturbs the sensor (0: none)"),
        *count_rows("b", "MAG bx/by/bz (nT)"),
    ))


@njit(cache=True)
def mag_sample_kernel(model, data, b_body_nT, wheel_torque_Nm, rand, available, out):
    """One magnetometer sample: truth field and wheel torques in, MAG counts out (zero
    when not ``available``; the sample's row of errors is consumed either way)."""
    m = model[0]
    d = data[0]
    o = out[0]
    b = b_body_nT + np.dot(m.dipole_nT_per_Am2, d.dipole_body_Am2)
    if m.n_wheels:
        b = b + np.dot(m.wheel_nT_per_Nm, wheel_torque_Nm[:m.n_wheels])
    b_sensor_nT = np.empty(3)
    d.row = measure_into(m.gain, b, rand, d.row, b_sensor_nT)
    if available:
        o.saturated = 1 if quantise_into(b_sensor_nT, m.b_lsb, m.b_lo, m.b_hi, o.b) else 0
    else:
        o.b[:] = 0
        o.saturated = 0


@dataclass(frozen=True)
class MagnetometerSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    errors: ChannelErrorSpec          # body-frame field (nT) -> sensor-frame reading (nT)
    dipole_nT_per_Am2: np.ndarray     # (3, 3) body-frame field at the sensor per A·m² of dipole
    wheel_nT_per_Nm: np.ndarray       # (3, n_wheels) body-frame field per N·m of wheel torque


def mag_model(spec: MagnetometerSpec) -> np.ndarray:
    """The frozen model block of a magnetometer spec."""
    n_w = spec.wheel_nT_per_Nm.shape[1]
    model = new_block(mag_model_dtype(n_w))
    model["gain"] = spec.errors.gain
    model["dipole_nT_per_Am2"] = spec.dipole_nT_per_Am2
    model["wheel_nT_per_Nm"][0, :, :n_w] = spec.wheel_nT_per_Nm
    model["n_wheels"] = n_w
    fill_count(model, "b", MAG_FIELD)
    return freeze(model)


class Magnetometer(Sensor):
    device_class = "mag"
    cursor_fields = {"field": "row"}

    def __init__(self, spec: MagnetometerSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))
        self.model = mag_model(spec)
        self.data = new_block(MAG_DATA)
        self.out = new_block(MAG_COUNTS)
        self._bind_blocks()
        # load (or compile) the kernel now, on scratch blocks, not at the first sample inside a tick loop
        mag_sample_kernel(self.model, new_block(MAG_DATA), np.zeros(3), np.zeros(spec.wheel_nT_per_Nm.shape[1]),
                          np.zeros((1, 3)), False, new_block(MAG_COUNTS))

    @classmethod
    def from_params(cls, name: str, params: dict, tick_us: int, run_seed: int) -> Magnetometer:
        check_params(cls.device_class, params, _PARAMS)
        timing, availability = common_from_params(params, tick_us)
        r_sensor_body = dcm_from_quat(params.get("q_sensor_body", (1.0, 0.0, 0.0, 0.0)))
        misalign = misalignment_dcm(params)
        errors = make_error_spec(
            3, timing.dt_s, gain=misalign @ r_sensor_body, scale=params.get("scale", 0.0),
            bias=params.get("bias_nT", 0.0), turn_on_sigma=params.get("turn_on_bias_sigma_nT", 0.0),
            noise_sigma=params.get("noise_nT", 0.0), gm_sigma=params.get("gm_sigma_nT", 0.0),
            gm_tau_s=params.get("gm_tau_s", np.inf), rw_density=params.get("rw_nT_per_sqrt_s", 0.0))
        dipole = np.asarray(params.get("dipole_nT_per_Am2", np.zeros((3, 3))), dtype=float).reshape(3, 3)
        wheel = np.asarray(params.get("wheel_nT_per_Nm", np.zeros((3, 0))), dtype=float).reshape(3, -1)
        spec = MagnetometerSpec(name, timing, availability, errors, dipole, wheel)
        return cls(spec, run_seed)

    def set_dipole_Am2(self, dipole_body_Am2: np.ndarray) -> None:
        """The rods' dipole (body frame) for the sensor's disturbance field; the
        magnetorquer driver calls this with every dipole it applies."""
        self.data["dipole_body_Am2"][0] = dipole_body_Am2

    @property
    def dipole_body_Am2(self) -> np.ndarray:
        """The rods' dipole (body frame, A·m²) the sensor's disturbance field uses now (a copy)."""
        return self.data["dipole_body_Am2"][0].copy()

    def _error_states(self) -> dict:
        return {"field": self.err}

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        n_w = self.spec.wheel_nT_per_Nm.shape[1]
        if n_w and truth.wheel_torque_Nm.shape[0] < n_w:
            raise ValueError(f"{self.name}: wheel_nT_per_Nm has {n_w} wheel columns but the truth carries "
                             f"{truth.wheel_torque_Nm.shape[0]} wheel torques: give one column per wheel fitted")
        ensure_block(self.spec.errors, self.err)
        mag_sample_kernel(self.model, self.data, truth.b_body_nT, truth.wheel_torque_Nm, self.err.block_total,
                          available, self.out)
        bx, by, bz, saturated = self.out_counts.tolist()
        return [("MAG", {"bx": bx, "by": by, "bz": bz, "valid": int(available), "saturated": saturated, **trailer})]
