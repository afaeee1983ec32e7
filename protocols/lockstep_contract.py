"""The lockstep contract both ends share: its limits, its records and its counters.

It owns the constants of the tick protocol described in ``protocols.lockstep``
(the configuration period, the command messages, the limits on tick gaps, tick
length and answer resends), the names of the contract breaches each end counts
(``SERVER_VIOLATIONS``, ``CLIENT_VIOLATIONS``) and how a breach is counted, the
key a command is held under, the BENCH_CONFIG / BENCH_EPOCH schedule, and the
records handed across the handshake (``TickResult`` to the plant, ``TickInput``
to the flight software's ``OnTick``).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import can

from protocols.can_codec import DecodedFrame

CONFIG_PERIOD_US = 10_000_000  # BENCH_CONFIG / BENCH_EPOCH repeat, sim time
COMMAND_MESSAGES = frozenset({"WHEEL_TORQUE_CMD_0", "WHEEL_TORQUE_CMD_1", "WHEEL_SPEED_CMD_0",
                              "WHEEL_SPEED_CMD_1", "THRUST_CMD", "MTQ_CMD"})


# contract checks (see protocols.lockstep); every key also adds to contract_violations
SERVER_VIOLATIONS = ("commands_outside_tick", "commands_repeated", "commands_not_in_answer",
                     "acks_unsolicited", "own_id_frames")
CLIENT_VIOLATIONS = ("syncs_out_of_order", "syncs_conflicting", "syncs_flooded", "own_id_frames")
MAX_TICK_GAP = 1024          # ticks the plant may give up on between two answered ones
MAX_TICK_US = 10_000_000     # the longest tick period (0.1 Hz)
MAX_ANSWER_RESENDS = 32      # answers to repeated SYNCs of one tick (the plant retries a few times)


def count_violation(stats: Counter, key: str, n: int = 1) -> None:
    stats[key] += n
    stats["contract_violations"] += n


def count_own_echo_violations(pipe, stats: Counter, seen: int, transport_echoes: bool) -> int:
    """Count the frames on the node's own ids the pipe dropped since ``seen`` as
    violations (a transport that echoes makes them indistinguishable from the echo).
    Returns the pipe's running total."""
    pipe_stats = getattr(pipe, "stats", None)
    if pipe_stats is None:
        return seen
    total = pipe_stats.get("own_echo", 0)
    if total > seen and not transport_echoes:
        count_violation(stats, "own_id_frames", total - seen)
    return total


def command_key(frame: DecodedFrame):
    """Key under which a command is held: one THRUST_CMD per thruster, else per message."""
    if frame.name == "THRUST_CMD":
        return ("THRUST_CMD", frame.signals["thruster_id"])
    return frame.name


class ConfigSchedule:
    """BENCH_CONFIG + BENCH_EPOCH raw values, due at t = 0 and every 10 s of sim time."""

    def __init__(self, tick_us, epoch_mjd_day, epoch_tod_us, run_id):
        self.frames = (("BENCH_CONFIG", {"tick_us": int(tick_us), "epoch_mjd_day": int(epoch_mjd_day)}),
                       ("BENCH_EPOCH", {"epoch_tod_us": int(epoch_tod_us), "run_id": int(run_id)}))
        self._last_period: int | None = None

    def due(self, t_us: int):
        period = t_us // CONFIG_PERIOD_US
        if period == self._last_period:
            return ()
        self._last_period = period
        return self.frames


@dataclass(frozen=True, slots=True)
class TickResult:
    """What the plant got for one tick."""

    tick: int
    t_us: int
    acked: bool                       # TICK_ACK echoing t_us arrived in time
    attempts: int                     # SYNC transmissions (1 = no retry)
    fresh: Mapping                    # command frames answering this tick, by command_key
    commands: Mapping                 # latest command held for each key (fresh or older)
    ack: DecodedFrame | None


@dataclass(frozen=True, slots=True)
class TickInput:
    """One flight-software cycle's input: the SYNC and the frames since the last tick."""

    tick_mod: int         # SYNC.tick_mod (tick mod 65536)
    t_us: int             # SYNC.t_us
    sync: DecodedFrame
    frames: tuple[DecodedFrame, ...]   # in arrival order, SYNC/TICK_END excluded
    expected_frames: int  # TICK_END.n_frames (frames the plant sent for this tick)


OnTick = Callable[[TickInput], Sequence[can.Message]]
