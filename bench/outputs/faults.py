"""faults.parquet: the faults a run injected, and their marks on the report's plots.

One row per fault armed during the run (bench.run.faults.FaultLayer.records): its
index in the scenario's [[faults]] list, unit, type, the sim times it was armed and
disarmed (``t_start_s``, ``t_end_s``; NaN when it lasted to the end of the run), the
times the plan asked for, its parameters with defaults filled in (JSON) and how many
samples, commands or frames it changed or removed (``affected``). `read_faults` gives
the rows back, `mark_faults` shades each fault's span on a matplotlib axes with sim
time on x (bench.outputs.plots marks every time plot), and `fault_table` gives the
report's table: each fault with the flight software's detection and recovery times.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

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


PROCESS_UNITS = ("fsw", "ground_link", "bus_server")
# the fsw.parquet isolation bits (firmware_sim.stages.modes.STALE_BIT) a sensor's fault shows in
SENSOR_KEYS = {"gps": ("gps",), "mag": ("mag",), "css": ("css",), "fss": ("fss",), "imu": ("gyro", "accel"),
               "tach": ("tach",)}


def _evidence(f: dict, fsw, det) -> np.ndarray:
    """Rows of `fsw` showing FDIR's answer to fault `f`: its sensor isolated, its wheel
    declared failed, or (a bus or another actuator fault, which may show anywhere) any
    decision, the detection counter counting up (a restarted life counts from 0 again)."""
    from firmware_sim.stages.modes import STALE_BIT

    def rising(flag: np.ndarray) -> np.ndarray:   # set now, not the row before: a new decision
        return flag & ~np.concatenate([[False], flag[:-1]])
    if f["unit"] in SENSOR_KEYS and "fdir_isolated_mask" in fsw.columns:
        bits = sum(1 << STALE_BIT[k] for k in SENSOR_KEYS[f["unit"]])
        return rising((fsw["fdir_isolated_mask"].to_numpy(np.int64) & bits) != 0)
    if f["unit"] == "wheel_drive" and "fdir_failed_wheel_mask" in fsw.columns:
        import json
        wheel = json.loads(f.get("parameters") or "{}").get("wheel")
        bits = (1 << int(wheel)) if wheel is not None else -1
        return rising((fsw["fdir_failed_wheel_mask"].to_numpy(np.int64) & bits) != 0)
    return np.diff(det, prepend=0.0) > 0


def fsw_lives(out_dir: Path):
    """fsw.parquet and the logs of the lives after watchdog restarts (fsw.restart-N.parquet)
    as one table in sim-time order, or None when there is none."""
    import pandas as pd
    out_dir = Path(out_dir)
    paths = [out_dir / "fsw.parquet"] + sorted(out_dir.glob("fsw.restart-*.parquet"),
                                               key=lambda p: int(p.stem.rsplit("-", 1)[1]))
    tables = [pd.read_parquet(p) for p in paths if p.is_file()]
    tables = [t for t in tables if len(t)]
    if not tables:
        return None
    return pd.concat(tables, ignore_index=True).sort_values("t_s", kind="stable").reset_index(drop=True)


def fault_table(faults: list[dict], fsw, summary: dict) -> list[dict]:
    """Each fault with what the flight software made of it: `detected_s`, the first
    FDIR decision at or after its start that answers it (its sensor newly isolated, its
    wheel newly declared failed; for a bus or another actuator fault any decision, `fdir_detections`
    counting up; for the flight software's own crash or hang, the watchdog's restart
    from summary.json), `detection_delay_s` from the
    start, and `recovered_s`, the first time from the fault's end (or its detection,
    for one lasting to the end) with nothing isolated and the mode it was in when the
    fault started (for a restart: the restart, which resumed from the persisted state);
    NaN where there was none. `how` says which evidence each time is from."""
    restarts = (summary.get("watchdog") or {}).get("restarts") or []
    have = fsw is not None and len(fsw) and {"t_s", "fdir_detections"} <= set(fsw.columns)
    t = fsw["t_s"].to_numpy(float) if have else np.array([])
    det = fsw["fdir_detections"].to_numpy(float) if have else np.array([])
    iso = fsw["fdir_isolated_mask"].to_numpy(float) if have and "fdir_isolated_mask" in fsw.columns else None
    mode = fsw["mode"].to_numpy(float) if have and "mode" in fsw.columns else None
    rows = []
    for f in faults:
        t0, t1 = float(f["t_start_s"]), f["t_end_s"]
        t1 = math.nan if t1 is None else float(t1)
        detected = recovered = math.nan
        how = ""
        if f["unit"] == "fsw":
            r = next((r for r in restarts if r["t_s"] >= t0 - 1e-9), None)
            if r is not None:
                detected = recovered = float(r["t_s"])
                how = f"watchdog restart, resumed from t = {r.get('resumed_from_t_s')} s"
        elif f["unit"] in PROCESS_UNITS:
            how = "not visible to FDIR"
            recovered = t1
        elif have:
            k0 = int(np.searchsorted(t, t0))
            if k0 < len(t):
                evidence = _evidence(f, fsw, det)
                hit = np.nonzero(evidence[k0:])[0]
                if len(hit):
                    detected = float(t[k0 + hit[0]])
                    how = "FDIR"
                nominal_mode = mode[k0 - 1] if mode is not None and k0 > 0 else None
                start = t1 if math.isfinite(t1) else detected
                if math.isfinite(start):
                    k1 = int(np.searchsorted(t, start))
                    ok = np.ones(len(t) - k1, bool)
                    if iso is not None:
                        ok &= iso[k1:] == 0
                    if nominal_mode is not None:
                        ok &= mode[k1:] == nominal_mode
                    good = np.nonzero(ok)[0]
                    if len(good):
                        recovered = float(t[k1 + good[0]])
            if not how:
                how = "no FDIR decision"
        rows.append({"index": int(f["index"]), "unit": f["unit"], "type": f["type"], "start_s": t0, "end_s": t1,
                     "detected_s": detected, "detection_delay_s": detected - t0, "recovered_s": recovered,
                     "how": how})
    return rows
