"""faults.parquet: the faults a run injected, and their marks on the report's plots.

One row per fault armed during the run (bench.run.faults.FaultLayer.records): its
index in the scenario's [[faults]] list, unit, type, the sim times it was armed and
disarmed (``t_start_s``, ``t_end_s``; NaN when it lasted to the end of the run), the
times the plan asked for, its parameters with defaults filled in (JSON) and how many
samples, commands or frames it changed or removed (``affected``). `read_faults` gives
the rows back, and `mark_faults` shades each fault's span on a matplotlib axes with
sim time on x: the report calls it once per time plot.
"""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

FAULTS_FILE = "faults.parquet"

_SCHEMA = pa.schema([("index", pa.int64()), ("unit", pa.string()), ("type", pa.string()),
                     ("t_start_s", pa.float64()), ("t_end_s", pa.float64()), ("planned_start_s", pa.float64()),
                     ("planned_end_s", pa.float64()), ("parameters", pa.string()), ("affected", pa.int64())])


def write_faults(out_dir: Path, rows: list[dict]) -> Path:
    """Write faults.parquet in `out_dir` (a table with its columns even when empty)."""
    path = Path(out_dir) / FAULTS_FILE
    table = pa.Table.from_pylist([{k: r[k] for k in _SCHEMA.names} for r in rows], schema=_SCHEMA)
    pq.write_table(table, str(path))
    return path


def read_faults(out_dir: Path) -> list[dict]:
    """The rows of a run's faults.parquet ([] for a run without one)."""
    path = Path(out_dir) / FAULTS_FILE
    if not path.exists():
        return []
    return pq.read_table(str(path)).to_pylist()


def mark_faults(ax, faults: list[dict], t_end_s: float | None = None) -> None:
    """Shade each fault's span on `ax` (x = sim time, s) and label it unit.type; a fault
    with no end runs to `t_end_s`, or to the right edge of the axes."""
    if not faults:
        return
    right = ax.get_xlim()[1] if t_end_s is None else t_end_s
    for k, f in enumerate(faults):
        end = f["t_end_s"]
        end = right if end is None or math.isnan(end) else end
        color = f"C{(k + 3) % 10}"
        ax.axvspan(f["t_start_s"], end, color=color, alpha=0.12, lw=0)
        ax.axvline(f["t_start_s"], color=color, lw=0.8, ls="--")
        ax.annotate(f"{f['unit']}.{f['type']}", (f["t_start_s"], 1.0), xycoords=("data", "axes fraction"),
                    xytext=(2, -10 - 9 * (k % 4)), textcoords="offset points", fontsize=7, color=color)
