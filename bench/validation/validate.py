"""Validation against the seed theses: run every reproduction case, write docs/validation.md.

This module owns the list of reproduced figures (thesis value, tolerance, the scenario
and overrides that reproduce it), the drivers that run them, and the validation
document: for every figure the thesis value, the bench value, the difference and the
command that reproduced it; for figures that cannot be reproduced, or are not run
yet, the reason. `cubesat-bench validate --out out/validation --doc docs/validation.md`
(`make validate`) reruns every stale case (never run, failed, or run on other code or
another scenario than the checkout's: each result carries the commit, a hash of the
source it ran on, of what the case runs, and its scenario hash) and reuses the fresh
ones; `--only NAME`
reruns the cases whose name starts with NAME, `--force` all of them, `--stale` lists
what would be rerun. Beside the document it writes its data (docs/validation.json),
which tests/regression/test_seed_rows.py asserts row by row, on each case's fast slice
in `make test` and on the whole case when slow.

Two drivers: `run` is an ordinary `run_scenario` (the scenario file as any user runs
it); `open_loop_burn` steps the plant with the scenario's planned burn held on, for
seed thesis 000's open-loop Phase I, which the flight software cannot fly in the
orbit fidelity yet (it has no retrograde pointing there).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from bench.validation.cases import CASES, REPO, Case, CaseResult, add_attitude_cost
from bench.validation.doc import BEYOND_NOTES, SEED_NOTES, write_doc
from bench.validation.measures import (fall_time_s, mission_figures, phase_end_figures, raan_thrust_figures,
                                       run_open_loop_burn, run_orbit_filter_comparison,
                                       seed000_phase2_energy_m2ps2, steady_figures)




# ------------------------------------------------------------------------------ provenance

# What a validation run's numbers depend on besides its scenario and its case: the
# physics, the devices, the wire, the flight software, the runner, the metrics and the
# measures. The case definitions enter through case_hash (what a case runs, not how its
# rows are labelled), and the document's writer (doc.py) and this driver not at all:
# rewording a label, a tolerance or a note does not make a number stale.
SOURCE_PATHS = ("plant", "sensors", "protocols", "firmware_sim", "bench/run", "bench/scenario", "bench/outputs",
                "bench/validation/measures.py", "spacecraft")
_SOURCE_SUFFIXES = {".py", ".toml", ".csv", ".dbc", ".xml", ".json", ".txt", ".npz", ".npy", ".bin"}


def source_hash(repo: Path = REPO) -> str:
    """SHA-256 of every source and data file a run reads (SOURCE_PATHS, as they are on
    disk, modified or not): two results with the same hash came from the same code."""
    h = hashlib.sha256()
    for rel in SOURCE_PATHS:
        root = Path(repo) / rel
        files = [root] if root.is_file() else sorted(
            f for f in root.rglob("*") if f.is_file() and f.suffix in _SOURCE_SUFFIXES
            and "__pycache__" not in f.parts)
        for f in files:
            h.update(str(f.relative_to(repo)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def checkout_commit(repo: Path = REPO) -> str:
    """The commit the run was made on, with "+modified" when SOURCE_PATHS differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True,
                              timeout=30, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", *SOURCE_PATHS], cwd=repo,
                               capture_output=True, text=True, timeout=30, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+modified" if dirty else "")


def case_hash(case: Case) -> str:
    """SHA-256 of what the case runs: scenario file, overrides, driver, the figures it
    computes and its slice (not its labels, tolerances or notes)."""
    what = {"scenario": case.scenario, "overrides": list(case.overrides), "driver": case.driver,
            "steady_from_s": case.steady_from_s, "raan_burn": case.raan_burn, "mission": case.mission,
            "slice_s": case.slice_s}
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


def case_scenario_hash(case: Case) -> str:
    """The scenario hash (bench.scenario's, overrides applied) the case runs on."""
    from bench.scenario import load_scenario
    return load_scenario(REPO / case.scenario, list(case.overrides)).scenario_hash()


def stale_reason(prev: CaseResult | None, case: Case, src_hash: str) -> str:
    """Why an earlier result of `case` cannot be reused ("" when it can)."""
    if prev is None:
        return "not run"
    if prev.error:
        return "failed before"
    if prev.source_hash != src_hash:
        return "code changed"
    if prev.case_hash != case_hash(case):
        return "case changed"
    try:
        scn_hash = case_scenario_hash(case)
    except Exception as err:  # noqa: BLE001 - a scenario that no longer loads is stale, the run will say why
        return f"scenario does not load ({err})"
    if prev.scenario_hash != scn_hash:
        return "scenario changed"
    return ""


# ------------------------------------------------------------------------------ running

def _run_once(case: Case, scn, out: Path) -> dict:
    from bench.run.runner import RunOptions, run_scenario
    if case.driver == "run":
        summary = run_scenario(scn, RunOptions(out_dir=out, quiet=True, report=False, overwrite=True))
        if summary.get("end_reason") == "reentry":
            summary.setdefault("metrics", {})["fall_time_s"] = fall_time_s(summary)
        if summary.get("end_reason") == "fsw_target_reached":
            summary.setdefault("metrics", {}).update(phase_end_figures(out))
        if case.steady_from_s is not None and scn.run.duration_s > case.steady_from_s:
            summary.setdefault("metrics", {}).update(steady_figures(out, case.steady_from_s))
        if case.raan_burn:
            summary.setdefault("metrics", {}).update(raan_thrust_figures(out))
        if case.mission:
            summary.setdefault("metrics", {}).update(mission_figures(out))
        (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
        return summary
    if case.driver == "open_loop_burn":
        return run_open_loop_burn(scn, out, stop_energy_m2ps2=seed000_phase2_energy_m2ps2())
    if case.driver == "orbit_filters":
        return run_orbit_filter_comparison(scn, out)
    raise ValueError(f"case {case.name}: unknown driver {case.driver!r} "
                     "(use \"run\", \"open_loop_burn\" or \"orbit_filters\")")


def slice_overrides(case: Case) -> tuple[str, ...]:
    """The case cut to its fast slice (Case.slice_s of sim time)."""
    return (*case.overrides, f"run.duration_s={case.slice_s!r}")


def run_slice(case: Case, out: Path) -> dict:
    """The metrics of the case's fast slice (the regression tests rerun it in `make test`)."""
    from bench.scenario import load_scenario
    scn = load_scenario(REPO / case.scenario, list(slice_overrides(case)))
    return _numeric(_run_once(case, scn, Path(out)).get("metrics", {}))


def _numeric(metrics: dict) -> dict:
    return {k: float(v) for k, v in metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}


def run_case(case: Case, out_root: Path, with_slice: bool = True) -> CaseResult:
    from bench.scenario import load_scenario

    res = CaseResult(case)
    out = Path(out_root) / case.name
    res.source_hash = source_hash()
    res.case_hash = case_hash(case)
    res.commit = checkout_commit()
    try:
        scn = load_scenario(REPO / case.scenario, list(case.overrides))
        res.scenario_hash = scn.scenario_hash()
        summary = _run_once(case, scn, out)
        if with_slice and case.slice_s is not None:
            res.slice_metrics = run_slice(case, out / "slice")
    except Exception as err:  # noqa: BLE001 - a failed case is reported, the others still run
        res.error = repr(err)
        return res
    res.metrics = dict(summary.get("metrics", {}))
    res.end_reason = summary.get("end_reason", "")
    res.sim_time_s = float(summary.get("sim_time_s", math.nan))
    res.wall_time_s = float(summary.get("wall_time_s", math.nan))
    return res


def _result_from_json(case: Case, d: dict) -> CaseResult:
    return CaseResult(case, d.get("metrics", {}), d.get("end_reason", ""), float(d.get("sim_time_s", math.nan)),
                      float(d.get("wall_time_s", math.nan)), d.get("error", ""), commit=d.get("commit", ""),
                      source_hash=d.get("source_hash", ""), scenario_hash=d.get("scenario_hash", ""),
                      case_hash=d.get("case_hash", ""),
                      slice_metrics=d.get("slice_metrics", {}))


def _load_previous(out_root: Path) -> dict[str, CaseResult]:
    """Results of an earlier `validate` in the same folder (validation.json), by case
    name, with the provenance they were run on (reused only where stale_reason is "")."""
    path = Path(out_root) / "validation.json"
    if not path.exists():
        return {}
    by_name = {c.name: c for c in CASES}
    return {d["case"]: _result_from_json(by_name[d["case"]], d)
            for d in json.loads(path.read_text()).get("cases", []) if d.get("case") in by_name}


def results_json(results: list[CaseResult], out_root: str) -> dict:
    """What validation.json (and its committed copy beside the document) holds."""
    return {"cases": [
        {"case": r.case.name, "command": r.case.command(str(out_root)), "commit": r.commit,
         "source_hash": r.source_hash, "case_hash": r.case_hash, "scenario_hash": r.scenario_hash,
         "end_reason": r.end_reason,
         "error": r.error, "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s, "metrics": r.metrics,
         "slice_s": r.case.slice_s, "slice_metrics": r.slice_metrics,
         "figures": [{"label": f.label, "metric": f.metric, "kind": f.kind, "thesis": f.thesis,
                      "bench": None if f.undefined else r.metrics.get(f.metric, math.nan),
                      "within": f.within(float(r.metrics.get(f.metric, math.nan)))} for f in r.case.figures]}
        for r in results]}


def _save(out_root: Path, by_name: dict[str, CaseResult]) -> dict:
    results = [by_name[c.name] for c in CASES if c.name in by_name]
    data = results_json(results, str(out_root))
    out_root.mkdir(parents=True, exist_ok=True)
    tmp = out_root / "validation.json.tmp"
    tmp.write_text(json.dumps(data, indent=1, default=float))
    tmp.replace(out_root / "validation.json")
    return data


def validate(out_root: Path, doc: Path | None, only: str | None = None, quiet: bool = False,
             doc_only: bool = False, force: bool = False) -> list[CaseResult]:
    """Run the stale cases (those never run, failed, or run on other code or another
    scenario: `stale_reason`), reuse the fresh ones, write validation.json and the
    document (and its data, validation.json, beside it). `only`: rerun just the cases
    whose name starts with it. `force`: rerun every selected case. `doc_only`: run
    nothing, rebuild the document from validation.json."""
    out_root = Path(out_root)
    prev = _load_previous(out_root)
    src = source_hash()
    selected = [] if doc_only else [c for c in CASES if only is None or c.name.startswith(only)]
    t_all = time.perf_counter()
    for c in selected:
        why = "forced" if (force or only is not None) else stale_reason(prev.get(c.name), c, src)
        if not why:
            if not quiet:
                print(f"{c.name}: fresh (run on {prev[c.name].commit[:12]}), reused", flush=True)
            continue
        t0 = time.perf_counter()
        r = run_case(c, out_root)
        prev[c.name] = r
        _save(out_root, prev)    # after each case: an interrupted validate keeps what it ran
        if not quiet:
            figs = ", ".join(f"{f.metric} = {r.metrics.get(f.metric, math.nan):.6g}" for f in c.figures)
            print(f"{c.name} ({why}): {r.end_reason or r.error} ({time.perf_counter() - t0:.1f} s): {figs}",
                  flush=True)
    if not quiet and selected:
        print(f"validate: {time.perf_counter() - t_all:.0f} s", flush=True)
    add_attitude_cost(prev)
    results = [prev[c.name] for c in CASES if c.name in prev]
    data = _save(out_root, prev)
    if doc is not None:
        notes = {seed: [*SEED_NOTES.get(seed, ()), *BEYOND_NOTES.get(seed, ())]
                 for seed in {*SEED_NOTES, *BEYOND_NOTES}}
        write_doc(results, Path(doc), str(out_root), notes, current_source_hash=src)
        Path(doc).with_suffix(".json").write_text(json.dumps(data, indent=1, default=float) + "\n")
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
    p.add_argument("--force", action="store_true", help="rerun every selected case, fresh or not")
    p.add_argument("--stale", action="store_true", help="list the cases that would be rerun, and why, and exit")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cli)
    return p


def _cli(args) -> int:
    if args.list:
        for c in CASES:
            print(f"{c.name:24s} {c.command(args.out)}")
        return 0
    if args.stale:
        prev, src = _load_previous(Path(args.out)), source_hash()
        for c in CASES:
            why = stale_reason(prev.get(c.name), c, src)
            print(f"{c.name:32s} {why or 'fresh'}")
        return 0
    results = validate(Path(args.out), Path(args.doc) if args.doc else None, args.only, args.quiet,
                       doc_only=args.doc_only, force=args.force)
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
