"""The plant's links to the flight software: `direct` (decoded samples) and a python-can bus.

`DirectPlantLink` runs the flight-software core on the samples the wire would carry
(protocols.lockstep.DirectLink builds exactly that input); `BusLink` is the plant's
end of the lockstep on a python-can bus (inprocess or hil), with real-time pacing on
absolute deadlines and the checks that end a run when the flight software dies or
hangs, or the bus relay stops relaying. Every wait here has a time limit. Both offer
the same interface (`Link`: `exchange`, `check_peer`, `stats`, `close`) and are
registered by kind (`LINKS`, `open_link`), as python-can registers its bus back-ends;
the transport under a bus link is chosen by configuration too
(`protocols.transport.open_bus`, its `BUS_BACKENDS` table and python-can's own).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Protocol

import can

from bench.outputs.records import CanLog
from firmware_sim.process import FswRunner
from protocols.can_codec import CanCodec
from protocols.lockstep import DirectLink, LockstepServer
from protocols.transport import FramePipe

class RunAborted(Exception):
    """The run ends early; `reason` is the summary's end_reason."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason, self.detail = reason, detail

# ------------------------------------------------------------------------------ links

class Link(Protocol):
    """What the tick loop needs of a link to the flight software."""

    stats: dict

    def exchange(self, tick: int, t_us: int, samples: list, bookkeeping=None) -> list:
        """The tick's samples out, the flight software's command frames back."""

    def check_peer(self) -> None:
        """Raise RunAborted when the flight software can no longer answer."""

    def close(self) -> None:
        """Release what the link holds (its bus); safe to call twice."""


LINKS: dict[str, Callable[..., Link]] = {}


def register_link(kind: str):
    """Class decorator: the link `open_link(kind, ...)` builds."""
    def add(cls):
        LINKS[kind] = cls
        return cls
    return add


def open_link(kind: str, *args, **kw) -> Link:
    try:
        cls = LINKS[kind]
    except KeyError:
        raise ValueError(f"link kind {kind!r}: expected one of {', '.join(sorted(LINKS))}") from None
    return cls(*args, **kw)


def epoch_config(plant) -> tuple[int, int]:
    """(MJD day, UTC time of day in µs) of the scenario epoch, for BENCH_CONFIG/EPOCH."""
    e = plant.epoch
    mjd = (e.jd1_utc - 2400000.5) + e.jd2_utc
    day = math.floor(mjd)
    return int(day), int(round((mjd - day) * 86400e6))

@register_link("direct")
class DirectPlantLink:
    """`direct` mode: the flight-software core on decoded samples, no encoding
    (protocols.lockstep.DirectLink builds exactly the input the wire would)."""

    def __init__(self, runner: FswRunner, codec: CanCodec, plant, can_log: CanLog):
        self.runner, self.codec, self.can_log = runner, codec, can_log
        day, tod = epoch_config(plant)
        self.link = DirectLink(codec, self._on_tick, tick_us=plant.tick_us, epoch_mjd_day=day, epoch_tod_us=tod,
                               status=runner.status)
        self.fsw_mode = 0
        self.cycle_s = 0.0  # wall time in the flight software's cycle (and its log), summed

    def _on_tick(self, tick_input) -> list:
        t0 = time.perf_counter()
        try:
            cmds = self.runner.fsw.cycle(tick_input.t_us, tick_input.tick_mod, tick_input.frames)
            self.runner.after_cycle(tick_input.t_us)
        except Exception as err:  # noqa: BLE001 - the flight software's failure ends the run, named
            raise RunAborted("fsw_crashed", f"flight software raised {err!r}") from err
        self.cycle_s += time.perf_counter() - t0
        self._last = tick_input, cmds
        return cmds

    def exchange(self, tick: int, t_us: int, samples: list, bookkeeping=None) -> list:
        if bookkeeping is not None:
            bookkeeping()
        res = self.link.step(tick, t_us, samples)
        self.fsw_mode = res.ack.signals["fsw_mode"]
        if self.can_log.f is not None:  # the frames a bus would have carried, in wire order
            tick_input, cmds = self._last
            enc, t_s = self.codec.encode, t_us * 1e-6
            wire = [enc("SYNC", dict(tick_input.sync.signals))]
            wire += [enc(f.name, f.signals) for f in tick_input.frames]
            wire.append(enc("TICK_END", {"tick_mod": tick % 65536, "n_frames": min(len(tick_input.frames), 255),
                                         "t_lo_us": t_us % (1 << 32)}))
            wire += [enc(name, raw) for name, raw in cmds]
            wire.append(enc("TICK_ACK", dict(res.ack.signals)))
            for m in wire:
                self.can_log.write(t_s, m)
        return [(d.name, d.signals) for d in res.commands.values()]

    def check_peer(self) -> None:
        """The flight software runs inside `exchange`; its failures are raised there."""

    def close(self) -> None:
        """Nothing held: the flight software's log is the runner's to close."""

    @property
    def stats(self) -> dict:
        return dict(self.link.stats)

class LoggingPipe:
    """A FramePipe that writes every frame it sends and receives to the candump log, and
    notes the wall-clock instant each tick's first SYNC leaves (real-time jitter)."""

    def __init__(self, pipe: FramePipe, can_log: CanLog, sync_id: int):
        self.pipe, self.can_log = pipe, can_log
        self.bus = pipe.bus
        self.sync_id = sync_id
        self.t_s = 0.0
        self.sync_sent_at: float | None = None  # monotonic time of this tick's first SYNC
        self.while_waiting = None                # callable run once this tick's burst is sent
        self.stats = pipe.stats                  # the pipe's counters (own-id frames dropped), for the lockstep

    def send(self, frames) -> None:
        first = self.sync_sent_at is None and frames and frames[0].arbitration_id == self.sync_id
        if first:
            self.sync_sent_at = time.monotonic()
        self.pipe.send(frames)
        self.can_log.write_all(self.t_s, frames)
        if first and self.while_waiting is not None:
            # the flight software is computing its answer now: the plant's bookkeeping
            # (truth log) runs in that time instead of before the SYNC
            work, self.while_waiting = self.while_waiting, None
            work()

    def recv(self, timeout=0.0):
        msg = self.pipe.recv(timeout)
        if msg is not None:
            self.can_log.write(self.t_s, msg)
        return msg

def _sleep_precisely(wait_s: float, spin_s: float = 0.002) -> None:
    """Sleep, then spin the last `spin_s`: a plain sleep on a busy machine wakes up to
    several ms late, which would be the real-time jitter."""
    end = time.monotonic() + wait_s
    if wait_s > spin_s:
        time.sleep(wait_s - spin_s)
    while time.monotonic() < end:
        pass

@register_link("bus")
class BusLink:
    """The plant's end of the lockstep on a python-can bus (inprocess or hil).

    `alive()` says whether the flight software (process or thread) still runs, and
    `relay_problem()` what is wrong with the bus relay the bench serves (None when it
    runs, or there is none); a tick left unacknowledged makes `exchange` look at both
    at once, so a crash, a hang or a stopped relay ends the run within seconds instead
    of after every retry of every later tick.
    """

    def __init__(self, bus: can.BusABC, codec: CanCodec, plant, can_log: CanLog, realtime: float | None,
                 timeout_s: float = 0.5, fd: bool = False, hang_s: float = 3.0, transport_echoes: bool = False):
        self.codec, self.can_log = codec, can_log
        day, tod = epoch_config(plant)
        self.pipe = LoggingPipe(FramePipe(bus, ignore_ids=codec.ids_sent_by("PLANT"), fd_pack=fd), can_log,
                                codec.ids["SYNC"])
        self.server = LockstepServer(self.pipe, codec, tick_us=plant.tick_us, epoch_mjd_day=day, epoch_tod_us=tod,
                                     timeout_s=timeout_s, max_retries=3, realtime_factor=realtime,
                                     sleep=self._pace, transport_echoes=transport_echoes)
        self.realtime = realtime
        self.hang_s = hang_s
        self.alive = lambda: True
        self.describe_death = lambda: "the flight software stopped"
        self.relay_problem = lambda: None
        # (why) -> True when a watchdog restarted the flight software (the run goes on)
        self.recover = lambda why: False
        self.unacked_since: float | None = None
        self.fsw_mode = 0
        # real-time schedule as the lockstep keeps it: tick k due at t0 + (k - k0) dt / f, t0 = the first SYNC
        self._rt_t0: float | None = None
        self._rt_k0 = 0
        self.late_s: list[float] = []

    def _pace(self, wait_s: float) -> None:
        """Real-time pacing at the start of a tick only: the lockstep also waits out the
        rest of a tick once answered, but then the plant's work for the next tick would
        start at the deadline and make every SYNC late by it; waiting before the SYNC
        (the schedule t0 + k dt/f is the same) lets that work use the slack instead."""
        if self.pipe.sync_sent_at is None:
            _sleep_precisely(wait_s)

    def finish_pacing(self, n_ticks_run: int) -> None:
        """A real-time run lasts its sim time / factor: wait out the last tick."""
        if self.realtime and self._rt_t0 is not None:
            end = self._rt_t0 + (n_ticks_run - self._rt_k0) * self.server.tick_us * 1e-6 / self.realtime
            _sleep_precisely(end - time.monotonic())

    def exchange(self, tick: int, t_us: int, samples: list, bookkeeping=None) -> list:
        """One tick on the bus; `bookkeeping()` runs while the flight software computes."""
        frames = [self.codec.encode(name, raw) for name, raw in samples]
        self.pipe.t_s = t_us * 1e-6
        self.pipe.sync_sent_at = None
        self.pipe.while_waiting = bookkeeping
        started = time.monotonic()
        res = self.server.step(tick, t_us, frames)
        if self.realtime and self.pipe.sync_sent_at is not None:
            if self._rt_t0 is None:
                self._rt_t0, self._rt_k0 = self.pipe.sync_sent_at, tick
            due = self._rt_t0 + (tick - self._rt_k0) * self.server.tick_us * 1e-6 / self.realtime
            self.late_s.append(self.pipe.sync_sent_at - due)
        if self.pipe.while_waiting is not None:  # never sent (cannot happen on a working bus)
            self.pipe.while_waiting, work = None, self.pipe.while_waiting
            work()
        if res.acked:
            self.unacked_since = None
            self.fsw_mode = res.ack.signals["fsw_mode"]
        else:
            if self.unacked_since is None:
                self.unacked_since = started
            self.check_peer()
        return [(d.name, dict(d.signals)) for d in res.commands.values()]

    def check_peer(self) -> None:
        """Raise RunAborted when the flight software died or stopped answering, or the
        relay between the two stopped relaying."""
        if not self.alive():
            if self.recover(self.describe_death()):
                self.unacked_since = None
                return
            raise RunAborted("fsw_crashed", self.describe_death())
        if self.unacked_since is None:
            return
        relay = self.relay_problem()
        if relay:
            raise RunAborted("bus_failed", f"{relay}: ticks go unacknowledged")
        if time.monotonic() - self.unacked_since > self.hang_s:
            if self.recover(f"no tick acknowledged for {self.hang_s:.0f} s"):
                self.unacked_since = None
                return
            raise RunAborted("fsw_hung", f"no tick acknowledged for {self.hang_s:.0f} s")

    def wait_for_peer(self, timeout_s: float = 120.0) -> None:
        """Block until the flight software's first FSW_HEARTBEAT (it is ready for tick 0)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if not self.alive():
                raise RunAborted("fsw_crashed", f"during start-up: {self.describe_death()}")
            msg = self.pipe.recv(0.2)
            if msg is None:
                continue
            d = self.codec.decode(msg)
            if d is not None and d.name == "FSW_HEARTBEAT":
                return
        raise RunAborted("fsw_hung", f"no FSW_HEARTBEAT within {timeout_s:.0f} s of start-up")

    @property
    def stats(self) -> dict:
        return dict(self.server.stats)

    def close(self) -> None:
        """Shut the bus down (python-can's shutdown may be called again)."""
        self.pipe.bus.shutdown()

