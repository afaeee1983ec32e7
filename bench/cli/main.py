"""The `cubesat-bench` command line: run, env, model, doctor, replay, report, view, recover.

One entry point for everything a user does with the bench. Each subcommand lives in
its own module of `bench/`; this one only parses arguments and dispatches, so that
`--help` lists every feature in one place.
"""

from __future__ import annotations

import argparse
import sys


def _model(args) -> int:
    from plant.mjcf import spacecraft_mjcf
    from plant.spacecraft import SpecError, load_spacecraft
    try:
        spec = load_spacecraft(args.spacecraft)
    except SpecError as err:
        print(err, file=sys.stderr)
        return 2
    xml = spacecraft_mjcf(spec, timestep_s=args.timestep)
    if args.export:
        try:
            with open(args.export, "w") as f:
                f.write(xml)
        except OSError as err:
            print(f"--export {args.export}: {err.strerror} — give a file in a folder you can write", file=sys.stderr)
            return 2
        m, com, inertia = spec.mass_properties()
        print(f"wrote {args.export}: {spec.name}, {m:.4f} kg, CoM {com.round(5).tolist()} m, "
              f"{len(spec.wheels)} wheels, {len(spec.thrusters)} thrusters, {len(spec.all_plates())} plates")
    else:
        sys.stdout.write(xml)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from bench.cli import envquery, runcmd
    from bench.outputs import recover, view
    from bench.validation import validate
    ap = argparse.ArgumentParser(prog="cubesat-bench", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    runcmd.add_parsers(sub)
    envquery.add_parser(sub)
    validate.add_parser(sub)
    recover.add_parser(sub)
    view.add_parser(sub)
    from bench.campaign import cli as campaign_cli
    campaign_cli.add_parser(sub)
    m = sub.add_parser("model", help="write the MuJoCo model (MJCF) of a spacecraft spec")
    m.add_argument("spacecraft", help="spacecraft TOML, e.g. spacecraft/3u.toml")
    m.add_argument("--export", metavar="FILE", help="write the MJCF here (else to stdout)")
    m.add_argument("--timestep", type=float, default=0.1)
    m.set_defaults(func=_model)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "env":
        from bench.cli import envquery
        return envquery.run(args)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
