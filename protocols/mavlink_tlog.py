"""The tlog writer: every MAVLink message of a run in pymavlink's log format.

It owns ``TlogWriter``: an 8-byte big-endian microsecond timestamp and the raw
packet per message (the format MAVProxy, MAVExplorer and pymavlink read), stamped
on the clock it is given (wall time, or the mission clock, holding messages while
that clock is not known yet), never going back in time, flushed per message so a
crashed run still leaves a readable log.
"""
from __future__ import annotations

import math
import struct
import time
from pathlib import Path
from typing import Callable

MAX_HELD_TLOG_MESSAGES = 10_000   # held while the clock is unknown (a start-up's worth)


class TlogWriter:
    """Appends MAVLink messages to a .tlog file readable by mavutil.mavlink_connection.

    ``clock`` gives the stamp in Unix seconds: wall time by default (a live ground
    station's log), or a mission clock (the flight software's: scenario epoch + sim
    time), which may answer None while it is not known yet (before the epoch frames):
    messages are then held, up to MAX_HELD_TLOG_MESSAGES, and written with the first
    instant the clock gives; at ``close`` with the clock still unknown they are written
    with the wall time they were sent at, the only clock there was.  Stamps never go
    back: a log viewer plots the messages in the order they were sent."""

    def __init__(self, path: str | Path, clock: Callable[[], float | None] = time.time):
        self.path = Path(path)
        self._f = open(self.path, "ab")
        self.clock = clock
        self.count = 0
        self.dropped = 0          # held messages beyond MAX_HELD_TLOG_MESSAGES
        self._held: list[tuple[float, bytes]] = []
        self._last_us = 0

    def write(self, msg_or_buf, unix_s: float | None = None) -> None:
        buf = bytes(msg_or_buf if isinstance(msg_or_buf, (bytes, bytearray)) else msg_or_buf.get_msgbuf())
        t = self.clock() if unix_s is None else unix_s
        if t is None or not math.isfinite(t):
            if len(self._held) < MAX_HELD_TLOG_MESSAGES:
                self._held.append((time.time(), buf))
            else:
                self.dropped += 1
            return
        if self._held:
            self._write_held(lambda wall_s: t)
        self._write(t, buf)

    def _write(self, unix_s: float, buf: bytes) -> None:
        t_us = max(self._last_us, int(round(unix_s * 1e6)))
        self._last_us = t_us
        # pymavlink's tlog: big-endian uint64 Unix microseconds, then the packet.
        self._f.write(struct.pack(">Q", t_us) + buf)
        self._f.flush()  # a crashed run still leaves a readable log
        self.count += 1

    def _write_held(self, stamp: Callable[[float], float]) -> None:
        held, self._held = self._held, []
        for wall_s, buf in held:
            self._write(stamp(wall_s), buf)

    def close(self) -> None:
        if not self._f.closed:
            if self._held:
                self._write_held(lambda wall_s: wall_s)
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
