"""`cubesat-bench run | doctor | replay | report`: the commands that run and inspect runs."""

from __future__ import annotations

import sys
from pathlib import Path


def default_out_dir(scn) -> Path:
    """--out, else the scenario's output.dir, else runs/<run.name> (docs/scenarios.md, [output])."""
    return Path(scn.output.dir) if scn.output.dir else Path("runs") / scn.run.name


def _run(args) -> int:
    from bench.run.options import RunOptionsError
    from bench.run.outdir import OutDirError
    from bench.run.runner import END_OK, RunOptions, run_scenario
    from bench.scenario import ScenarioError, load_scenario
    from plant.spacecraft import SpecError
    overrides = list(args.set or [])
    if args.seed is not None:
        overrides.append(f"run.seed={args.seed}")
    try:
        scn = load_scenario(args.scenario, overrides)
    except (ScenarioError, OSError) as err:
        print(err, file=sys.stderr)
        return 2
    # given as written: --out '' is refused by the output-folder check (Path('') would be '.')
    out_arg = args.out if args.out is not None else default_out_dir(scn)
    try:
        summary = run_scenario(scn, RunOptions(out_dir=out_arg, mode=args.mode, transport=args.transport,
                                               realtime=args.realtime, duration_s=args.duration,
                                               quiet=args.quiet, fsw_command=args.fsw,
                                               server_impl=args.relay, express=not args.no_express,
                                               overwrite=args.overwrite))
    except (ScenarioError, SpecError, RunOptionsError, OutDirError) as err:
        # refused before any process started or any file was written
        print(err, file=sys.stderr)
        return 2
    out = Path(out_arg)
    end = summary["end_reason"] + (f" ({summary['end_detail']})" if summary.get("end_detail") else "")
    print(f"{summary['scenario']}: {end} after {summary['sim_time_s']:.1f} s sim "
          f"in {summary['wall_time_s']:.1f} s wall ({summary['realtime_factor']:.0f}x real time in the tick loop), "
          f"{summary['ticks']} ticks, {summary['missed_ticks']} missed")
    if "realtime" in summary:
        rt = summary["realtime"]
        print(f"real time: factor {rt['achieved_factor']:.3f} of {rt['requested_factor']:g} requested, "
              f"tick jitter p99 {rt.get('tick_jitter_p99_ms', float('nan')):.2f} ms, {rt['overruns']} overruns")
    print(f"outputs in {out}/ (summary.json, truth.parquet, fsw.parquet, can.log, mavlink.tlog)")
    report = out / "report.html"
    if report.exists():
        print(f"report: {report.resolve()}")
    return 0 if summary["end_reason"] in END_OK else 1


def _doctor(args) -> int:
    """What transports exist on this machine and what `make run` uses (never fails)."""
    import importlib.metadata as md
    import socket
    from protocols.transport import RemoteServer, best_transport, vcan_available
    spec, why = best_transport()
    lines = ["transports:"]
    vcan = vcan_available("vcan0")
    lines.append(f"  socketcan:vcan0   {'available' if vcan else 'not available'} ({_socketcan_state(socket)})")
    for impl, name in (("hub", "protocols.can_hub"), ("can_remote", "python -m can_remote")):
        try:
            with RemoteServer(impl=impl) as srv:
                state = f"works (test server started on {srv.spec} and stopped)"
        except Exception as err:  # noqa: BLE001 - doctor reports, never fails
            state = f"could not start: {err}"
        lines.append(f"  remote ({name:20s}) {state}")
    lines.append("  virtual           available (one process only: --mode inprocess)")
    lines.append("")
    if spec.startswith("remote"):
        lines.append("`make run` (transport = \"auto\") uses: remote (python-can-remote protocol) on 127.0.0.1, "
                     "a free port per run,")
        lines.append("  served by the bench with protocols.can_hub (--relay can_remote: python-can-remote's own "
                     "server); plant frames CAN FD packed for the bundled flight software")
    else:
        lines.append(f"`make run` (transport = \"auto\") uses: {spec}")
    lines.append(f"  because: {why}")
    if not vcan:
        lines += [""] + _without_vcan_advice(socket)
    lines.append("")
    lines.append("versions: " + ", ".join(f"{p} {_version(md, p)}" for p in (
        "cubesat-bench", "mujoco", "python-can", "python-can-remote", "cantools", "pymavlink", "numpy", "numba")))
    print("\n".join(lines))
    return 0


# udp_multicast echoes a sender's own frames and needs multicast on a loopback, which a
# private network namespace gives without touching the host's interfaces
_NAMESPACE_RUN = ("unshare -rn sh -c 'ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo && "
                  "cubesat-bench run scenarios/quickstart.toml --transport udp_multicast:239.74.163.2'")


def _kernel_has_can(socket) -> bool:
    af_can = getattr(socket, "AF_CAN", None)
    if af_can is None:
        return False
    try:
        socket.socket(af_can, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        return False
    return True


def _socketcan_state(socket) -> str:
    if getattr(socket, "AF_CAN", None) is None:
        return "this Python has no socket.AF_CAN"
    if not _kernel_has_can(socket):
        return "this kernel has no CAN support: an AF_CAN socket cannot be opened"
    return "the kernel has SocketCAN"


def _without_vcan_advice(socket) -> list[str]:
    """What to do without vcan0: `make vcan` only where the kernel has CAN at all (it
    loads the vcan module and adds the interface); elsewhere the transports that need
    no kernel CAN."""
    if _kernel_has_can(socket):
        return ["to use SocketCAN: `make vcan` creates vcan0 (needs the vcan kernel module and root)"]
    return ["no kernel CAN here, so `make vcan` cannot help; a bus between processes without it:",
            "  python-can-remote on 127.0.0.1 (what `make run` uses: --transport auto, or remote)",
            "  udp_multicast inside a private network namespace, e.g.",
            f"    {_NAMESPACE_RUN}"]


def _version(md, package: str) -> str:
    try:
        return md.version(package)
    except md.PackageNotFoundError:
        return "not installed"


def _replay(args) -> int:
    from bench.run.replay import replay
    try:
        result = replay(Path(args.dir), set_params=args.set or [])
    except (ValueError, OSError) as err:  # a bad --set, an unreadable fsw_config.json
        print(err, file=sys.stderr)
        return 2
    print(result.message)
    return 0 if result.identical else 1


def _report(args) -> int:
    from bench.outputs.recover import NotARunDirectory, recover_run
    from bench.outputs.report import build_report
    if not Path(args.dir).is_dir():
        print(f"{args.dir}: not a folder — give a run's output folder (the --out of cubesat-bench run)",
              file=sys.stderr)
        return 2
    try:
        recovery = recover_run(args.dir)   # a killed run's streams first, so that there is something to plot
    except NotARunDirectory as err:
        print(err, file=sys.stderr)
        return 2
    if recovery.summary_written:
        print(recovery.message)
    path = build_report(Path(args.dir))
    print(f"report: {path}")
    return 0


def add_parsers(sub) -> None:
    r = sub.add_parser("run", help="run a scenario (hardware-in-the-loop style by default)")
    r.add_argument("scenario", help="scenario TOML, e.g. scenarios/quickstart.toml")
    r.add_argument("--out", help="output directory (default: output.dir or runs/<name>); it must be new or empty, "
                                 "see --overwrite")
    r.add_argument("--overwrite", action="store_true",
                   help="clear the output directory first when it holds a previous run (only a run's folder: "
                        "one with summary.json or scenario.json)")
    r.add_argument("--mode", choices=["hil", "inprocess", "direct"])
    r.add_argument("--transport", help="python-can transport: socketcan:vcan0, remote, virtual, pcan:..., auto")
    r.add_argument("--realtime", type=float, nargs="?", const=1.0, metavar="FACTOR",
                   help="pace to wall-clock deadlines (default factor 1); absent: lockstep as fast as possible")
    r.add_argument("--duration", type=float, help="simulated seconds (overrides run.duration_s)")
    r.add_argument("--seed", type=int)
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override any scenario key (repeatable)")
    r.add_argument("--fsw", metavar="COMMAND", help="foreign flight software to run instead of the bundled one "
                   "({can}, {config}, {out} are replaced; also in CUBESAT_BENCH_CAN/CONFIG/OUT/DBC)")
    r.add_argument("--relay", choices=["hub", "can_remote"], default="hub",
                   help="python-can-remote relay the bench starts when it serves the bus: protocols.can_hub "
                        "(default, faster) or python-can-remote's own server")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--no-express", action="store_true",
                   help="direct mode: run every tick through the Python path (no compiled express ticks; "
                        "same results, slower)")
    r.set_defaults(func=_run)
    d = sub.add_parser("doctor", help="what transports exist here and what `make run` would use")
    d.set_defaults(func=_doctor)
    p = sub.add_parser("replay", help="feed a run's recorded sensor frames to the current flight software")
    p.add_argument("dir", help="a run's output directory")
    p.add_argument("--set", action="append", metavar="FIELD=VALUE",
                   help="change a flight-software config field for the replay (e.g. kp_Nm=3e-4)")
    p.set_defaults(func=_replay)
    rp = sub.add_parser("report", help="rebuild report.html from a run's files")
    rp.add_argument("dir")
    rp.set_defaults(func=_report)
