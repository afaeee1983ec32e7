"""How to run a scenario (`RunOptions`), and the checks that refuse options before anything starts.

`check_options` is the one gate a run passes before it starts a process or writes a
file: the options themselves (each message names the option and what is expected),
the output folder (bench.run.outdir), and the parts the scenario names, built once
(bench.scenario.check_parts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from bench.run.outdir import check_out_dir
from bench.scenario import (
    MAX_DURATION_S,
    MAX_REALTIME_FACTOR,
    Scenario,
    check_parts,
    fsw_command_problem,
    n_ticks_of,
    transport_problem,
)
from bench.scenario.model import magnetic_window_problem
from plant.spacecraft import shown
from protocols.transport import best_transport

class RunOptionsError(ValueError):
    """Run options that cannot work together; raised before anything starts."""

# ------------------------------------------------------------------------------ options

@dataclass
class RunOptions:
    """How to run a scenario; None keeps the scenario's value.

    `server_impl`: the relay the bench starts when the transport is python-can-remote:
    "hub" (protocols.can_hub, the default: same protocol and clients as python-can-remote's
    server, a single-threaded relay measured 1.5-2x faster per tick, see docs/interface.md)
    or "can_remote" (`python -m can_remote`). `fd_pack`: send each tick's plant frames
    packed in CAN FD frames (docs/interface.md); None = on for the bundled flight software
    on python-can-remote, off for foreign flight code (which need not unpack them).
    """

    out_dir: Path | str
    mode: str | None = None
    transport: str | None = None
    realtime: float | None = None
    duration_s: float | None = None
    quiet: bool = False
    fsw_command: str | None = None
    report: bool = True
    server_impl: str = "hub"
    fd_pack: bool | None = None
    hang_s: float = 3.0
    startup_timeout_s: float = 120.0
    # direct mode: quiet ticks of an orbit-only mission in one compiled loop
    # (bench.run.express; bit-identical to the Python path)
    express: bool = True
    # a non-empty out_dir is refused unless this is set; then, if it is a run folder,
    # it is cleared first (bench.run.outdir)
    overwrite: bool = False

def check_options(scn: Scenario, opts: RunOptions) -> None:
    """Refuse option combinations that cannot work, before any process or file exists.

    Raises RunOptionsError (an option), OutDirError (the output folder) or
    ScenarioError (a part the scenario names cannot be built)."""
    mode = opts.mode or scn.run.mode
    if mode not in ("hil", "inprocess", "direct"):
        raise RunOptionsError(f"run.mode: {mode!r} is not one of hil, inprocess, direct")
    realtime = opts.realtime if opts.realtime is not None else scn.run.realtime_factor
    if realtime is not None and not (_finite(realtime) and 0.0 < realtime <= MAX_REALTIME_FACTOR):
        raise RunOptionsError(f"--realtime: {shown(realtime)} — expected a factor > 0 and <= {MAX_REALTIME_FACTOR:g} "
                              "(sim seconds per wall second)")
    if realtime is not None and mode == "direct":
        raise RunOptionsError("--realtime: real-time pacing is the lockstep's on a bus; use --mode hil or inprocess")
    if opts.fsw_command is not None:
        problem = fsw_command_problem(opts.fsw_command)
        if problem is not None:
            raise RunOptionsError(f"--fsw: {problem}")
    if (opts.fsw_command or scn.fsw.command) and mode != "hil":
        raise RunOptionsError("--fsw: foreign flight software runs as a separate process: use --mode hil")
    if opts.transport is not None:
        problem = transport_problem(opts.transport)
        if problem is not None:
            raise RunOptionsError(f"--transport: {problem}")
        if mode != "hil" and opts.transport not in ("auto", "virtual"):
            raise RunOptionsError(f"--transport: mode {mode!r} runs without an external bus, so {opts.transport!r} "
                                  "would be ignored — leave --transport out or use --mode hil")
    if opts.duration_s is not None:
        _check_duration(scn, opts.duration_s)
    if opts.server_impl not in ("hub", "can_remote"):
        raise RunOptionsError(f"server_impl: {opts.server_impl!r} is not 'hub' or 'can_remote'")
    check_out_dir(opts.out_dir, opts.overwrite)
    check_parts(scn, opts)


def _finite(value) -> bool:
    """A real number that is finite as a float (a 400-digit integer is not: it overflows)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _check_duration(scn: Scenario, duration_s: float) -> None:
    """--duration takes the bounds of run.duration_s (bench.scenario)."""
    if not (_finite(duration_s) and 0.0 < duration_s <= MAX_DURATION_S):
        raise RunOptionsError(f"--duration: {shown(duration_s)} — expected simulated seconds > 0 and "
                              f"<= {MAX_DURATION_S:g}")
    if n_ticks_of(duration_s, scn.run.tick_hz) < 1:
        raise RunOptionsError(f"--duration: {duration_s} s is shorter than one tick (1/run.tick_hz = "
                              f"{1.0 / scn.run.tick_hz:g} s) — expected at least {1.0 / scn.run.tick_hz:g} s")
    problem = magnetic_window_problem(scn, duration_s)
    if problem is not None:
        raise RunOptionsError(f"--duration: {problem}")

def resolve_transport(scn: Scenario, opts: RunOptions, mode: str) -> tuple[str, str, bool]:
    """(spec, why, the bench starts a python-can-remote relay for it)."""
    spec = opts.transport or scn.run.transport
    if mode == "inprocess":
        return "virtual:cubesat-inprocess", "inprocess mode: python-can's virtual bus inside this process", False
    if spec in ("auto", None):
        spec, why = best_transport()
        return spec, why, spec.startswith("remote")
    # "remote" without an address: the bench serves it; "remote:HOST:PORT" is someone else's server
    return spec, "chosen by the scenario or --transport", spec.strip() in ("remote", "remote:")

