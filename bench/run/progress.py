"""What a run shows while it goes, on stderr: its start-up stages, then a tqdm progress bar.

This module owns the run's terminal output before the summary: one line per start-up
stage (`Progress.stage`: building the plant, compiling, starting the flight software,
each with the wall time since the start), then from `Progress.start` a tqdm bar of sim
time with the real-time factor, the ETA and the flight mode. The run loop calls
:meth:`Progress.update` every tick, so the common call only counts down and returns:
the wall clock is read every ``check_every`` calls and the bar is redrawn at most every
``min_interval_s``. tqdm draws it (terminal width, messages printed above the bar with
`tqdm.write`); the figures are ours, in sim time: ``h:mm:ss`` or ``Nd hh:mm:ss``, and
the RTF and ETA of the tick loop since `start`. Nothing is drawn when the stream is not
a terminal (logs, CI, pipes) or when asked to be quiet, so nothing here can change a
run's results.
"""

from __future__ import annotations

import shutil
import sys
import time
from typing import TextIO

from tqdm import tqdm

BAR_WIDTH = 24      # the bar of `format_line`; the live bar fills the line up to MAX_COLUMNS
MAX_COLUMNS = 100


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


def rate_figures(sim_time_s: float, duration_s: float | None, wall_s: float) -> dict:
    """The bar's figures for one instant (pure, so they can be tested without a terminal):
    `sim`, `dur` (sim times), `rtf` (sim s per wall s, text) and `eta` (wall time left)."""
    rtf = sim_time_s / wall_s if wall_s > 0 else 0.0
    eta = (format_sim_time(max(duration_s - sim_time_s, 0.0) / rtf)
           if duration_s and rtf > 0 else "?")
    return {"sim": format_sim_time(sim_time_s), "dur": format_sim_time(duration_s) if duration_s else "?",
            "rtf": f"{rtf:,.1f}x" if rtf < 100 else f"{rtf:,.0f}x", "eta": eta}


def format_line(sim_time_s: float, duration_s: float | None, wall_s: float, mode: str | None = None,
                width: int = BAR_WIDTH) -> str:
    """The bar's text for one instant as tqdm draws it with an ASCII bar of `width`."""
    fraction = min(max(sim_time_s / duration_s, 0.0), 1.0) if duration_s else 0.0
    return tqdm.format_meter(fraction * (duration_s or 1.0), duration_s or None, wall_s, ascii=True,
                             bar_format=_bar_format(width, duration_s), mode=mode or "",
                             **rate_figures(sim_time_s, duration_s, wall_s)).rstrip()


def _bar_format(width: int | None, duration_s: float | None) -> str:
    """The bar's layout; `width` None lets the bar fill what the figures leave of the line."""
    bar = "{bar}" if width is None else f"{{bar:{width}}}"
    if duration_s:
        return f"{{percentage:5.1f}}% |{bar}| {{sim}} / {{dur}}  RTF {{rtf}}  ETA {{eta}}  {{mode}}"
    return "{sim}  RTF {rtf}  {mode}"


class _SimBar(tqdm):
    """tqdm with the figures of `rate_figures` (sim time, RTF and ETA of the tick loop)."""

    def __init__(self, *args, figures: dict, **kwargs):
        self.figures = figures   # tqdm draws once while constructing
        super().__init__(*args, **kwargs)

    @property
    def format_dict(self):
        return {**super().format_dict, **self.figures}


class Progress:
    """Start-up stages, then one progress bar on ``stream``; use as a context manager or
    call :meth:`close`. ``enabled=None`` means "if the stream is a terminal and not quiet"."""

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
        self.stages: list[str] = []
        self._clock = clock
        self._t_created = clock()
        self._countdown = self.check_every
        self._start = self._t_created
        self._last_draw = -float("inf")
        self._last_sim_s = 0.0
        self._bar: _SimBar | None = None

    def stage(self, what: str) -> None:
        """A start-up stage begins (shown at once: start-up can take seconds of compiling)."""
        self.stages.append(what)
        if self.enabled:
            self.stream.write(f"[{self._clock() - self._t_created:6.1f} s] {what}\n")
            self.stream.flush()

    def start(self) -> None:
        """The tick loop starts: the bar appears, its RTF and ETA count from now."""
        self._start = self._clock()
        if self.enabled and self._bar is None:
            # a terminal that reports no size (0 x 0) would get a bar-less line, or none
            size = shutil.get_terminal_size()
            ncols, nrows = min(size.columns or MAX_COLUMNS, MAX_COLUMNS), size.lines or 24
            self._bar = _SimBar(total=self.duration_s or None, file=self.stream, ascii=True, leave=True,
                                ncols=ncols, nrows=nrows, mininterval=0.0, miniters=0, delay=0,
                                bar_format=_bar_format(None, self.duration_s),
                                figures=dict(rate_figures(0.0, self.duration_s, 0.0), mode=""))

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
        """Flight mode shown at the end of the bar (drawn on the next redraw)."""
        self.mode = mode

    def close(self, sim_time_s: float | None = None) -> None:
        """Draw the final state and end the line."""
        if not self.enabled:
            return
        if self._bar is None:   # the run ended during start-up: its stages said how far it got
            self.enabled = False
            return
        if sim_time_s is not None:
            self._last_sim_s = sim_time_s
        self._draw(self._clock())
        self._bar.close()
        self.enabled = False

    def _draw(self, now: float) -> None:
        if self._bar is None:
            self.start()
        bar = self._bar
        bar.figures = dict(rate_figures(self._last_sim_s, self.duration_s, now - self._start), mode=self.mode or "")
        total = self.duration_s
        bar.n = min(self._last_sim_s, total) if total else self._last_sim_s
        bar.refresh()
        self._last_draw = now
        self.redraws += 1

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
