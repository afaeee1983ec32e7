"""The campaign folder: manifest, one row per finished member, the table, resume.

    DIR/manifest.json        the campaign spec, its hash, every member's seed and values,
                             the nominal values, which keys are read back, versions
    DIR/runs/i/row.json      member i's row, written once the member has ended (its presence
                             is what "finished" means to a resumed campaign)
    DIR/runs/i/...           the run's own files, as many as --logs asks for
    DIR/runs.parquet         every finished member's row, by index

A row holds the index, run seed, grid cell, end reason and message, sim and wall time,
the worker and its resident memory after the run, `sampled.<key>` and `applied.<key>`
for every dispersed key, and every metric of the run's summary under its own name.
Rows are JSON (floats round-trip exactly), so a table rebuilt from them is the same
whichever order the members finished in.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import pandas as pd

# columns that depend on the machine and the moment, not on the campaign
NONDETERMINISTIC = ("wall_time_s", "worker", "worker_rss_MB")
MANIFEST = "manifest.json"
TABLE = "runs.parquet"


def run_dir(out: Path, index: int) -> Path:
    return Path(out) / "runs" / str(index)


def write_json_atomic(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    os.replace(tmp, path)  # a reader sees the whole row or none


def read_row(out: Path, index: int) -> dict | None:
    path = run_dir(out, index) / "row.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def finished(out: Path, indices) -> set[int]:
    return {i for i in indices if read_row(out, i) is not None}


def versions() -> dict:
    import importlib.metadata as md
    import sys
    out = {"python": sys.version.split()[0]}
    for pkg in ("cubesat-bench", "mujoco", "numpy", "numba", "dask", "distributed", "pandas", "pyarrow"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def write_manifest(out: Path, plan, read_back: dict[str, bool]) -> None:
    """The manifest of a new campaign, or check that DIR holds this one (resume)."""
    from bench.campaign.spec import CampaignError
    path = Path(out) / MANIFEST
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except ValueError:
            old = {}
        if old.get("campaign_hash") != plan.campaign_hash:
            raise CampaignError(f"--out {out}: the folder holds another campaign (its manifest differs: "
                                "scenario, runs, seed, dispersions or --set) — give a new --out, or the same "
                                "options to resume it")
        return
    data = {
        "campaign": plan.spec.to_dict(), "campaign_hash": plan.campaign_hash, "scenario_hash": plan.scenario_hash,
        "nominal": plan.nominal, "grid_keys": plan.grid_keys, "read_back": read_back,
        "members": [{"index": m.index, "run_seed": m.run_seed, "cell": m.cell, "values": m.values,
                     "overrides": list(m.overrides)} for m in plan.members],
        "seeding": "run.seed = SeedSequence(seed, spawn_key=(i,)).generate_state(1)[0]; draws of key k from "
                   "SeedSequence(seed, spawn_key=(i, 1, crc32(k)))",
        "versions": versions(),
    }
    write_json_atomic(path, data)


def read_manifest(out: Path) -> dict:
    from bench.campaign.spec import CampaignError
    path = Path(out) / MANIFEST
    try:
        return json.loads(path.read_text())
    except OSError:
        raise CampaignError(f"{out}: no {MANIFEST} — not a campaign folder (written by `cubesat-bench "
                            "campaign ... --out DIR`)") from None
    except ValueError as err:
        raise CampaignError(f"{path}: unreadable ({err})") from None


_FIRST = ("index", "run_seed", "cell", "end_reason", "end_detail", "sim_time_s", *NONDETERMINISTIC)


def flatten(row: dict) -> dict:
    """One table row: the member's own columns, sampled.<key>, applied.<key>, then the metrics."""
    flat = {k: row[k] for k in _FIRST if k in row}
    flat.update({k: v for k, v in row.items() if k not in ("sampled", "applied", "metrics") and k not in flat})
    flat.update({f"sampled.{k}": v for k, v in row.get("sampled", {}).items()})
    flat.update({f"applied.{k}": v for k, v in row.get("applied", {}).items()})
    flat.update(row.get("metrics", {}))
    return flat


def write_table(out: Path, indices) -> pd.DataFrame:
    """runs.parquet from the rows of the finished members among `indices` (by index)."""
    rows = [r for r in (read_row(out, i) for i in sorted(indices)) if r is not None]
    df = pd.DataFrame([flatten(r) for r in rows])
    if not df.empty:
        df = df.sort_values("index", kind="stable").reset_index(drop=True)
    df.to_parquet(Path(out) / TABLE, index=False)
    return df


def read_table(out: Path) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / TABLE)


def same_value(a: Any, b: Any) -> bool:
    """Equality of two JSON-like values, NaN equal to NaN (a metric the run could not compute)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    return a == b


def row_differences(a: dict, b: dict) -> list[str]:
    """Keys whose values differ between two rows, the machine-dependent columns left out."""
    fa, fb = flatten(a), flatten(b)
    keys = (fa.keys() | fb.keys()) - set(NONDETERMINISTIC)
    return sorted(k for k in keys if not same_value(fa.get(k), fb.get(k)))
