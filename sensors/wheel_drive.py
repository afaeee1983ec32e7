"""Reaction-wheel drive electronics emulator (CAN messages WHEEL_TORQUE_CMD_0/1, WHEEL_SPEED_CMD_0/1).

One drive unit for all the spacecraft's wheels, as on a CubeSat ADCS board: it reads
its own torque and speed command frames (slots 0..2 in ``*_CMD_0``, 3..5 in
``*_CMD_1``; bit k of ``enable_mask`` switches slot k on), converts the counts with the
codec (the DBC LSB, 1e-7 N·m and 0.05 rad/s, is the command quantisation), and holds
per wheel a mode (0 torque, 1 speed) and a set value, which it hands to the plant
(`Plant.command_wheels`; the motor loop, the torque clamp and resolution and the
speed limit of the wheel itself are the plant's `actuators.wheel_torque_kernel`). A
slot switched off drives its wheel at zero torque. A frame that switches on a slot
with no wheel fitted, or asks for more than a wheel's rating (max_torque_Nm in torque
mode, max_speed_radps in speed mode, in raw counts: the codec's rounding of the
rating is the last accepted count) is refused as a whole and counted; a value the
quantisation rounded just past the rating saturates at it. With no accepted command
for its watchdog time the drive returns every wheel to zero torque.

Faults (`sensors.faults.ACTUATOR_FAULTS["wheel_drive"]`): ``off`` (the wheel's motor
delivers no torque whatever it is commanded: the rotor coasts down under its bearing
friction), ``stiction`` (a rotor at rest, |ω| < 0.1 rad/s, does not break free
below the breakaway torque ``torque_Nm``: the bearing takes the motor's torque; static
friction is a drive-side rule, as the plant's smoothed Coulomb law, raised that high,
would be too stiff for its integrator), ``friction`` (the bearing's Coulomb and
viscous friction × ``k``) and ``power_limited`` (the motor's mechanical power |τ ω|
held under ``power_W``: the drive turns a speed command into the torque of the wheel's
own speed loop and clamps it, every tick, at the speed the wheel has then). Friction
is the plant's (its parameter block, per wheel); the drive changes it for the fault's
duration and restores it after.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from plant import forces as plant_forces
from plant.actuators import WHEEL_SPEED_GAIN_NMS
from protocols.can_codec import CanCodec

from .actuator import ActuatorDevice, ActuatorTiming, CommandRefused, rating_counts

MODE_TORQUE, MODE_SPEED = 0, 1
MAX_WHEELS = 6
STICTION_SPEED_RADPS = 0.1   # below it a rotor with stiction counts as at rest
SLOTS_PER_FRAME = 3

# message -> (first wheel index, mode, value signal prefix)
_LAYOUT = {
    "WHEEL_TORQUE_CMD_0": (0, MODE_TORQUE, "torque_"),
    "WHEEL_TORQUE_CMD_1": (3, MODE_TORQUE, "torque_"),
    "WHEEL_SPEED_CMD_0": (0, MODE_SPEED, "speed_"),
    "WHEEL_SPEED_CMD_1": (3, MODE_SPEED, "speed_"),
}


class WheelDrive(ActuatorDevice):
    device_class = "wheel_drive"

    def __init__(self, name: str, max_torque_Nm, max_speed_radps, timing: ActuatorTiming, codec: CanCodec, plant):
        super().__init__(name, tuple(_LAYOUT), timing, codec, plant)
        self.max_torque_Nm = np.asarray(max_torque_Nm, dtype=float).reshape(-1)
        self.max_speed_radps = np.asarray(max_speed_radps, dtype=float).reshape(-1)
        n = self.max_torque_Nm.shape[0]
        if n > MAX_WHEELS or self.max_speed_radps.shape[0] != n:
            raise ValueError(f"{name}: one max_torque_Nm and max_speed_radps per wheel, at most {MAX_WHEELS} wheels")
        self.n_wheels = n
        # per message: its mode, and per slot (wheel, signal, rating, largest accepted raw
        # count), rating None for a slot with no wheel fitted
        self._slots: dict[str, tuple] = {}
        for message, (base, mode, prefix) in _LAYOUT.items():
            rating = self.max_torque_Nm if mode == MODE_TORQUE else self.max_speed_radps
            self._slots[message] = (mode, tuple(
                (base + k, f"{prefix}{base + k}", float(rating[base + k]),
                 rating_counts(codec, message, f"{prefix}{base + k}", rating[base + k]))
                if base + k < n else (base + k, f"{prefix}{base + k}", None, None)
                for k in range(SLOTS_PER_FRAME)))
        self.mode = np.zeros(n, dtype=np.int8)     # applied now, per wheel
        self.value = np.zeros(n)                   # N·m (torque mode) or rad/s (speed mode)
        self._friction0: list | None = None        # the plant's bearing friction before any fault
        self._power_limited = False

    @classmethod
    def from_spec(cls, spacecraft, timing: ActuatorTiming, codec: CanCodec, plant,
                  name: str = "wheel_drive") -> WheelDrive:
        wheels = spacecraft.wheels
        return cls(name, [w.max_torque_Nm for w in wheels], [w.max_speed_radps for w in wheels], timing, codec, plant)

    def _decode(self, message: str, raw: Mapping[str, int]) -> list:
        mode, slots = self._slots[message]
        mask = raw["enable_mask"]
        physical = self.codec.to_physical(message, raw)
        command = []
        for k, (wheel, signal, rating, limit) in enumerate(slots):
            if not (mask >> k) & 1:
                if rating is not None:
                    command.append((wheel, MODE_TORQUE, 0.0))
                continue
            if rating is None:
                raise CommandRefused("unknown_index", f"{message} enables wheel {wheel}, {self.n_wheels} fitted")
            if abs(raw[signal]) > limit:
                raise CommandRefused("out_of_rating", f"{message}.{signal} beyond {rating}")
            value = physical[signal]
            if value > rating:
                value = rating
            elif value < -rating:
                value = -rating
            command.append((wheel, mode, value))
        return command

    def _apply(self, command: list) -> None:
        for wheel, mode, value in command:
            self.mode[wheel] = mode
            self.value[wheel] = value
        self._output()

    def _safe(self) -> None:
        self.mode[:] = MODE_TORQUE
        self.value[:] = 0.0
        self._output()

    def tick(self, t_us: int) -> None:
        super().tick(t_us)
        if self._power_limited:   # the limit (or the breakaway) follows the wheel's speed, tick by tick
            self._output()

    def _output(self) -> None:
        """What the motors are asked for: the commands, through the armed faults."""
        if not self.faults:
            self.plant.command_wheels(self.mode, self.value)
            return
        mode, value = self.mode.copy(), self.value.copy()
        speeds = None
        for f in self.faults:
            w = f.params["wheel"]
            if f.kind in ("off", "power_limited"):
                f.affected += 1   # outputs overridden
            if f.kind == "off":
                mode[w], value[w] = MODE_TORQUE, 0.0
            elif f.kind == "stiction":
                if speeds is None:
                    speeds = self.plant.wheel_speeds()
                tau = value[w] if mode[w] == MODE_TORQUE else WHEEL_SPEED_GAIN_NMS * (value[w] - speeds[w])
                if abs(float(speeds[w])) < STICTION_SPEED_RADPS and abs(tau) < f.params["torque_Nm"]:
                    f.affected += 1
                    mode[w], value[w] = MODE_TORQUE, 0.0
            elif f.kind == "power_limited":
                if speeds is None:
                    speeds = self.plant.wheel_speeds()
                tau = value[w] if mode[w] == MODE_TORQUE else WHEEL_SPEED_GAIN_NMS * (value[w] - speeds[w])
                limit = f.params["power_W"] / max(abs(float(speeds[w])), 1e-9)
                mode[w], value[w] = MODE_TORQUE, min(max(tau, -limit), limit)
        self.plant.command_wheels(mode, value)

    def _check_fault(self, kind: str, params: dict) -> None:
        if not 0 <= params["wheel"] < self.n_wheels:
            raise ValueError(f"{self.name}: wheel {params['wheel']} is not fitted ({self.n_wheels} wheels): "
                             f"give wheel = 0..{self.n_wheels - 1}")

    def _faults_changed(self) -> None:
        P = self.plant.P
        base = plant_forces.WHEEL_FRICTION
        if self._friction0 is None:
            self._friction0 = [(float(P[base + 2 * k]), float(P[base + 2 * k + 1])) for k in range(self.n_wheels)]
        for k, (coulomb, viscous) in enumerate(self._friction0):
            for f in self.faults:
                if f.params["wheel"] != k:
                    continue
                if f.kind == "friction":
                    coulomb, viscous = coulomb * f.params["k"], viscous * f.params["k"]
            P[base + 2 * k], P[base + 2 * k + 1] = coulomb, viscous
        self._power_limited = any(f.kind in ("power_limited", "stiction") for f in self.faults)
        self._output()

    def _applied(self) -> dict[str, Any]:
        return {"mode": [int(m) for m in self.mode], "value": [float(v) for v in self.value]}
