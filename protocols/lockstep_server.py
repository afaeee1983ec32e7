"""The plant's end of the lockstep handshake (the clock owner).

It owns ``LockstepServer``: sending each tick's SYNC, configuration frames, samples
and TICK_END; waiting for the flight software's TICK_ACK with bounded resends;
absolute wall-clock deadlines in real-time mode; and sorting every frame received
against the contract of ``protocols.lockstep`` (a command only inside its tick's
window, a TICK_ACK only when it closes the answer it counts), with what the plant
remembers of the last few ticks to tell late answers from strays.
"""
from __future__ import annotations

import time
from collections import Counter, OrderedDict
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Sequence

import can

from protocols.can_codec import CanCodec
from protocols.lockstep_contract import (COMMAND_MESSAGES, ConfigSchedule, TickResult, command_key,
                                         count_own_echo_violations, count_violation)
from protocols.transport import FramePipe

_RECENT_TICKS = 8            # ticks the plant remembers, to tell late answers from strays


@dataclass(slots=True)
class _TickRecord:
    """What the plant saw of one tick: SYNCs sent, TICK_ACKs received, its answer."""

    t8: int
    t_us: int
    syncs: int = 1
    acks: int = 0
    acked: bool = False
    answer: dict = field(default_factory=dict)     # the commands of the answer being received
    answer_frames: int = 0                          # its frames (resends of one not counted)
    delivered: dict = field(default_factory=dict)   # the acknowledged answer, by command_key
    earlier: dict = field(default_factory=dict)     # commands of answers not acknowledged

    def restart_answer(self) -> None:
        """A TICK_ACK closed the answer without acknowledging it: the next frames are a new one."""
        self.earlier.update(self.answer)
        self.answer, self.answer_frames = {}, 0


class LockstepServer:
    """Plant side of the handshake (the clock owner).

    ``step(tick, t_us, sample_frames)`` runs one tick and returns a
    ``TickResult``.  ``timeout_s`` bounds each wait for TICK_ACK; after
    ``max_retries`` resends the tick is given up.  ``realtime_factor`` (None =
    as fast as the flight software answers) turns on absolute deadlines.
    ``transport_echoes``: the bus returns a sender's own frames (udp_multicast),
    so frames on the plant's ids cannot be told from its echo.
    """

    def __init__(self, pipe: FramePipe, codec: CanCodec, *, tick_us: int,
                 epoch_mjd_day: int = 0, epoch_tod_us: int = 0, run_id: int = 0,
                 timeout_s: float = 0.1, max_retries: int = 5,
                 realtime_factor: float | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 transport_echoes: bool = False):
        self.pipe, self.codec = pipe, codec
        self.transport_echoes = transport_echoes
        self._own_names = frozenset(n for n, m in codec.messages.items() if "PLANT" in m.senders)
        self._own_echo_seen = 0
        self._recent: OrderedDict[int, _TickRecord] = OrderedDict()   # by tick mod 256
        self.tick_us = int(tick_us)
        self._config = ConfigSchedule(self.tick_us, epoch_mjd_day, epoch_tod_us, run_id)
        self.timeout_s = timeout_s
        self.max_retries = max_retries
        self.realtime_factor = realtime_factor
        self._clock, self._sleep = clock, sleep
        self._t0: float | None = None
        self._k0 = 0
        self._commands: dict = {}
        self.stats = Counter({"contract_violations": 0})

    # Wall-clock start of tick k in real-time mode (t0 + k*dt/factor).
    def _tick_start(self, tick: int) -> float:
        return self._t0 + (tick - self._k0) * (self.tick_us * 1e-6) / self.realtime_factor

    def step(self, tick: int, t_us: int, sample_frames: Sequence[can.Message] = ()) -> TickResult:
        codec, st = self.codec, self.stats
        deadline = None
        if self.realtime_factor:
            if self._t0 is None:
                self._t0, self._k0 = self._clock(), tick
            start = self._tick_start(tick)
            deadline = self._tick_start(tick + 1)
            now = self._clock()
            if now < start:
                self._sleep(start - now)
            elif now >= deadline:
                st["overruns"] += 1  # the plant itself is a whole tick late
        # whatever arrived between ticks is outside every tick's window
        while (msg := self.pipe.recv(0.0)) is not None:
            self._take(msg, None)
        sync = codec.encode("SYNC", {"t_us": t_us, "tick_mod": tick % 65536})
        burst = [codec.encode(n, raw) for n, raw in self._config.due(t_us)]
        burst.extend(sample_frames)
        end = codec.encode("TICK_END", {"tick_mod": tick % 65536, "n_frames": min(len(burst), 255),
                                        "t_lo_us": t_us % (1 << 32)})
        rec = _TickRecord(tick % 256, t_us)
        self.pipe.send([sync, *burst, end])
        st["ticks"] += 1
        st["sync_sent"] += 1
        st["frames_sent"] += len(burst) + 2

        ack = None
        attempts = 1
        while True:
            ack = self._wait_ack(rec, deadline)
            if ack is not None:
                break
            if attempts > self.max_retries or (deadline is not None and self._clock() >= deadline):
                st["timeouts"] += 1
                break
            self.pipe.send([sync, end])  # same t_us: the fsw answers idempotently
            attempts += 1
            rec.syncs += 1
            st["retries"] += 1
            st["sync_sent"] += 1
        fresh = rec.delivered
        self._commands.update(fresh)
        if ack is not None:
            st["acked"] += 1
        else:
            st["commands_unacknowledged"] += len(rec.answer) + len(rec.earlier)
        for key, d in rec.earlier.items():
            held = fresh.get(key)
            if ack is not None and (held is None or held.signals != d.signals):
                count_violation(st, "commands_not_in_answer")   # someone else's, in the window
        self._recent[rec.t8] = rec
        self._recent.move_to_end(rec.t8)
        if len(self._recent) > _RECENT_TICKS:
            self._recent.popitem(last=False)
        self._own_echo_seen = count_own_echo_violations(self.pipe, st, self._own_echo_seen, self.transport_echoes)
        if deadline is not None:
            now = self._clock()
            if now < deadline:
                self._sleep(deadline - now)
        return TickResult(tick, t_us, ack is not None, attempts, MappingProxyType(fresh),
                          MappingProxyType(dict(self._commands)), ack)

    def _wait_ack(self, rec: _TickRecord, deadline: float | None):
        limit = self._clock() + self.timeout_s
        if deadline is not None:
            limit = min(limit, deadline)
        while True:
            remaining = limit - self._clock()
            if remaining <= 0:
                return None
            msg = self.pipe.recv(remaining)
            if msg is None:
                return None
            ack = self._take(msg, rec)
            if ack is not None:
                return ack

    def _take(self, msg: can.Message, rec: _TickRecord | None):
        """Sort one received frame against the contract; ``rec`` is the tick whose
        window is open (None between ticks).  Returns the TICK_ACK that acknowledges
        ``rec``, else None."""
        st = self.stats
        d = self.codec.decode(msg)
        if d is None:
            st["malformed"] += 1
            return None
        name = d.name
        if name in COMMAND_MESSAGES:
            t8 = d.signals["tick_mod"]
            if rec is not None and t8 == rec.t8:
                key = command_key(d)
                held = rec.answer.get(key)
                if held is None:
                    rec.answer[key] = d
                    rec.answer_frames += 1
                    st["commands_received"] += 1
                elif held.signals == d.signals:
                    # the answer again (to a resent SYNC): not a frame of its own
                    st["duplicate_commands"] += 1
                else:
                    rec.answer_frames += 1
                    count_violation(st, "commands_repeated")   # the first one stands
                return None
            old = self._recent.get(t8)
            st["late_frames"] += 1
            if old is None:
                count_violation(st, "commands_outside_tick")
            elif old.acked:
                held = old.delivered.get(command_key(d))
                if held is None or held.signals != d.signals:   # not a resend of the answer taken
                    count_violation(st, "commands_outside_tick")
            return None
        if name == "TICK_ACK":
            t_us = d.signals["t_us"]
            if rec is not None and t_us == rec.t_us:
                rec.acks += 1
                if rec.acks > rec.syncs:
                    count_violation(st, "acks_unsolicited")   # the fsw answers each SYNC once
                if d.signals["n_cmds"] == rec.answer_frames:
                    rec.acked = True
                    rec.delivered = rec.answer
                    return d
                # not the answer it claims to close (a frame lost, or not the fsw's)
                st["ack_cmd_count_mismatch"] += 1
                st["acks_refused"] += 1
                rec.restart_answer()
                return None
            if rec is not None:
                rec.restart_answer()
            st["late_frames"] += 1   # an answer to an earlier tick (duplicate or slow)
            st["stale_acks"] += 1
            old = next((r for r in self._recent.values() if r.t_us == t_us), None)
            if old is None:
                count_violation(st, "acks_unsolicited")
            else:
                old.acks += 1
                if old.acks > old.syncs:
                    count_violation(st, "acks_unsolicited")
            return None
        if name in self._own_names:
            count_violation(st, "own_id_frames")
        else:
            st["other_frames"] += 1  # heartbeats, health: the bench logs them
        return None
