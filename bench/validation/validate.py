"""Validation against the seed theses: run every reproduction case, write docs/validation.md.

This module owns the list of reproduced figures (thesis value, tolerance, the scenario
and overrides that reproduce it), the drivers that run them, and the validation
document: for every figure the thesis value, the bench value, the difference and the
command that reproduced it; for figures that cannot be reproduced, or are not run
yet, the reason. `cubesat-bench validate --out out/validation --doc docs/validation.md`
(`make validate`) runs them all; `--only NAME` runs the cases whose name starts with
NAME. The regression tests (tests/regression/test_seed*) assert the same figures on
short slices or single rows.

Two drivers: `run` is an ordinary `run_scenario` (the scenario file as any user runs
it); `open_loop_burn` steps the plant with the scenario's planned burn held on, for
seed thesis 000's open-loop Phase I, which the flight software cannot fly in the
orbit fidelity yet (it has no retrograde pointing there).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path


from bench.validation.cases import CASES, REPO, Case, CaseResult, add_attitude_cost
from bench.validation.doc import BEYOND_NOTES, SEED_NOTES, write_doc
from bench.validation.measures import (fall_time_s, mission_figures, raan_thrust_figures, run_open_loop_burn,
                                       seed000_phase2_energy_m2ps2, steady_figures)




# ------------------------------------------------------------------------------ running

def run_case(case: Case, out_root: Path) -> CaseResult:
    from bench.run.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario

    res = CaseResult(case)
    out = Path(out_root) / case.name
    try:
        scn = load_scenario(REPO / case.scenario, list(case.overrides))
        if case.driver == "run":
            summary = run_scenario(scn, RunOptions(out_dir=out, quiet=True, report=False, overwrite=True))
            if summary.get("end_reason") == "reentry":
                summary.setdefault("metrics", {})["fall_time_s"] = fall_time_s(summary)
            if case.steady_from_s is not None:
                summary.setdefault("metrics", {}).update(steady_figures(out, case.steady_from_s))
            if case.raan_burn:
                summary.setdefault("metrics", {}).update(raan_thrust_figures(out))
            if case.mission:
                summary.setdefault("metrics", {}).update(mission_figures(out))
            (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
        elif case.driver == "open_loop_burn":
            summary = run_open_loop_burn(scn, out, stop_energy_m2ps2=seed000_phase2_energy_m2ps2())
        else:
            raise ValueError(f"unknown driver {case.driver!r}")
    except Exception as err:  # noqa: BLE001 - a failed case is reported, the others still run
        res.error = repr(err)
        return res
    res.metrics = dict(summary.get("metrics", {}))
    res.end_reason = summary.get("end_reason", "")
    res.sim_time_s = float(summary.get("sim_time_s", math.nan))
    res.wall_time_s = float(summary.get("wall_time_s", math.nan))
    return res



def _load_previous(out_root: Path) -> tuple[dict[str, CaseResult], dict]:
    """Results of an earlier `validate` in the same folder (validation.json), by case name."""
    path = Path(out_root) / "validation.json"
    if not path.exists():
        return {}, {}
    data = json.loads(path.read_text())
    by_name = {c.name: c for c in CASES}
    prev = {}
    for d in data.get("cases", []):
        case = by_name.get(d["case"])
        if case is not None:
            prev[case.name] = CaseResult(case, d.get("metrics", {}), d.get("end_reason", ""),
                                         float(d.get("sim_time_s", math.nan)),
                                         float(d.get("wall_time_s", math.nan)), d.get("error", ""))
    return prev, data.get("phase2_cost", {})


def validate(out_root: Path, doc: Path | None, only: str | None = None, quiet: bool = False,
             doc_only: bool = False) -> list[CaseResult]:
    """Run the cases (all, or those starting with `only`), keep the results of earlier
    runs in the same folder for the others, write validation.json and the document.
    `doc_only`: run nothing, rebuild the document from validation.json."""
    out_root = Path(out_root)
    prev, cost = _load_previous(out_root)
    cases = [] if doc_only else [c for c in CASES if only is None or c.name.startswith(only)]
    for c in cases:
        t0 = time.perf_counter()
        r = run_case(c, out_root)
        prev[c.name] = r
        if not quiet:
            figs = ", ".join(f"{f.metric} = {r.metrics.get(f.metric, math.nan):.6g}" for f in c.figures)
            print(f"{c.name}: {r.end_reason or r.error} ({time.perf_counter() - t0:.1f} s): {figs}", flush=True)
    add_attitude_cost(prev)
    results = [prev[c.name] for c in CASES if c.name in prev]
    out_root.mkdir(parents=True, exist_ok=True)
    (out_root / "validation.json").write_text(json.dumps({"phase2_cost": cost, "cases": [
        {"case": r.case.name, "command": r.case.command(str(out_root)), "end_reason": r.end_reason,
         "error": r.error, "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s, "metrics": r.metrics,
         "figures": [{"label": f.label, "metric": f.metric, "thesis": f.thesis,
                      "bench": r.metrics.get(f.metric, math.nan),
                      "within": f.within(float(r.metrics.get(f.metric, math.nan)))} for f in r.case.figures]}
        for r in results]}, indent=1, default=float))
    if doc is not None:
        notes = {seed: [*SEED_NOTES.get(seed, ()), *BEYOND_NOTES.get(seed, ())]
                 for seed in {*SEED_NOTES, *BEYOND_NOTES}}
        notes["_fmt"] = cost
        write_doc(results, Path(doc), str(out_root), notes)
    return results


# ------------------------------------------------------------------------------ CLI

def add_parser(sub) -> argparse.ArgumentParser:
    """`cubesat-bench validate`: run the seed reproductions and write the validation document."""
    p = sub.add_parser("validate", help="run the seed-thesis reproductions and write docs/validation.md")
    p.add_argument("--out", default="out/validation", help="folder for the runs (one sub-folder per case)")
    p.add_argument("--doc", default=None, help="write the validation document here (e.g. docs/validation.md)")
    p.add_argument("--only", default=None, metavar="NAME", help="only the cases whose name starts with NAME")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--doc-only", action="store_true",
                   help="run nothing: rebuild the document from the folder's validation.json")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cli)
    return p


def _cli(args) -> int:
    if args.list:
        for c in CASES:
            print(f"{c.name:24s} {c.command(args.out)}")
        return 0
    results = validate(Path(args.out), Path(args.doc) if args.doc else None, args.only, args.quiet,
                       doc_only=args.doc_only)
    bad = [r.case.name for r in results if r.error]
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="cubesat-bench")
    sub = ap.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = ap.parse_args(["validate", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
