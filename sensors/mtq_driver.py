"""Magnetorquer driver emulator (CAN message MTQ_CMD).

The three-rod driver reads its own MTQ_CMD frames (body-frame dipole in counts of
the DBC's 1e-5 A·m² LSB, converted by the codec; ``enable`` 0 switches the rods off),
and drives the rods: the applied dipole goes to the plant (`Plant.command_dipole`)
and to whoever listens to the rods' field (`subscribe`: the magnetometer, whose
reading the rods disturb). An axis asking for more than its rod's max_dipole_Am2 (in
raw counts: the codec's rounding of the rating is the last accepted count), or any
non-zero dipole on a spacecraft with no rods, is refused and counted; a value the
quantisation rounded just past the rating saturates at it. With no accepted command
for its watchdog time the driver switches the rods off (zero dipole).

Faults (`sensors.faults.ACTUATOR_FAULTS["mtq_driver"]`): ``off`` (the rods of
``axes`` deliver no dipole) and ``reversed`` (their dipole has the opposite sign, a rod
wired the wrong way round). What the rods deliver is what the plant and the
magnetometer see; the telemetry shows it.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from protocols.can_codec import CanCodec

from .actuator import ActuatorDevice, ActuatorTiming, CommandRefused, rating_counts

MESSAGE = "MTQ_CMD"
AXES = ("dipole_x", "dipole_y", "dipole_z")


class MtqDriver(ActuatorDevice):
    device_class = "mtq_driver"

    def __init__(self, name: str, max_dipole_Am2, timing: ActuatorTiming, codec: CanCodec, plant):
        super().__init__(name, (MESSAGE,), timing, codec, plant)
        self.max_dipole_Am2 = np.asarray(max_dipole_Am2, dtype=float).reshape(3)
        if np.any(self.max_dipole_Am2 < 0):
            raise ValueError(f"{name}: max_dipole_Am2 must be >= 0 per axis")
        # per axis: (signal, largest accepted raw count, rating)
        self._axes = tuple((a, rating_counts(codec, MESSAGE, a, m), float(m)) for a, m in zip(AXES, self.max_dipole_Am2))
        self.dipole_body_Am2 = np.zeros(3)    # delivered now (after any fault)
        self._commanded_Am2 = np.zeros(3)     # the last dipole commanded
        self._listeners: list[Callable[[np.ndarray], None]] = []

    @classmethod
    def from_spec(cls, spacecraft, timing: ActuatorTiming, codec: CanCodec, plant,
                  name: str = "mtq_driver") -> MtqDriver:
        rods = spacecraft.magnetorquers
        return cls(name, np.zeros(3) if rods is None else rods.max_dipole_Am2, timing, codec, plant)

    def subscribe(self, listener: Callable[[np.ndarray], None]) -> None:
        """`listener(dipole_body_Am2)` is called with every dipole the rods take."""
        self._listeners.append(listener)

    def _decode(self, message: str, raw: Mapping[str, int]) -> np.ndarray:
        if not raw["enable"]:
            return np.zeros(3)
        physical = self.codec.to_physical(message, raw)
        dipole = []
        for axis, limit, m in self._axes:
            if abs(raw[axis]) > limit:
                raise CommandRefused("out_of_rating", f"{message}.{axis} beyond the rod's max_dipole_Am2 {m}")
            value = physical[axis]
            dipole.append(m if value > m else (-m if value < -m else value))
        return np.array(dipole)

    def _apply(self, dipole_body_Am2: np.ndarray) -> None:
        self._commanded_Am2 = dipole_body_Am2
        for f in self.faults:
            f.affected += 1   # outputs overridden
            axes = f.params.get("axes")
            mask = np.zeros(3, bool)
            mask[list(range(3)) if axes is None else list(axes)] = True
            dipole_body_Am2 = np.where(mask, 0.0 if f.kind == "off" else -dipole_body_Am2, dipole_body_Am2)
        self.dipole_body_Am2 = dipole_body_Am2
        self.plant.command_dipole(dipole_body_Am2)
        for listener in self._listeners:
            listener(dipole_body_Am2)

    def _safe(self) -> None:
        self._apply(np.zeros(3))

    def _check_fault(self, kind: str, params: dict) -> None:
        bad = [a for a in params.get("axes") or () if not 0 <= a < 3]
        if bad:
            raise ValueError(f"{self.name}: axes {bad} are not rods: give axes among 0 (x), 1 (y), 2 (z)")

    def _faults_changed(self) -> None:
        self._apply(self._commanded_Am2)

    def _applied(self) -> dict[str, Any]:
        return {"dipole_body_Am2": [float(v) for v in self.dipole_body_Am2]}
