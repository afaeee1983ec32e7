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

Faults (`sensors.faults.ACTUATOR_FAULTS["thruster_unit"]`): ``stuck_on`` (the valve
open at ``level_N``, its thrust_max_N if not given, whatever is commanded, the
watchdog included), ``stuck_off`` (closed), ``degraded`` (the thruster delivers
``factor`` × what it would: its level and its operating range in the plant's thruster
table scaled) and ``misaligned`` (the force direction tilted by ``angle_deg`` towards
``azimuth_deg``, as the spacecraft spec's misalignment: the plant's spec is swapped for
a copy with that tilt for the fault's duration). The unit's telemetry keeps what was
commanded.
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
        self._spec0 = None       # the plant's spacecraft spec and thruster table before any fault
        self._table0 = None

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
        self._output(i)

    def _safe(self) -> None:
        for i in range(self.n_thrusters):
            self.on[i], self.level_N[i] = False, 0.0
            self._output(i)

    def _output(self, i: int) -> None:
        on, level = bool(self.on[i]), float(self.level_N[i])
        for f in self.faults:
            if f.params["thruster"] != i:
                continue
            f.affected += 1   # outputs overridden
            if f.kind == "stuck_on":
                lvl = f.params.get("level_N")
                on, level = True, float(self.thrust_max_N[i] if lvl is None else lvl)
            elif f.kind == "stuck_off":
                on, level = False, 0.0
        for f in self.faults:
            if f.kind == "degraded" and f.params["thruster"] == i:
                level *= f.params["factor"]
        self.plant.command_thruster(i, on, level)

    def _check_fault(self, kind: str, params: dict) -> None:
        params.setdefault("thruster", 0)
        if not 0 <= params["thruster"] < self.n_thrusters:
            raise ValueError(f"{self.name}: thruster {params['thruster']} is not fitted ({self.n_thrusters} "
                             f"thrusters): give thruster = 0..{max(self.n_thrusters - 1, 0)}")

    def _faults_changed(self) -> None:
        plant = self.plant
        if self._spec0 is None:
            self._spec0, self._table0 = plant.spec, plant.thrusters.table.copy()
        table = self._table0.copy()
        thrusters = list(self._spec0.thrusters)
        for f in self.faults:
            i = f.params["thruster"]
            if f.kind == "degraded":
                table[i, 0:2] *= f.params["factor"]   # T_min, T_max
            elif f.kind == "misaligned":
                thrusters[i] = thrusters[i].model_copy(update={"misalignment_deg": f.params["angle_deg"],
                                                               "misalignment_azimuth_deg": f.params["azimuth_deg"]})
        plant.thrusters.table[:] = table
        plant.spec = self._spec0.model_copy(update={"thrusters": thrusters})
        for i in range(self.n_thrusters):
            self._output(i)

    def _applied(self) -> dict[str, Any]:
        return {"on": [bool(v) for v in self.on], "level_N": [float(v) for v in self.level_N]}
