"""Thruster valve / power-processing unit emulator (CAN message THRUST_CMD).

One unit for the spacecraft's thrusters: it reads its own THRUST_CMD frames
(``thruster_id``, ``on``, ``thrust`` in counts of the DBC's 1 nN LSB, converted by the
codec), and sets the valve and the thrust level of that thruster in the plant
(`Plant.command_thruster`; the ramps, the thrust noise and the propellant are the
plant's `actuators.thrust_kernel`). An open valve delivers between the thruster's
thrust_min_N and thrust_max_N: a level below the minimum saturates up to it (the
lowest stable operating point of an electric thruster's power unit), one the
quantisation rounded just past the maximum saturates down to it. A command for a
thruster that is not fitted, or for more than its thrust_max_N (in raw counts: the
codec's rounding of the rating is the last accepted count), is refused and counted.
With no accepted command for its watchdog time the unit closes every valve.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from protocols.can_codec import CanCodec

from .actuator import ActuatorDevice, ActuatorTiming, CommandRefused, rating_counts

MESSAGE = "THRUST_CMD"


class ThrusterUnit(ActuatorDevice):
    device_class = "thruster_unit"

    def __init__(self, name: str, thrust_min_N, thrust_max_N, timing: ActuatorTiming, codec: CanCodec, plant):
        super().__init__(name, (MESSAGE,), timing, codec, plant)
        self.thrust_min_N = np.asarray(thrust_min_N, dtype=float).reshape(-1)
        self.thrust_max_N = np.asarray(thrust_max_N, dtype=float).reshape(-1)
        if self.thrust_min_N.shape != self.thrust_max_N.shape or np.any(self.thrust_min_N > self.thrust_max_N):
            raise ValueError(f"{name}: one thrust_min_N <= thrust_max_N per thruster")
        self.n_thrusters = self.thrust_max_N.shape[0]
        # per thruster: (thrust_min_N, thrust_max_N, largest accepted raw count)
        self._ratings = tuple((float(lo), float(hi), rating_counts(codec, MESSAGE, "thrust", hi))
                              for lo, hi in zip(self.thrust_min_N, self.thrust_max_N))
        self.on = np.zeros(self.n_thrusters, dtype=bool)     # valve open, as applied now
        self.level_N = np.zeros(self.n_thrusters)             # thrust level, as applied now

    @classmethod
    def from_spec(cls, spacecraft, timing: ActuatorTiming, codec: CanCodec, plant,
                  name: str = "thruster_unit") -> ThrusterUnit:
        ths = spacecraft.thrusters
        return cls(name, [t.thrust_min_N for t in ths], [t.thrust_max_N for t in ths], timing, codec, plant)

    def _decode(self, message: str, raw: Mapping[str, int]) -> tuple[int, bool, float]:
        i = raw["thruster_id"]
        if not 0 <= i < self.n_thrusters:
            raise CommandRefused("unknown_index", f"thruster {i}, {self.n_thrusters} fitted")
        t_min, t_max, limit = self._ratings[i]
        if raw["thrust"] > limit:
            raise CommandRefused("out_of_rating", f"thrust beyond {t_max} N")
        on = bool(raw["on"])
        level = self.codec.to_physical(message, raw)["thrust"]
        if level > t_max:
            level = t_max
        if on and level < t_min:
            level = t_min
        return i, on, level

    def _apply(self, command: tuple[int, bool, float]) -> None:
        i, on, level = command
        self.on[i], self.level_N[i] = on, level
        self.plant.command_thruster(i, on, level)

    def _safe(self) -> None:
        for i in range(self.n_thrusters):
            self.on[i], self.level_N[i] = False, 0.0
            self.plant.command_thruster(i, False, 0.0)

    def _applied(self) -> dict[str, Any]:
        return {"on": [bool(v) for v in self.on], "level_N": [float(v) for v in self.level_N]}
