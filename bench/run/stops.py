"""The end conditions of a run's tick loop, defined once for the Python and the compiled loop.

Owns the list of stop conditions a run is given (its duration, the scenario's
re-entry altitude, propellant exhausted and target energy, an interrupt, the
supervision of the flight software, the flight software's declared end of its
phase): each is a small object with a name (the run's `end_reason` when it fires),
the phase of the tick at which it is checked and a check. The tick loop of `bench.run.runner` evaluates the list; the compiled loop
of `bench.run.express` evaluates the plant conditions through the same numba
predicates (`plant_stop_code`) over the same limits (`PlantStops.limits`), so both
stop at the same tick for the same reason. The energy of the target-energy stop is
the plant's own (`plant.forces.specific_energy`, the scenario's gravity model and
frames), for the truth and for the target orbit alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from plant import forces
from plant.plant import specific_energy_at

# stop codes of the plant conditions (0: none fired), as the compiled loop returns them
NO_STOP, STOP_REENTRY, STOP_PROPELLANT, STOP_TARGET_ENERGY = 0, 1, 2, 3
# the limits vector: the condition is off where its entry is NaN
L_ALTITUDE_M, L_PROPELLANT, L_ENERGY_M2PS2, N_LIMITS = range(4)


@njit(cache=True)
def reentry_fired(altitude_m, limit_m):
    return limit_m == limit_m and altitude_m < limit_m


@njit(cache=True)
def propellant_fired(propellant_kg, armed):
    return armed == armed and propellant_kg <= 0.0


@njit(cache=True)
def energy_fired(energy_m2ps2, target_m2ps2):
    return target_m2ps2 == target_m2ps2 and energy_m2ps2 <= target_m2ps2


@njit(cache=True)
def plant_stop_code(P, r_eci_m, v_eci_mps, propellant_kg, limits):
    """The first plant condition that fires after a step (NO_STOP if none), in the
    order re-entry, propellant, target energy; the energy is evaluated only when its
    stop is on (E = v²/2 - U in the plant's gravity model, forces.specific_energy)."""
    if reentry_fired(P[forces.ALT], limits[L_ALTITUDE_M]):
        return STOP_REENTRY
    if propellant_fired(propellant_kg, limits[L_PROPELLANT]):
        return STOP_PROPELLANT
    target = limits[L_ENERGY_M2PS2]
    if target == target and energy_fired(forces.specific_energy(P, r_eci_m, v_eci_mps), target):
        return STOP_TARGET_ENERGY
    return NO_STOP


@dataclass
class Stop:
    """One end condition: `name` is the run's end_reason when `check` fires (its
    detail returned; None while it does not). `phase`: "start" (before the tick's
    input), "exchange" (after the exchange with the flight software), "step" (after
    the plant's step)."""

    name: str
    phase: str
    check: object   # (tick, plant) -> str | None


@dataclass
class PlantStops:
    """The plant conditions of a scenario: their limits for the compiled predicates,
    and one Stop each for the Python loop (all three go through `plant_stop_code`)."""

    limits: np.ndarray
    has_thrusters: bool
    _zeros: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def of(cls, plant, *, reentry_altitude_km: float | None, on_propellant: bool,
           target_r_eci_m=None, target_v_eci_mps=None) -> "PlantStops":
        """Limits from the scenario's run section. The target energy is that of the
        target orbit in the plant's gravity model with the frames at the plant's epoch
        (`specific_energy_at`, as the metrics take it); None: no target-energy stop."""
        lim = np.full(N_LIMITS, math.nan)
        if reentry_altitude_km is not None:
            lim[L_ALTITUDE_M] = reentry_altitude_km * 1e3
        has_thrusters = bool(plant.spec.thrusters)
        if on_propellant and has_thrusters:
            lim[L_PROPELLANT] = 1.0
        if target_r_eci_m is not None:
            lim[L_ENERGY_M2PS2] = specific_energy_at(plant.env, plant.epoch, target_r_eci_m, target_v_eci_mps)
        return cls(lim, has_thrusters)

    @property
    def target_energy_m2ps2(self) -> float | None:
        e = float(self.limits[L_ENERGY_M2PS2])
        return None if math.isnan(e) else e

    def code(self, plant) -> int:
        """The plant condition firing now (the Python loop's call of the compiled predicate)."""
        lim = self.limits
        if lim[L_ENERGY_M2PS2] == lim[L_ENERGY_M2PS2]:
            r, v = plant.com_state()
        else:
            r = v = self._zeros
        return int(plant_stop_code(plant.P, r, v, plant.propellant_kg(), lim))

    def describe(self, code: int, plant) -> tuple[str, str]:
        """(end_reason, detail) of a stop code from either loop."""
        if code == STOP_REENTRY:
            return "reentry", f"altitude {plant.altitude_m / 1e3:.1f} km"
        if code == STOP_PROPELLANT:
            return "propellant_exhausted", ""
        if code == STOP_TARGET_ENERGY:
            return "target_energy", f"energy {self.limits[L_ENERGY_M2PS2]:.1f} m^2/s^2 reached"
        raise ValueError(f"stop code {code}: not a plant condition")

    def stops(self) -> list[Stop]:
        out = []
        for code, name, on in ((STOP_REENTRY, "reentry", self.limits[L_ALTITUDE_M]),
                               (STOP_PROPELLANT, "propellant_exhausted", self.limits[L_PROPELLANT]),
                               (STOP_TARGET_ENERGY, "target_energy", self.limits[L_ENERGY_M2PS2])):
            if on == on:
                out.append(Stop(name, "step", self._checker(code)))
        return out

    def _checker(self, code: int):
        def check(tick: int, plant) -> str | None:
            fired = self.code(plant)
            return self.describe(fired, plant)[1] if fired == code else None
        return check


class StopList:
    """The run's end conditions, in the order they are checked within a phase."""

    def __init__(self, stops: list[Stop]):
        bad = [s.phase for s in stops if s.phase not in ("start", "exchange", "step")]
        if bad:
            raise ValueError(f"stop phase {bad[0]!r}: expected start, exchange or step")
        self.stops = stops
        self._by_phase = {ph: [s for s in stops if s.phase == ph] for ph in ("start", "exchange", "step")}

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.stops]

    def check(self, phase: str, tick: int, plant) -> tuple[str, str] | None:
        """(end_reason, detail) of the first condition of `phase` that fires, or None."""
        for s in self._by_phase[phase]:
            detail = s.check(tick, plant)
            if detail is not None:
                return s.name, detail
        return None


def duration_stop(n_ticks: int) -> Stop:
    """The scenario's duration: the run completes after its last tick."""
    return Stop("completed", "step", lambda tick, plant: "" if tick >= n_ticks - 1 else None)


def fsw_declared_stop(link, end_mode: int | None, detail) -> list[Stop]:
    """The flight software's own end of its phase (seed 000 Phase I: it declares the
    deorbit done from its EKF's energy and steps to the next mode): the run ends when a
    tick is answered in `end_mode` (bench.run.build.fsw_end_mode); `detail()` says
    what the flight software estimated. No stop when it declares no end."""
    if end_mode is None:
        return []
    return [Stop("fsw_target_reached", "step", lambda tick, plant: detail() if link.fsw_mode == end_mode else None)]


def interrupt_stop(signals: list) -> Stop:
    """SIGINT / SIGTERM received (bench.run.processes.signals_as_interrupt fills `signals`)."""
    def check(tick, plant):
        if signals:
            raise KeyboardInterrupt(signals[-1])
        return None
    return Stop("interrupted", "start", check)


def supervision_stop(link, every_ticks: int = 50) -> Stop:
    """The flight software still alive and answering, every `every_ticks` ticks (the
    link's peer check raises RunAborted with its own end reason when it is not)."""
    def check(tick, plant):
        if tick % every_ticks == 0:
            link.check_peer()
        return None
    return Stop("supervision", "exchange", check)
