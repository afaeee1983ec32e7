"""The lockstep handshake between the plant (clock owner) and the flight software.

It owns the tick protocol, identical on every transport: the plant sends SYNC,
(BENCH_CONFIG + BENCH_EPOCH at start and every 10 s of sim time), the tick's
sample frames and TICK_END; the flight software runs one cycle on the frames
received since the previous tick, sends its actuator frames (each carrying
tick_mod mod 256) and TICK_ACK echoing SYNC.t_us.  The plant advances on that
ACK, or after a bounded number of SYNC resends (same t_us) proceeds with the
last commands it holds; a duplicate SYNC makes the flight software resend its
answer without stepping again.  In real-time mode the plant uses absolute
wall-clock deadlines t0 + k*dt/factor and never waits past them.  Both ends
count every loss, retry, late frame and timeout in ``stats``.  ``LossyBus``
is the seeded frame-dropping wrapper the tests use to prove it.

Both ends also check the other's traffic against the contract and count each
breach in ``stats`` under its own key and in the total ``contract_violations``
(the keys are ``SERVER_VIOLATIONS`` and ``CLIENT_VIOLATIONS``).  The plant takes
a command only inside its tick's window (after the tick's SYNC, up to the
TICK_ACK that closes the answer carrying it), once per tick and key; a TICK_ACK
acknowledges only when it echoes the tick's t_us and its n_cmds equals the
command frames of the answer it closes (those since the tick's SYNC or the last
TICK_ACK, a frame repeated unchanged by a resent answer counted once); more
TICK_ACKs for a tick than SYNCs sent for it, commands
for no recent tick or differing from the answer acknowledged, and frames on
the node's own ids are violations, never delivered.  The flight software takes
a SYNC only for a tick after the last one answered (at most ``MAX_TICK_GAP``
ahead, sim time moving forward by at most ``MAX_TICK_US`` a tick); a resend of
the answered tick is answered again, at most ``MAX_ANSWER_RESENDS`` times.
Frames on the node's own ids are seen where the pipe drops them as its own
echo (``FramePipe.stats['own_echo']``): on transports that do not echo a
sender's frames (python-can-remote, protocols.can_hub, socketcan, virtual;
``transport_echoes=False``, the default) each is someone else using the id.
"""
from __future__ import annotations

import time
from collections import Counter, OrderedDict
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Iterable, Mapping, Sequence

import can
import numpy as np

from protocols.can_codec import CanCodec, DecodedFrame
from protocols.transport import FramePipe

CONFIG_PERIOD_US = 10_000_000  # BENCH_CONFIG / BENCH_EPOCH repeat, sim time
COMMAND_MESSAGES = frozenset({"WHEEL_TORQUE_CMD_0", "WHEEL_TORQUE_CMD_1", "WHEEL_SPEED_CMD_0",
                              "WHEEL_SPEED_CMD_1", "THRUST_CMD", "MTQ_CMD"})


# contract checks (see the module docstring); every key also adds to contract_violations
SERVER_VIOLATIONS = ("commands_outside_tick", "commands_repeated", "commands_not_in_answer",
                     "acks_unsolicited", "own_id_frames")
CLIENT_VIOLATIONS = ("syncs_out_of_order", "syncs_conflicting", "syncs_flooded", "own_id_frames")
MAX_TICK_GAP = 1024          # ticks the plant may give up on between two answered ones
MAX_TICK_US = 10_000_000     # the longest tick period (0.1 Hz)
MAX_ANSWER_RESENDS = 32      # answers to repeated SYNCs of one tick (the plant retries a few times)
_RECENT_TICKS = 8            # ticks the plant remembers, to tell late answers from strays


def _violation(stats: Counter, key: str, n: int = 1) -> None:
    stats[key] += n
    stats["contract_violations"] += n


def _own_echo_violations(pipe, stats: Counter, seen: int, transport_echoes: bool) -> int:
    """Count the frames on the node's own ids the pipe dropped since ``seen`` as
    violations (a transport that echoes makes them indistinguishable from the echo).
    Returns the pipe's running total."""
    pipe_stats = getattr(pipe, "stats", None)
    if pipe_stats is None:
        return seen
    total = pipe_stats.get("own_echo", 0)
    if total > seen and not transport_echoes:
        _violation(stats, "own_id_frames", total - seen)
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
                _violation(st, "commands_not_in_answer")   # someone else's, in the window
        self._recent[rec.t8] = rec
        self._recent.move_to_end(rec.t8)
        if len(self._recent) > _RECENT_TICKS:
            self._recent.popitem(last=False)
        self._own_echo_seen = _own_echo_violations(self.pipe, st, self._own_echo_seen, self.transport_echoes)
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
                    _violation(st, "commands_repeated")   # the first one stands
                return None
            old = self._recent.get(t8)
            st["late_frames"] += 1
            if old is None:
                _violation(st, "commands_outside_tick")
            elif old.acked:
                held = old.delivered.get(command_key(d))
                if held is None or held.signals != d.signals:   # not a resend of the answer taken
                    _violation(st, "commands_outside_tick")
            return None
        if name == "TICK_ACK":
            t_us = d.signals["t_us"]
            if rec is not None and t_us == rec.t_us:
                rec.acks += 1
                if rec.acks > rec.syncs:
                    _violation(st, "acks_unsolicited")   # the fsw answers each SYNC once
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
                _violation(st, "acks_unsolicited")
            else:
                old.acks += 1
                if old.acks > old.syncs:
                    _violation(st, "acks_unsolicited")
            return None
        if name in self._own_names:
            _violation(st, "own_id_frames")
        else:
            st["other_frames"] += 1  # heartbeats, health: the bench logs them
        return None


@dataclass(frozen=True, slots=True)
class TickInput:
    """One flight-software cycle's input: the SYNC and the frames since the last tick."""

    tick_mod: int         # SYNC.tick_mod (tick mod 65536)
    t_us: int             # SYNC.t_us
    sync: DecodedFrame
    frames: tuple[DecodedFrame, ...]   # in arrival order, SYNC/TICK_END excluded
    expected_frames: int  # TICK_END.n_frames (frames the plant sent for this tick)


OnTick = Callable[[TickInput], Sequence[can.Message]]


class LockstepClient:
    """Flight-software side of the handshake.

    ``poll(timeout_s)`` reads frames (bounded: at most ``max_frames``), and
    when a tick's TICK_END arrives calls ``on_tick(TickInput)`` once, sends
    the returned command frames and TICK_ACK (``status()`` gives fsw_mode and
    degraded).  A repeated SYNC for an answered tick resends the stored answer
    without calling ``on_tick`` again.  Returns the number of ticks answered.
    """

    def __init__(self, pipe: FramePipe, codec: CanCodec, on_tick: OnTick,
                 status: Callable[[], tuple[int, int]] = lambda: (0, 0), *,
                 transport_echoes: bool = False):
        self.pipe, self.codec = pipe, codec
        self.on_tick, self.status = on_tick, status
        self.transport_echoes = transport_echoes
        self._own_names = frozenset(n for n, m in codec.messages.items() if "FSW" in m.senders)
        self._own_echo_seen = 0
        self._open: DecodedFrame | None = None        # SYNC of the tick being received
        self._frames: list[DecodedFrame] = []
        self._answered_t_us: int | None = None
        self._answered_tick_mod: int | None = None
        self._answer: list[can.Message] = []
        self._resends = 0
        self.stats = Counter({"contract_violations": 0})

    def poll(self, timeout_s: float = 0.0, max_frames: int = 1000) -> int:
        answered = 0
        wait = timeout_s
        for _ in range(max_frames):
            msg = self.pipe.recv(wait)
            if msg is None:
                break
            wait = 0.0 if answered else timeout_s
            answered += self._handle(msg)
            if answered:
                wait = 0.0
        self._own_echo_seen = _own_echo_violations(self.pipe, self.stats, self._own_echo_seen,
                                                   self.transport_echoes)
        return answered

    def _sync_in_order(self, d: DecodedFrame) -> bool:
        """A SYNC for a tick after the last one answered: tick_mod ahead by 1..MAX_TICK_GAP
        and sim time ahead by at most MAX_TICK_US per tick."""
        if self._answered_tick_mod is None:
            return True     # the first tick: nothing to hold it against
        gap = (d.signals["tick_mod"] - self._answered_tick_mod) % 65536
        dt_us = d.signals["t_us"] - self._answered_t_us
        return 1 <= gap <= MAX_TICK_GAP and 0 < dt_us <= gap * MAX_TICK_US

    def _handle(self, msg: can.Message) -> int:
        st = self.stats
        d = self.codec.decode(msg)
        if d is None:
            st["malformed"] += 1
            return 0
        if d.name == "SYNC":
            t_us = d.signals["t_us"]
            if t_us == self._answered_t_us:
                if d.signals["tick_mod"] != self._answered_tick_mod:
                    _violation(st, "syncs_conflicting")   # the answered tick's time, another tick
                    return 0
                if self._resends >= MAX_ANSWER_RESENDS:
                    _violation(st, "syncs_flooded")
                    return 0
                st["duplicate_syncs"] += 1
                self._resends += 1
                self.pipe.send(self._answer)
                st["answers_resent"] += 1
                return 0
            if self._open is not None and self._open.signals["t_us"] == t_us:
                if d.signals["tick_mod"] != self._open.signals["tick_mod"]:
                    _violation(st, "syncs_conflicting")
                else:
                    st["duplicate_syncs_open"] += 1
                return 0
            if not self._sync_in_order(d):
                _violation(st, "syncs_out_of_order")   # not the plant's next tick: ignored
                return 0
            st["syncs"] += 1
            # Ticks the plant gave up on (SYNC, TICK_END or our ACK lost for good)
            # show as a gap in tick_mod since the last tick answered.
            if self._answered_tick_mod is not None:
                st["missed_ticks"] += (d.signals["tick_mod"] - self._answered_tick_mod - 1) % 65536
            self._open = d
            return 0
        if d.name == "TICK_END":
            sync = self._open
            if sync is None or sync.signals["tick_mod"] != d.signals["tick_mod"] \
                    or sync.signals["t_us"] % (1 << 32) != d.signals["t_lo_us"]:
                st["orphan_tick_ends"] += 1  # its SYNC was lost or already answered
                return 0
            frames, self._frames, self._open = tuple(self._frames), [], None
            if len(frames) < d.signals["n_frames"]:
                st["sample_frames_lost"] += d.signals["n_frames"] - len(frames)
            elif len(frames) > d.signals["n_frames"]:
                st["frames_carried_over"] += len(frames) - d.signals["n_frames"]  # from a missed tick
            cmds = list(self.on_tick(TickInput(sync.signals["tick_mod"], sync.signals["t_us"],
                                               sync, frames, d.signals["n_frames"])))
            mode, degraded = self.status()
            ack = self.codec.encode("TICK_ACK", {"t_us": sync.signals["t_us"], "fsw_mode": mode,
                                                 "degraded": degraded, "n_cmds": len(cmds)})
            self._answer = cmds + [ack]
            self._answered_t_us = sync.signals["t_us"]
            self._answered_tick_mod = sync.signals["tick_mod"]
            self._resends = 0
            self.pipe.send(self._answer)
            st["ticks"] += 1
            st["commands_sent"] += len(cmds)
            return 1
        if d.name in self._own_names:
            _violation(st, "own_id_frames")   # someone else sending on the fsw's ids
            return 0
        # Samples of a tick whose SYNC was lost still belong to the next cycle.
        self._frames.append(d)
        st["frames"] += 1
        return 0


class DirectLink:
    """The ``direct`` run mode: the same tick, without a bus.

    ``step(tick, t_us, samples)`` takes the tick's samples as (message name,
    raw signals) pairs (``burst(t_us, samples)`` gives the same list with the
    BENCH_CONFIG / BENCH_EPOCH frames the schedule adds), builds exactly the ``TickInput`` the wire path would
    deliver (same frames, same order, same raw integers, BENCH_CONFIG /
    BENCH_EPOCH on the same schedule; receive timestamps 0.0), calls the flight
    software's ``on_tick`` and returns a ``TickResult`` from the command frames
    it returns, so a plant loop runs unchanged on either link.
    """

    def __init__(self, codec: CanCodec, on_tick: OnTick, *, tick_us: int,
                 epoch_mjd_day: int = 0, epoch_tod_us: int = 0, run_id: int = 0,
                 status: Callable[[], tuple[int, int]] = lambda: (0, 0)):
        self.codec, self.on_tick, self.status = codec, on_tick, status
        self.tick_us = int(tick_us)
        self._config = ConfigSchedule(self.tick_us, epoch_mjd_day, epoch_tod_us, run_id)
        self._commands: dict = {}
        self.stats = Counter({"contract_violations": 0})   # none possible without a bus

    def take_config_frames(self, t_us: int) -> int:
        """The BENCH_CONFIG / BENCH_EPOCH frames the tick at t_us carries, taken as sent
        (the schedule moves on to the next period, as `step` would) and counted: for a
        fast path that delivers the tick itself."""
        return len(self._config.due(t_us))

    def _frame(self, name: str, raw: Mapping[str, int]) -> DecodedFrame:
        if set(raw) != set(self.codec.signal_names(name)):
            raise ValueError(f"{name}: signals must be exactly {self.codec.signal_names(name)}")
        return DecodedFrame(name, MappingProxyType({k: int(v) for k, v in raw.items()}),
                            self.codec.ids[name], 0.0)

    def step(self, tick: int, t_us: int, samples: Sequence[tuple[str, Mapping[str, int]]] = ()) -> TickResult:
        sync = self._frame("SYNC", {"t_us": t_us, "tick_mod": tick % 65536})
        burst = [self._frame(n, raw) for n, raw in (*self._config.due(t_us), *samples)]
        cmds = list(self.on_tick(TickInput(tick % 65536, t_us, sync, tuple(burst), len(burst))))
        fresh = {}
        for f in cmds:
            # the flight software may answer with frames, or with (name, raw) pairs (no encoding)
            d = self._frame(*f) if isinstance(f, tuple) else self.codec.decode(f)
            if d is None or d.name not in COMMAND_MESSAGES or d.signals["tick_mod"] != tick % 256:
                self.stats["late_frames"] += 1
                continue
            fresh[command_key(d)] = d
        self._commands.update(fresh)
        mode, degraded = self.status()
        ack = self._frame("TICK_ACK", {"t_us": t_us, "fsw_mode": mode, "degraded": degraded,
                                       "n_cmds": len(cmds)})
        self.stats["ticks"] += 1
        self.stats["acked"] += 1
        return TickResult(tick, t_us, True, 1, MappingProxyType(fresh),
                          MappingProxyType(dict(self._commands)), ack)


class LossyBus(can.BusABC):
    """Test wrapper dropping a fraction of the frames of given ids, seeded.

    Drops on send (``drop_on='send'``) or on receive; ``stats['dropped']``
    counts drops, and ``stats[name-or-id]`` by arbitration id.  Forwards
    ``send_batch`` frame by frame through the drop decision.
    """

    def __init__(self, inner: can.BusABC, drop_ids: Iterable[int], fraction: float,
                 rng: np.random.Generator, drop_on: str = "send"):
        self.inner = inner
        self.drop_ids = frozenset(drop_ids)
        self.fraction = float(fraction)
        self.rng = rng
        self.drop_on = drop_on
        self.stats = Counter()
        self._inner_batch = getattr(inner, "send_batch", None)
        super().__init__(channel=getattr(inner, "channel_info", "lossy"))

    def _drop(self, msg: can.Message) -> bool:
        if msg.arbitration_id in self.drop_ids and self.rng.random() < self.fraction:
            self.stats["dropped"] += 1
            self.stats[msg.arbitration_id] += 1
            return True
        return False

    def send(self, msg: can.Message, timeout=None) -> None:
        if self.drop_on == "send" and self._drop(msg):
            return
        self.inner.send(msg, timeout)

    def send_batch(self, msgs: Sequence[can.Message]) -> None:
        keep = [m for m in msgs if not (self.drop_on == "send" and self._drop(m))]
        if not keep:
            return
        if self._inner_batch is not None:
            self._inner_batch(keep)
        else:
            for m in keep:
                self.inner.send(m)

    def _recv_internal(self, timeout):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            msg = self.inner.recv(remaining)
            if msg is None:
                return None, False
            if self.drop_on == "recv" and self._drop(msg):
                if deadline is not None and time.monotonic() >= deadline:
                    return None, False
                continue
            return msg, False

    def shutdown(self) -> None:
        super().shutdown()
