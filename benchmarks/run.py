"""`make bench-perf`: run every benchmarks/bench_*.py and write one flat JSON of figures.

Each module has `run() -> dict` returning named figures with the unit in the name
(`env_eval_us`, `plant_6dof_rtf` ...). Ratios that compare two things are measured
side by side in the same run. A module that fails is recorded under `errors` and
the others still run, so one broken benchmark never hides the rest.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "results.json"))
    ap.add_argument("--only", nargs="*", help="module names (bench_env_a ...) to run")
    ap.add_argument("--merge", action="store_true",
                    help="keep the figures of modules not run from the existing --out file (each module's "
                         "figures stay those of one run of it; `modules` says when and on which commit)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(HERE.parent))
    results: dict = {}
    errors: dict = {}
    modules: dict = {}
    names = sorted(p.stem for p in HERE.glob("bench_*.py"))
    if args.only:
        names = [n for n in names if n in args.only]
    for name in names:
        t0 = time.perf_counter()
        print(f"[bench-perf] {name} ...", flush=True)
        try:
            mod = importlib.import_module(f"benchmarks.{name}")
            figures = mod.run()
        except Exception:  # noqa: BLE001 - record and go on
            errors[name] = traceback.format_exc(limit=5)
            print(errors[name], file=sys.stderr)
            continue
        for k, v in figures.items():
            if k in results:
                raise SystemExit(f"benchmark figure {k!r} reported twice ({name})")
            results[k] = v
        modules[name] = {"figures": sorted(figures), "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                         "commit": _commit(), "load_average_1min": os.getloadavg()[0],
                         "wall_s": round(time.perf_counter() - t0, 1)}
        print(f"[bench-perf] {name}: {len(figures)} figures in {time.perf_counter() - t0:.1f} s", flush=True)
    if args.merge and Path(args.out).exists():
        old = json.loads(Path(args.out).read_text())
        kept = {m: info for m, info in old.get("modules", {}).items() if m not in modules}
        if "modules" not in old:   # a file from before per-module records: its figures, as one earlier run
            skip = {"machine_cpus", "machine_python", "errors", "modules"}
            kept["earlier_run"] = {"figures": sorted(k for k in old if k not in skip and k not in results),
                                   "commit": "before per-module records"}
        for info in kept.values():
            results.update({k: old[k] for k in info["figures"] if k in old and k not in results})
        modules = {**kept, **modules}
    results["modules"] = modules
    results["machine_cpus"] = os.cpu_count()
    results["machine_python"] = platform.python_version()
    if errors:
        results["errors"] = errors
    Path(args.out).write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"[bench-perf] wrote {args.out}")
    return 1 if errors else 0


if __name__ == "__main__":
    raise SystemExit(main())
