"""`cubesat-bench run | doctor | replay | report`: the commands that run and inspect runs."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _run(args) -> int:
    from bench.runner import RunOptions, run_scenario
    from bench.scenario import ScenarioError, load_scenario
    from plant.spacecraft import SpecError
    overrides = list(args.set or [])
    if args.seed is not None:
        overrides.append(f"run.seed={args.seed}")
    try:
        scn = load_scenario(args.scenario, overrides)
    except ScenarioError as err:
        print(err, file=sys.stderr)
        return 2
    out = Path(args.out or scn.output.dir or Path("runs") / scn.run.name)
    try:
        summary = run_scenario(scn, RunOptions(out_dir=out, mode=args.mode, transport=args.transport,
                                               realtime=args.realtime, duration_s=args.duration,
                                               quiet=args.quiet, fsw_command=args.fsw))
    except SpecError as err:
        print(err, file=sys.stderr)
        return 2
    print(f"{summary['scenario']}: {summary['end_reason']} after {summary['sim_time_s']:.1f} s sim "
          f"in {summary['wall_time_s']:.1f} s wall ({summary['realtime_factor']:.0f}x real time), "
          f"{summary['ticks']} ticks, {summary['missed_ticks']} missed")
    print(f"outputs in {out}/ (summary.json, truth.parquet, fsw.parquet, can.log, mavlink.tlog)")
    report = out / "report.html"
    if report.exists():
        print(f"report: {report.resolve()}")
    return 0 if summary["end_reason"] in ("completed", "reentry", "propellant_exhausted") else 1


def _doctor(args) -> int:
    import importlib.metadata as md
    import socket
    from protocols.transport import RemoteServer, best_transport, vcan_available
    spec, why = best_transport()
    info = {"af_can": getattr(socket, "AF_CAN", None) is not None, "vcan0": vcan_available("vcan0")}
    try:
        with RemoteServer() as srv:
            info["remote_server"] = f"started on {srv.spec}"
    except Exception as err:  # noqa: BLE001 - doctor reports, never fails
        info["remote_server"] = f"could not start: {err}"
    info["make_run_transport"] = spec
    info["reason"] = why
    info["versions"] = {p: md.version(p) for p in ("cubesat-bench", "mujoco", "python-can", "python-can-remote",
                                                    "cantools", "pymavlink", "numpy", "numba")}
    print(json.dumps(info, indent=2))
    return 0


def _replay(args) -> int:
    from bench.replay import replay
    result = replay(Path(args.dir), set_params=args.set or [])
    print(result.message)
    return 0 if result.identical else 1


def _report(args) -> int:
    from bench.report import build_report
    path = build_report(Path(args.dir))
    print(f"report: {path}")
    return 0


def add_parsers(sub) -> None:
    r = sub.add_parser("run", help="run a scenario (hardware-in-the-loop style by default)")
    r.add_argument("scenario", help="scenario TOML, e.g. scenarios/quickstart.toml")
    r.add_argument("--out", help="output directory (default: output.dir or runs/<name>)")
    r.add_argument("--mode", choices=["hil", "inprocess", "direct"])
    r.add_argument("--transport", help="python-can transport: socketcan:vcan0, remote, virtual, pcan:..., auto")
    r.add_argument("--realtime", type=float, nargs="?", const=1.0, metavar="FACTOR",
                   help="pace to wall-clock deadlines (default factor 1); absent: lockstep as fast as possible")
    r.add_argument("--duration", type=float, help="simulated seconds (overrides run.duration_s)")
    r.add_argument("--seed", type=int)
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override any scenario key (repeatable)")
    r.add_argument("--fsw", metavar="COMMAND", help="foreign flight software to run instead of the bundled one "
                   "({can}, {config}, {out} are replaced)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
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
