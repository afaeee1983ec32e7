"""What every emulated actuator device shares: its own command messages, latency, watchdog, counts.

The hardware emulators work in both directions: sensors turn truth into frames, and
actuator devices (the wheel drive electronics, the thruster valve / power-processing
unit, the magnetorquer driver) read their own command messages, as Basilisk's
reactionWheelStateEffector reads its own rwMotorCmdInMsg, and drive the plant. This
module owns the part they have in common: the message names a device answers to
(declared at construction, so a suite routes frames by a table), the conversion of
raw counts to physical values through the wire contract's codec (the DBC's LSB is the
device's quantisation; the codec's rounding is the only one), the check of a command
against the device's rating, counted in raw counts, the command latency in plant
ticks, the watchdog that returns the device to its safe output when it hears no
accepted command for its watchdog time, and the counters and last-applied values a
device reports, and the faults armed on it (`add_fault` / `remove_fault`, the types of
`sensors.faults.ACTUATOR_FAULTS`), which a subclass applies between what it was
commanded and what reaches the plant (`_faults_changed`). What a command means is the
subclass's business (`_decode`, `_apply`, `_safe`); every output reaches the plant
through its public command methods.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

from protocols.can_codec import CanCodec

from .faults import ACTUATOR_FAULTS, ArmedFault, checked_fault_params

# A drive watchdog of 1 s: the flight software sends every actuator command every
# cycle (one cycle per plant tick in all three run modes), so a clean run never
# leaves a drive silent for one tick, let alone 1 s; only a flight software that
# stops answering (missed ticks, a crash, a foreign one that never sends the
# message after a first one) trips it.
DEFAULT_WATCHDOG_S = 1.0

REFUSAL_REASONS = ("unknown_index", "out_of_rating", "malformed")


class CommandRefused(Exception):
    """A command the device will not apply; `reason` is one of `REFUSAL_REASONS`."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@dataclass(frozen=True)
class ActuatorTiming:
    """When a device acts: a command received at tick k acts at tick k + latency_ticks;
    with no accepted command for watchdog_s the device goes to its safe output."""

    tick_us: int
    latency_ticks: int = 0
    watchdog_s: float = DEFAULT_WATCHDOG_S

    def __post_init__(self):
        if int(self.tick_us) <= 0:
            raise ValueError(f"actuator timing: tick_us must be > 0, got {self.tick_us}")
        if int(self.latency_ticks) != self.latency_ticks or self.latency_ticks < 0:
            raise ValueError(f"actuator timing: latency_ticks must be a whole number >= 0, got {self.latency_ticks}")
        if not (math.isfinite(self.watchdog_s) and self.watchdog_us > self.latency_us):
            raise ValueError(f"actuator timing: watchdog_s ({self.watchdog_s}) must exceed the command latency "
                             f"({self.latency_ticks} ticks of {self.tick_us} us): raise watchdog_s")

    @property
    def latency_us(self) -> int:
        return int(self.latency_ticks) * int(self.tick_us)

    @property
    def watchdog_us(self) -> int:
        return int(round(self.watchdog_s * 1e6))


def timing_from_options(device: str, options: Mapping[str, Any] | None, tick_us: int) -> ActuatorTiming:
    """`ActuatorTiming` from a device's options (``latency_ticks``, ``watchdog_s``); any other
    key is refused by name (a misspelt option would silently do nothing)."""
    options = dict(options or {})
    unknown = set(options) - {"latency_ticks", "watchdog_s"}
    if unknown:
        raise ValueError(f"{device}: unknown options {sorted(unknown)}; known: ['latency_ticks', 'watchdog_s']")
    return ActuatorTiming(int(tick_us), options.get("latency_ticks", 0), float(options.get("watchdog_s",
                                                                                         DEFAULT_WATCHDOG_S)))


def rating_counts(codec: CanCodec, message: str, signal: str, rating: float) -> int:
    """The largest raw count of `signal` a command within `rating` can carry: the codec's
    own rounding of the rating (clamped to the signal's range), so a request at the
    rating that the quantisation rounds up is still accepted."""
    return abs(codec.from_physical(message, {signal: float(rating)})[signal])


class ActuatorDevice:
    """Base of the actuator devices. Subclasses set ``device_class``, declare their
    ``messages`` and implement `_decode` (raw signals -> a command, or raise
    `CommandRefused`), `_apply` (a command -> the plant) and `_safe` (the watchdog's
    output). `receive` takes one message, `tick` acts once per plant tick."""

    device_class: ClassVar[str] = ""

    def __init__(self, name: str, messages: tuple[str, ...], timing: ActuatorTiming, codec: CanCodec, plant):
        unknown = [m for m in messages if m not in codec.messages]
        if unknown:
            raise ValueError(f"{name}: messages {unknown} are not in the CAN database")
        self.name = name
        self.messages = tuple(messages)
        self.timing = timing
        self.codec = codec
        self.plant = plant
        self.latency_us = timing.latency_us      # read every tick: plain ints, not properties
        self.watchdog_us = timing.watchdog_us
        self.n_received = self.n_accepted = self.n_applied = self.n_timeouts = 0
        self.refused: Counter = Counter()        # by reason (REFUSAL_REASONS)
        self.last_heard_us: int | None = None    # sim time of the last accepted command
        self.timed_out = False
        self._pending: deque = deque()           # (due t_us, command), in arrival order
        self.faults: list[ArmedFault] = []       # armed, in arming order

    def receive(self, message: str, raw: Mapping[str, int], t_us: int) -> bool:
        """Take one command message heard at sim time t_us; False if refused (counted).
        With no latency the command acts at once (this tick, before the plant steps)."""
        self.n_received += 1
        try:
            command = self._decode(message, raw)
        except CommandRefused as why:
            self.refused[why.reason] += 1
            return False
        except (KeyError, TypeError, ValueError):  # a signal missing or not a number
            self.refused["malformed"] += 1
            return False
        self.n_accepted += 1
        self.last_heard_us = t_us
        if self.latency_us:
            self._pending.append((t_us + self.latency_us, command))
        else:
            self._act(command)
        return True

    def tick(self, t_us: int) -> None:
        """Act at sim time t_us: apply the commands now due, then the watchdog."""
        pending = self._pending
        while pending and pending[0][0] <= t_us:
            self._act(pending.popleft()[1])
        heard = self.last_heard_us
        if heard is not None and not self.timed_out and t_us - heard >= self.watchdog_us:
            self._safe()
            self.timed_out = True
            self.n_timeouts += 1

    def _act(self, command: Any) -> None:
        self._apply(command)
        self.n_applied += 1
        self.timed_out = False

    @property
    def stats(self) -> dict[str, int]:
        """The counts: received, accepted, applied, refused (and by reason), timeouts."""
        out = {"received": self.n_received, "accepted": self.n_accepted, "applied": self.n_applied,
               "refused": sum(self.refused.values()), "timeouts": self.n_timeouts}
        out.update({f"refused_{r}": int(self.refused.get(r, 0)) for r in REFUSAL_REASONS})
        return out

    def telemetry(self) -> dict[str, Any]:
        """Counts and what the device applies now (plain Python values)."""
        out = self.stats
        out["timed_out"] = bool(self.timed_out)
        out["pending"] = len(self._pending)
        out.update(self._applied())
        return out

    # -- faults -----------------------------------------------------------------------
    def add_fault(self, index: int, kind: str, params: dict | None = None) -> ArmedFault:
        """Arm fault `index` of a plan (a type of `ACTUATOR_FAULTS[device_class]`, its
        parameters checked by the scenario); it acts from now on, commands or not."""
        params = checked_fault_params(self.name, kind, params, ACTUATOR_FAULTS.get(self.device_class, {}))
        self._check_fault(kind, params)
        fault = ArmedFault(int(index), kind, params)
        self.faults.append(fault)
        self._faults_changed()
        return fault

    def remove_fault(self, index: int) -> ArmedFault | None:
        """Disarm fault `index`; the device goes back to its commanded output."""
        for k, f in enumerate(self.faults):
            if f.index == index:
                del self.faults[k]
                self._faults_changed()
                return f
        return None

    def _check_fault(self, kind: str, params: dict) -> None:
        """Refuse a fault this device cannot carry (an index beyond what is fitted)."""

    def _faults_changed(self) -> None:
        raise NotImplementedError

    # -- subclass hooks ---------------------------------------------------------------
    def _decode(self, message: str, raw: Mapping[str, int]) -> Any:
        raise NotImplementedError

    def _apply(self, command: Any) -> None:
        raise NotImplementedError

    def _safe(self) -> None:
        raise NotImplementedError

    def _applied(self) -> dict[str, Any]:
        raise NotImplementedError
