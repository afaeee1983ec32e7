"""Actuator hardware models: reaction wheels, thrusters, magnetorquers.

Each takes the flight software's command as it arrives on the bus and turns it into
what the hardware really delivers over the next tick: a wheel torque clamped to its
maximum, quantised to its resolution and cut at the speed limit; a thrust clamped to
T_min..T_max, ramped, with its noise drawn from the thruster's own random stream and
its propellant consumed (dm = T dt / (Isp g0)); a dipole clamped to the rod's
maximum. The dynamics (MuJoCo or the orbit integrator) then apply these values.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant.constants import G0_MPS2
from plant.spacecraft import SpacecraftSpec


@dataclass
class WheelCommands:
    """The latest command per wheel: mode 0 torque (N m), 1 speed (rad/s)."""

    mode: np.ndarray
    value: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> "WheelCommands":
        return cls(np.zeros(n, dtype=np.int8), np.zeros(n))


def wheel_torque(spec: SpacecraftSpec, cmd: WheelCommands, speed_radps: np.ndarray,
                 speed_gain_Nms: float = 2e-5) -> np.ndarray:
    """Motor torque each wheel delivers for the command, given its speed."""
    n = len(spec.wheels)
    tau = np.zeros(n)
    for i, w in enumerate(spec.wheels):
        if cmd.mode[i] == 1:  # speed mode: the wheel's own speed loop (proportional)
            t = speed_gain_Nms * (cmd.value[i] - speed_radps[i])
        else:
            t = cmd.value[i]
        t = float(np.clip(t, -w.max_torque_Nm, w.max_torque_Nm))
        if w.torque_resolution_Nm > 0:
            t = round(t / w.torque_resolution_Nm) * w.torque_resolution_Nm
        # at the speed limit the driver refuses to accelerate the rotor further
        if abs(speed_radps[i]) >= w.max_speed_radps and t * speed_radps[i] > 0:
            t = 0.0
        tau[i] = t
    return tau


@dataclass
class ThrusterState:
    thrust_N: np.ndarray                 # delivered thrust per thruster over the current tick
    command_N: np.ndarray                # last commanded level
    on: np.ndarray                       # last on/off command
    propellant_kg: np.ndarray            # left, per thruster
    impulse_Ns: np.ndarray = field(default=None)  # delivered so far
    rngs: list = field(default_factory=list)

    @classmethod
    def initial(cls, spec: SpacecraftSpec, seed_seq: np.random.SeedSequence | None = None,
                propellant_kg: np.ndarray | None = None) -> "ThrusterState":
        k = len(spec.thrusters)
        prop = np.array([t.propellant_kg for t in spec.thrusters]) if propellant_kg is None else propellant_kg
        seeds = seed_seq.spawn(k) if seed_seq is not None else [np.random.SeedSequence(0).spawn(k)[i] for i in range(k)]
        return cls(np.zeros(k), np.zeros(k), np.zeros(k, bool), prop.astype(float), np.zeros(k),
                   [np.random.default_rng(s) for s in seeds])


def thrust_step(spec: SpacecraftSpec, st: ThrusterState, dt_s: float) -> np.ndarray:
    """Advance the thrusters one tick: delivered thrust (N) over it; consumes propellant."""
    for i, t in enumerate(spec.thrusters):
        target = 0.0
        if st.on[i] and st.propellant_kg[i] > 0:
            target = float(np.clip(st.command_N[i], t.thrust_min_N, t.thrust_max_N))
            if t.noise_frac > 0:
                target *= 1.0 + t.noise_frac * (2.0 * st.rngs[i].random() - 1.0)
        prev = st.thrust_N[i]
        # linear ramps at T_max / ramp time
        if target > prev and t.ramp_up_s > 0:
            target = min(target, prev + t.thrust_max_N * dt_s / t.ramp_up_s)
        elif target < prev and t.ramp_down_s > 0:
            target = max(target, prev - t.thrust_max_N * dt_s / t.ramp_down_s)
        dm = target * dt_s / (t.isp_s * G0_MPS2)
        if dm > st.propellant_kg[i]:
            target *= st.propellant_kg[i] / dm
            dm = st.propellant_kg[i]
        st.propellant_kg[i] -= dm
        st.thrust_N[i] = target
        st.impulse_Ns[i] += target * dt_s
    return st.thrust_N


def thrust_wrench_body(spec: SpacecraftSpec, thrust_N: np.ndarray, com_body_m: np.ndarray):
    """Total thruster force (body, N) and torque about the CoM (body, N m)."""
    F = np.zeros(3)
    T = np.zeros(3)
    for i, t in enumerate(spec.thrusters):
        f = thrust_N[i] * t.force_direction_body()
        F += f
        T += np.cross(np.asarray(t.position_m) - com_body_m, f)
    return F, T


def dipole_clamp(spec: SpacecraftSpec, dipole_Am2: np.ndarray) -> np.ndarray:
    if spec.magnetorquers is None:
        return np.zeros(3)
    mx = np.asarray(spec.magnetorquers.max_dipole_Am2)
    return np.clip(dipole_Am2, -mx, mx)
