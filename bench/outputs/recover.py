"""Recovering a run whose bench was killed: leftover streams to Parquet, a summary that says so.

A bench ended by SIGKILL (or a power cut) never reaches its clean-up: `truth.arrows`
(and `fsw.arrows` in `direct` / `inprocess`) stay Arrow streams, `can.log` may end in
half a line and `summary.json` is never written. `recover_run(dir)` converts every
leftover stream (`firmware_sim.log.recover_stream`: complete batches kept, a batch cut
short dropped), trims a half-written last line off `can.log`, writes an empty readable
table where a log never started, and, when there is no `summary.json`, writes one with
`end_reason = "killed"` (a stream was left unfinished: the bench died mid-run) or
`"unknown"` (nothing says how it ended), the sim time the records reach and what was
recovered. An existing summary is kept as it is. `cubesat-bench recover DIR` runs it;
`cubesat-bench report DIR` runs it first.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow.parquet as pq

from bench.outputs.records import write_empty_table
from firmware_sim.log import recover_stream

TABLES = ("truth", "fsw")
RUN_FILES = ("scenario.json", "fsw_config.json", "summary.json", "can.log") + tuple(
    f"{t}.{ext}" for t in TABLES for ext in ("arrows", "parquet"))


@dataclass
class Recovery:
    """What `recover_run` found and did in one output directory."""

    out_dir: Path
    actions: list[str] = field(default_factory=list)   # one line each, for the user
    summary_written: bool = False
    end_reason: str = ""

    @property
    def message(self) -> str:
        if self.summary_written:
            head = f"{self.out_dir}: recovered, end_reason {self.end_reason}"
        else:
            head = f"{self.out_dir}: summary.json kept (end_reason {self.end_reason or 'not given'})"
        lines = [f"  {a}" for a in self.actions] or ["  nothing else to recover"]
        return "\n".join([head] + lines)


class NotARunDirectory(ValueError):
    pass


def _trim_can_log(path: Path) -> int | None:
    """Cut a half-written last line off a candump log; the number of complete lines."""
    if not path.exists():
        return None
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with path.open("r+b") as f:
            f.truncate(end)
    return data.count(b"\n", 0, end)


def _table_extent(path: Path) -> tuple[int, float | None, int | None]:
    """(rows, last t_s, last tick) of a run table, (0, None, None) when unreadable or empty."""
    try:
        table = pq.read_table(path)
    except Exception:  # noqa: BLE001 - an unreadable table is reported, not fatal
        return 0, None, None
    if table.num_rows == 0:
        return 0, None, None
    last = {name: table.column(name)[-1].as_py() for name in ("t_s", "tick") if name in table.column_names}
    t_s = last.get("t_s")
    return table.num_rows, (float(t_s) if t_s is not None and math.isfinite(t_s) else None), last.get("tick")


def recover_run(out_dir: str | Path) -> Recovery:
    """Make what a run left readable, and say how it ended (module docstring).

    Raises NotARunDirectory when `out_dir` holds none of a run's files."""
    out = Path(out_dir)
    if not out.is_dir() or not any((out / name).exists() for name in RUN_FILES):
        raise NotARunDirectory(f"{out}: not a run's output directory (none of {', '.join(RUN_FILES)}); "
                               "give the --out directory of a `cubesat-bench run`")
    rec = Recovery(out)
    left_streams = []
    recovered = {}
    for name in TABLES:
        stream, parquet = out / f"{name}.arrows", out / f"{name}.parquet"
        if stream.exists():
            left_streams.append(stream.name)
            got = recover_stream(stream, parquet)
            if got.parquet is None:
                rec.actions.append(f"{stream.name}: unreadable ({got.problem}); left in place")
                recovered[parquet.name] = {"from": stream.name, "rows": 0, "problem": got.problem}
            else:
                cut = ", its last batch cut short and dropped" if got.cut_short else ""
                rec.actions.append(f"{stream.name} -> {parquet.name}: {got.rows} rows{cut}")
                recovered[parquet.name] = {"from": stream.name, "rows": got.rows, "cut_short": got.cut_short}
        if not parquet.exists():
            write_empty_table(parquet)
            rec.actions.append(f"{parquet.name}: no log was started; an empty table written")
            recovered.setdefault(parquet.name, {"rows": 0, "empty": True})
    can_lines = None
    log = out / "can.log"
    if log.exists():
        size = log.stat().st_size
        can_lines = _trim_can_log(log)
        if log.stat().st_size != size:
            rec.actions.append(f"can.log: a half-written last line cut off ({can_lines} frames kept)")

    summary_path = out / "summary.json"
    if summary_path.exists():
        try:
            rec.end_reason = str(json.loads(summary_path.read_text()).get("end_reason", ""))
        except (ValueError, OSError, AttributeError):
            rec.end_reason = ""
        return rec

    truth_rows, truth_t, truth_tick = _table_extent(out / "truth.parquet")
    fsw_rows, fsw_t, _ = _table_extent(out / "fsw.parquet")
    reached = max((t for t in (truth_t, fsw_t) if t is not None), default=None)
    summary = {}
    try:
        scn = json.loads((out / "scenario.json").read_text())
        run = scn.get("run", {}) if isinstance(scn, dict) else {}
        summary.update({k: run[k] for k in ("name", "seed", "mode", "fidelity") if k in run})
        if "name" in summary:
            summary["scenario"] = summary.pop("name")
    except (OSError, ValueError):
        pass
    if left_streams:
        reason = "killed"
        detail = (f"the bench ended without finishing its records ({', '.join(left_streams)} left as streams: "
                  f"killed, e.g. SIGKILL, or the machine stopped); records reach t = "
                  + (f"{reached:.1f} s" if reached is not None else "? (no complete row)"))
    else:
        reason = "unknown"
        detail = "no summary.json and no unfinished stream: nothing says how the run ended"
    summary.update({"end_reason": reason, "end_detail": detail, "recovered_by": "cubesat-bench recover",
                    "recovered": recovered, "sim_time_s": reached if reached is not None else 0.0,
                    "last_truth_tick": int(truth_tick) if truth_tick is not None else None,
                    "truth_rows": truth_rows, "fsw_rows": fsw_rows})
    if can_lines is not None:
        summary["can_frames"] = can_lines
    summary_path.write_text(json.dumps(summary, indent=1))
    rec.summary_written, rec.end_reason = True, reason
    rec.actions.append(f"summary.json: end_reason {reason}, records up to t = "
                       + (f"{reached:.1f} s" if reached is not None else "?"))
    return rec


def _recover_cmd(args) -> int:
    try:
        rec = recover_run(args.dir)
    except NotARunDirectory as err:
        print(err, file=sys.stderr)
        return 2
    print(rec.message)
    return 0


def add_parser(sub) -> None:
    r = sub.add_parser("recover", help="make a killed run's files readable (Arrow streams to Parquet) "
                                       "and write its summary.json if it has none")
    r.add_argument("dir", help="a run's output directory")
    r.set_defaults(func=_recover_cmd)
