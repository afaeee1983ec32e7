"""Three-axis magnetometer emulator (CAN message MAG).

Takes the truth geomagnetic field in the body frame (``TruthSample.b_body_nT``), adds
the spacecraft's own fields at the sensor (a bias proportional to the magnetorquer
dipole, as the driver `sensors.mtq_driver` applies it, and one proportional to each
wheel's motor torque, a proxy of its current), turns it into the sensor frame
(mounting ``q_sensor_body`` and axis misalignment), applies scale factor, bias, drift
and white noise, and quantises to the 4 nT LSB of a 16-bit signed signal (±131 µT),
flagging saturation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import ChannelErrorSpec, CountField, make_error_spec, make_error_state, measure, to_counts
from .frames import dcm_from_quat, misalignment_dcm

MAG_FIELD = CountField(lsb=4.0, bits=16, signed=True)  # MAG.bx/by/bz: i16, factor 4 nT

_PARAMS = ("noise_nT", "bias_nT", "turn_on_bias_sigma_nT", "gm_sigma_nT", "gm_tau_s", "rw_nT_per_sqrt_s", "scale",
           "misalignment_rad", "misalignment_matrix", "q_sensor_body", "dipole_nT_per_Am2", "wheel_nT_per_Nm")


@dataclass(frozen=True)
class MagnetometerSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    errors: ChannelErrorSpec          # body-frame field (nT) -> sensor-frame reading (nT)
    dipole_nT_per_Am2: np.ndarray     # (3, 3) body-frame field at the sensor per A·m² of dipole
    wheel_nT_per_Nm: np.ndarray       # (3, n_wheels) body-frame field per N·m of wheel torque


class Magnetometer(Sensor):
    device_class = "mag"

    def __init__(self, spec: MagnetometerSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))
        self.dipole_body_Am2 = np.zeros(3)  # the rods' dipole, set by the magnetorquer driver (sensors.mtq_driver)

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
        self.dipole_body_Am2 = np.asarray(dipole_body_Am2, dtype=float).copy()

    def _error_states(self) -> dict:
        return {"field": self.err}

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        spec = self.spec
        b_body_nT = truth.b_body_nT + spec.dipole_nT_per_Am2 @ self.dipole_body_Am2
        n_w = spec.wheel_nT_per_Nm.shape[1]
        if n_w:
            b_body_nT = b_body_nT + spec.wheel_nT_per_Nm @ truth.wheel_torque_Nm[:n_w]
        b_sensor_nT = measure(spec.errors, self.err, b_body_nT)
        if not available:
            return [("MAG", {"bx": 0, "by": 0, "bz": 0, "valid": 0, "saturated": 0, **trailer})]
        (bx, by, bz), saturated = to_counts(b_sensor_nT, MAG_FIELD)
        return [("MAG", {"bx": bx, "by": by, "bz": bz, "valid": 1, "saturated": int(saturated), **trailer})]
