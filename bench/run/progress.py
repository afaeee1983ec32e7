"""Progress line for long runs: sim time, real-time factor, ETA and flight mode on stderr.

This module owns the one status line a run shows while it goes. The run loop calls
:meth:`Progress.update` every tick, so the common call only counts down and returns:
the wall clock is read every ``check_every`` calls and the line is redrawn at most
every ``min_interval_s``. It draws nothing when the stream is not a terminal (logs,
CI, pipes) or when asked to be quiet, so nothing here can change a run's results.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def format_sim_time(t_s: float) -> str:
    """``h:mm:ss`` below a day, ``Nd hh:mm:ss`` from a day on; negative times get a sign."""
    sign = "-" if t_s < 0 else ""
    total = int(abs(t_s))
    days, rem = divmod(total, 86400)
    hours, rem = divmod(rem, 3600)
    minutes, seconds = divmod(rem, 60)
    if days:
        return f"{sign}{days}d {hours:02d}:{minutes:02d}:{seconds:02d}"
    return f"{sign}{hours}:{minutes:02d}:{seconds:02d}"


def format_line(sim_time_s: float, duration_s: float | None, wall_s: float, mode: str | None = None,
                width: int = 24) -> str:
    """The status line for one instant (pure, so it can be tested without a terminal)."""
    rtf = sim_time_s / wall_s if wall_s > 0 else 0.0
    parts = []
    if duration_s:
        fraction = min(max(sim_time_s / duration_s, 0.0), 1.0)
        filled = int(round(fraction * width))
        parts.append(f"{fraction * 100:5.1f}% [{'#' * filled}{'.' * (width - filled)}]")
        parts.append(f"{format_sim_time(sim_time_s)} / {format_sim_time(duration_s)}")
    else:
        parts.append(format_sim_time(sim_time_s))
    parts.append(f"RTF {rtf:,.1f}x" if rtf < 100 else f"RTF {rtf:,.0f}x")
    if duration_s and rtf > 0:
        parts.append(f"ETA {format_sim_time(max(duration_s - sim_time_s, 0.0) / rtf)}")
    if mode:
        parts.append(mode)
    return "  ".join(parts)


class Progress:
    """One status line on ``stream``; use as a context manager or call :meth:`close`.

    ``enabled=None`` means "if the stream is a terminal and not quiet".
    """

    def __init__(self, duration_s: float | None, *, quiet: bool = False, enabled: bool | None = None,
                 stream: TextIO | None = None, check_every: int = 64, min_interval_s: float = 0.25,
                 clock=time.monotonic):
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty()) and not quiet
        self.enabled = enabled and not quiet
        self.duration_s = duration_s
        self.check_every = max(int(check_every), 1)
        self.min_interval_s = min_interval_s
        self.mode: str | None = None
        self.redraws = 0
        self._clock = clock
        self._countdown = self.check_every
        self._start = clock()
        self._last_draw = -float("inf")
        self._last_sim_s = 0.0
        self._last_len = 0

    def update(self, sim_time_s: float) -> None:
        """Called every tick: cheap unless it is time to look at the clock."""
        self._countdown -= 1
        if self._countdown > 0 or not self.enabled:
            return
        self._countdown = self.check_every
        now = self._clock()
        if now - self._last_draw >= self.min_interval_s:
            self._last_sim_s = sim_time_s
            self._draw(now)

    def set_mode(self, mode: str | None) -> None:
        """Flight mode shown at the end of the line (drawn on the next redraw)."""
        self.mode = mode

    def close(self, sim_time_s: float | None = None) -> None:
        """Draw the final state and end the line."""
        if not self.enabled:
            return
        if sim_time_s is not None:
            self._last_sim_s = sim_time_s
        self._draw(self._clock())
        self.stream.write("\n")
        self.stream.flush()
        self.enabled = False

    def _draw(self, now: float) -> None:
        line = format_line(self._last_sim_s, self.duration_s, now - self._start, self.mode)
        pad = " " * max(self._last_len - len(line), 0)  # wipe the tail of a longer previous line
        self.stream.write(f"\r{line}{pad}")
        self.stream.flush()
        self._last_len = len(line)
        self._last_draw = now
        self.redraws += 1

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
