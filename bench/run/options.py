"""How to run a scenario (`RunOptions`), and the checks that refuse options before anything starts."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bench.scenario import Scenario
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

    out_dir: Path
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

def check_options(scn: Scenario, opts: RunOptions) -> None:
    """Refuse option combinations that cannot work, before any process or file exists."""
    mode = opts.mode or scn.run.mode
    if mode not in ("hil", "inprocess", "direct"):
        raise RunOptionsError(f"run.mode: {mode!r} is not one of hil, inprocess, direct")
    realtime = opts.realtime if opts.realtime is not None else scn.run.realtime_factor
    if realtime is not None and not realtime > 0:
        raise RunOptionsError(f"--realtime: the factor must be > 0, got {realtime}")
    if realtime is not None and mode == "direct":
        raise RunOptionsError("--realtime: real-time pacing is the lockstep's on a bus; use --mode hil or inprocess")
    if (opts.fsw_command or scn.fsw.command) and mode != "hil":
        raise RunOptionsError("--fsw: foreign flight software runs as a separate process: use --mode hil")
    if opts.duration_s is not None and not opts.duration_s > 0:
        raise RunOptionsError(f"--duration: must be > 0 s, got {opts.duration_s}")
    if opts.server_impl not in ("hub", "can_remote"):
        raise RunOptionsError(f"server_impl: {opts.server_impl!r} is not 'hub' or 'can_remote'")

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

