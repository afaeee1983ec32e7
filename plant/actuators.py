"""Actuator hardware models: reaction wheels, thrusters, magnetorquers.

Each takes the flight software's command as it arrives on the bus and turns it into
what the hardware really delivers over the next tick: a wheel torque clamped to its
maximum, quantised to its resolution and cut at the speed limit; a thrust clamped to
T_min..T_max, ramped, with its noise drawn from the thruster's own random stream and
its propellant consumed (dm = T dt / (Isp g0)); a dipole clamped to the rod's
maximum. The dynamics (MuJoCo or the orbit integrator) then apply these values.
The wheel and dipole laws are compiled kernels, called by the plant's per-tick kernel
(`plant.forces.pre_6dof`) and by the Python wrappers here alike; the thrusters stay
in a compiled kernel too, reading each thruster's own random stream a block at a
time, and are skipped while idle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from plant.spacecraft import SpacecraftSpec


WHEEL_SPEED_GAIN_NMS = 2e-5       # the wheels' own speed loop in speed mode (N m per rad/s)


@dataclass
class WheelCommands:
    """The latest command per wheel: mode 0 torque (N m), 1 speed (rad/s)."""

    mode: np.ndarray
    value: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> "WheelCommands":
        return cls(np.zeros(n, dtype=np.int8), np.zeros(n))


@njit(cache=True)
def wheel_torque_kernel(max_torque_Nm, resolution_Nm, max_speed_radps, speed_gain_Nms,
                        speed_radps, mode, value, out_Nm):
    """Motor torque of each wheel for its command (compiled; the plant calls it each tick).

    Speed mode (1): the wheel's own proportional loop; then the clamp to the maximum
    torque, the quantisation to the torque resolution (round half to even, as
    Python's round) and the driver's refusal to accelerate the rotor past its limit.
    """
    for i in range(out_Nm.shape[0]):
        if mode[i] == 1:  # speed mode: the wheel's own speed loop (proportional)
            t = speed_gain_Nms * (value[i] - speed_radps[i])
        else:
            t = value[i]
        t = min(max(t, -max_torque_Nm[i]), max_torque_Nm[i])
        if resolution_Nm[i] > 0:
            t = np.rint(t / resolution_Nm[i]) * resolution_Nm[i]
        # at the speed limit the driver refuses to accelerate the rotor further
        if abs(speed_radps[i]) >= max_speed_radps[i] and t * speed_radps[i] > 0:
            t = 0.0
        out_Nm[i] = t


def wheel_torque(spec: SpacecraftSpec, cmd: WheelCommands, speed_radps: np.ndarray,
                 speed_gain_Nms: float = WHEEL_SPEED_GAIN_NMS) -> np.ndarray:
    """Motor torque each wheel delivers for the command, given its speed."""
    ws = spec.wheels
    tau = np.zeros(len(ws))
    wheel_torque_kernel(np.array([w.max_torque_Nm for w in ws]), np.array([w.torque_resolution_Nm for w in ws]),
                        np.array([w.max_speed_radps for w in ws]), speed_gain_Nms,
                        np.asarray(speed_radps, float), np.asarray(cmd.mode), np.asarray(cmd.value, float), tau)
    return tau


NOISE_BLOCK = 4096   # thrust-noise draws taken from a thruster's stream at a time


@dataclass
class ThrusterState:
    thrust_N: np.ndarray                 # delivered thrust per thruster over the current tick
    command_N: np.ndarray                # last commanded level
    on: np.ndarray                       # last on/off command
    propellant_kg: np.ndarray            # left, per thruster
    impulse_Ns: np.ndarray = field(default=None)  # delivered so far
    rngs: list = field(default_factory=list)
    # uniform draws of each thruster's noise, taken NOISE_BLOCK at a time from its own
    # stream (the same numbers, in the same order, as one draw per tick) so the
    # compiled tick loops read them without a call back into numpy
    noise_u: np.ndarray = field(default=None)   # (k, NOISE_BLOCK)
    noise_row: np.ndarray = field(default=None)  # (k,) next unused draw per thruster
    table: np.ndarray = field(default=None)      # thruster_table of the spec
    direction_body: np.ndarray = field(default=None)   # (k, 3) unit force direction per thruster, body
    position_body_m: np.ndarray = field(default=None)  # (k, 3) point of application per thruster, body (m)

    @classmethod
    def initial(cls, spec: SpacecraftSpec, seed_seq: np.random.SeedSequence | None = None,
                propellant_kg: np.ndarray | None = None) -> "ThrusterState":
        k = len(spec.thrusters)
        prop = np.array([t.propellant_kg for t in spec.thrusters]) if propellant_kg is None else propellant_kg
        seeds = seed_seq.spawn(k) if seed_seq is not None else [np.random.SeedSequence(0).spawn(k)[i] for i in range(k)]
        return cls(np.zeros(k), np.zeros(k), np.zeros(k, bool), prop.astype(float), np.zeros(k),
                   [np.random.default_rng(s) for s in seeds], np.zeros((k, NOISE_BLOCK)),
                   np.full(k, NOISE_BLOCK, dtype=np.int64), thruster_table(spec), *thruster_geometry(spec))

    def refill_noise(self) -> None:
        """A fresh block of draws for each thruster that has used its block up."""
        for i, rng in enumerate(self.rngs):
            if self.noise_row[i] >= self.noise_u.shape[1]:
                self.noise_u[i] = rng.random(self.noise_u.shape[1])
                self.noise_row[i] = 0


def thruster_geometry(spec: SpacecraftSpec) -> tuple[np.ndarray, np.ndarray]:
    """(k, 3) force direction and (k, 3) point of application (m) per thruster, body axes
    (the misalignment of the spec applied)."""
    return (np.array([t.force_direction_body() for t in spec.thrusters], float).reshape(-1, 3),
            np.array([t.position_m for t in spec.thrusters], float).reshape(-1, 3))


def thruster_table(spec: SpacecraftSpec) -> np.ndarray:
    """(k, 6) per thruster: T_min, T_max, noise fraction, ramp-up, ramp-down time, Isp."""
    return np.array([[t.thrust_min_N, t.thrust_max_N, t.noise_frac, t.ramp_up_s, t.ramp_down_s, t.isp_s]
                     for t in spec.thrusters], dtype=float).reshape(-1, 6)


@njit(cache=True)
def thrust_kernel(table, on, command_N, propellant_kg, thrust_N, impulse_Ns, noise_u, noise_row, dt_s, g0):
    """Advance the thrusters one tick (the one implementation: the plant's thrusting
    tick, `plant.tick.thrust_tick_kernel`, calls it for `Plant.step` and for the
    compiled long-mission loop alike). Needs a draw left in each noisy thruster's
    block (`ThrusterState.refill_noise`)."""
    for i in range(table.shape[0]):
        t_min, t_max, noise, ramp_up, ramp_down, isp = (table[i, 0], table[i, 1], table[i, 2], table[i, 3],
                                                        table[i, 4], table[i, 5])
        target = 0.0
        if on[i] and propellant_kg[i] > 0:
            target = min(max(command_N[i], t_min), t_max)
            if noise > 0:
                u = noise_u[i, noise_row[i]]
                noise_row[i] += 1
                target *= 1.0 + noise * (2.0 * u - 1.0)
        prev = thrust_N[i]
        # linear ramps at T_max / ramp time
        if target > prev and ramp_up > 0:
            target = min(target, prev + t_max * dt_s / ramp_up)
        elif target < prev and ramp_down > 0:
            target = max(target, prev - t_max * dt_s / ramp_down)
        dm = target * dt_s / (isp * g0)
        if dm > propellant_kg[i]:
            target *= propellant_kg[i] / dm
            dm = propellant_kg[i]
        propellant_kg[i] -= dm
        thrust_N[i] = target
        impulse_Ns[i] += target * dt_s


@njit(cache=True)
def dipole_clamp_kernel(max_dipole_Am2, dipole_Am2, out_Am2):
    """Each rod's dipole clamped to its maximum (0 where no rod is fitted)."""
    for i in range(3):
        out_Am2[i] = min(max(dipole_Am2[i], -max_dipole_Am2[i]), max_dipole_Am2[i])


def dipole_clamp(spec: SpacecraftSpec, dipole_Am2: np.ndarray) -> np.ndarray:
    mx = np.zeros(3) if spec.magnetorquers is None else np.asarray(spec.magnetorquers.max_dipole_Am2, float)
    out = np.empty(3)
    dipole_clamp_kernel(mx, np.asarray(dipole_Am2, float), out)
    return out
