"""The flight software's end of the lockstep handshake.

It owns ``LockstepClient``: gathering the frames of a tick between its SYNC and
TICK_END, calling the flight software's cycle once per tick, sending its command
frames and TICK_ACK, answering a resent SYNC with the stored answer (bounded), and
checking the plant's traffic against the contract of ``protocols.lockstep`` (SYNCs
in order, not conflicting, not flooding; no frames on the flight software's ids).
"""
from __future__ import annotations

from collections import Counter
from typing import Callable

import can

from protocols.can_codec import CanCodec, DecodedFrame
from protocols.lockstep_contract import (MAX_ANSWER_RESENDS, MAX_TICK_GAP, MAX_TICK_US, OnTick, TickInput,
                                         count_own_echo_violations, count_violation)
from protocols.transport import FramePipe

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
        self._own_echo_seen = count_own_echo_violations(self.pipe, self.stats, self._own_echo_seen,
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
                    count_violation(st, "syncs_conflicting")   # the answered tick's time, another tick
                    return 0
                if self._resends >= MAX_ANSWER_RESENDS:
                    count_violation(st, "syncs_flooded")
                    return 0
                st["duplicate_syncs"] += 1
                self._resends += 1
                self.pipe.send(self._answer)
                st["answers_resent"] += 1
                return 0
            if self._open is not None and self._open.signals["t_us"] == t_us:
                if d.signals["tick_mod"] != self._open.signals["tick_mod"]:
                    count_violation(st, "syncs_conflicting")
                else:
                    st["duplicate_syncs_open"] += 1
                return 0
            if not self._sync_in_order(d):
                count_violation(st, "syncs_out_of_order")   # not the plant's next tick: ignored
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
            count_violation(st, "own_id_frames")   # someone else sending on the fsw's ids
            return 0
        # Samples of a tick whose SYNC was lost still belong to the next cycle.
        self._frames.append(d)
        st["frames"] += 1
        return 0
