"""`cubesat-bench campaign`: run a campaign, rerun one member, rebuild the report.

    cubesat-bench campaign SCENARIO_OR_CAMPAIGN.toml --runs N --vary KEY=DIST ... --out DIR
    cubesat-bench campaign rerun DIR --index i
    cubesat-bench campaign report DIR

Exit codes: 0 done (every expectation met), 1 an expectation failed (or a rerun
differs from its row), 2 the campaign was refused before any run (the message names
the key or option), 130 interrupted (finished members are kept; the same command
resumes; SIGTERM is taken as an interrupt too).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("campaign", help="Monte Carlo campaigns and sweeps on Dask (also: campaign rerun DIR "
                                        "--index i, campaign report DIR)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("target", help="a scenario TOML or a campaign TOML; or 'rerun' / 'report'")
    p.add_argument("dir", nargs="?", help="with rerun / report: the campaign folder")
    p.add_argument("--runs", type=int, help="runs (per grid point, with grid dispersions); default 1")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                   help="disperse a scenario key: normal(mean, sigma[, low=, high=]) (sigma = 1 sigma), "
                        "uniform(low, high), loguniform(low, high), choice(a, b, ...), grid(v1, v2, ...), "
                        "inertia(sigma_frac, angle_deg), rotation(sigma_deg=|angle_deg=), cone(half_angle_deg), "
                        "box(half); repeatable")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a fixed scenario override of every member (as `run --set`)")
    p.add_argument("--expect", action="append", default=[], metavar="'METRIC OP VALUE [in P %]'",
                   help="an expectation, e.g. 'pointing_error_rms_deg < 1 in 99 %%' (JUnit XML in DIR)")
    p.add_argument("--out", help="campaign folder (the same folder resumes an interrupted campaign)")
    p.add_argument("--seed", type=int, help="campaign seed (default 0): member i's seed derives from it and i")
    p.add_argument("--mode", choices=["hil", "inprocess", "direct"], help="run mode of every member")
    p.add_argument("--duration", type=float, help="simulated seconds of every member")
    p.add_argument("--logs", choices=["none", "summary", "full"], help="per-run files kept (default summary)")
    p.add_argument("--workers", type=int, help="LocalCluster workers (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--recycle-after", type=int, help="restart a worker after this many runs (default 50)")
    p.add_argument("--index", type=int, help="with rerun: the member to rerun")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args) -> int:
    from bench.campaign.spec import CampaignError
    try:
        if args.target == "rerun":
            return _rerun(args)
        if args.target == "report":
            return _report(args)
        return _campaign(args)
    except CampaignError as err:
        print(err, file=sys.stderr)
        return 2


def _campaign(args) -> int:
    from bench.campaign.execute import run_campaign
    from bench.campaign.spec import build_spec
    if args.dir is not None:
        print(f"campaign: unexpected argument {args.dir!r} (options start with --)", file=sys.stderr)
        return 2
    spec = build_spec(Path(args.target), out=args.out, runs=args.runs, seed=args.seed, vary=args.vary,
                      sets=args.set, expect=args.expect, mode=args.mode, duration_s=args.duration, logs=args.logs,
                      workers=args.workers, scheduler=args.scheduler, recycle_after=args.recycle_after)
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a batch system's stop: keep what finished
    try:
        plan, table, verdicts = run_campaign(spec, quiet=args.quiet)
    except KeyboardInterrupt:
        print(f"interrupted: finished members are in {spec.out_dir}/runs.parquet; the same command resumes",
              file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    n = len(plan.members)
    ends = table["end_reason"].value_counts().to_dict() if not table.empty else {}
    print(f"{spec.name}: {len(table)} of {n} members in {spec.out_dir}/runs.parquet; ends: "
          + ", ".join(f"{k} {v}" for k, v in sorted(ends.items())))
    print(f"report: {(Path(spec.out_dir) / 'report.html').resolve()}")
    failed = [v for v in verdicts if not v["passed"]]
    for v in verdicts:
        print(f"{'pass' if v['passed'] else 'FAIL'}: {v['message']}")
    if verdicts:
        print(f"JUnit XML: {Path(spec.out_dir) / 'expectations.xml'}")
    return 1 if failed else 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _rerun(args) -> int:
    from bench.campaign.execute import rerun
    from bench.campaign.spec import CampaignError
    if args.dir is None or args.index is None:
        raise CampaignError("campaign rerun: give the campaign folder and --index, e.g. "
                            "cubesat-bench campaign rerun campaigns/alpha --index 3")
    old, new, diff = rerun(Path(args.dir), args.index, Path(args.out) if args.out else None)
    where = Path(args.out) if args.out else Path(args.dir) / "rerun"
    if diff:
        print(f"member {args.index}: rerun differs from its campaign row in {', '.join(diff)} "
              f"(rerun files in {where}/runs/{args.index})")
        return 1
    print(f"member {args.index}: rerun identical to its campaign row (seed {new['run_seed']}, "
          f"{new['end_reason']}; files in {where}/runs/{args.index})")
    return 0


def _report(args) -> int:
    from bench.campaign.report import build_report
    from bench.campaign.spec import CampaignError
    if args.dir is None:
        raise CampaignError("campaign report: give the campaign folder, e.g. cubesat-bench campaign report DIR")
    print(f"report: {build_report(Path(args.dir))}")
    return 0
