"""The soak: a long hil run at full speed with a fault plan running through it, and what it leaks or loses.

One quick-start run in `hil` over the bench's own python-can-remote relay (the
scenario's default traffic, no real-time pacing), `SOAK_SIM_S` of sim time (24 h;
the environment variable CUBESAT_BENCH_SOAK_S or `run(sim_s=...)` gives another
length), the flight computer's watchdog on (`fsw.watchdog_s`) and a fault plan
(`soak_plan`) spread over the run as fractions of it: two sensor faults, two
actuator faults, two bus faults and three process faults (the flight software
killed and hung, both restarted by the watchdog, and the ground link lost for a
while). A thread samples the resident memory (VmRSS, /proc) of every process of the
run every `SAMPLE_S` wall seconds: the bench (this process: plant, sensors, links),
each life of the flight software and the bus relay, against the sim time the flight
software last persisted (fsw_state.json). Figures:

- `soak_sim_s`, `soak_wall_s`, `soak_rtf` (sim time / wall time of the whole run);
- `soak_rss_slope_<bench|fsw|relay>_MB_per_h`: least-squares slope of resident
  memory against sim time, in MB per simulated hour, over each process's samples after
  its first `WARMUP_FRACTION` of sim time (allocator and cache warm-up); for the
  flight software the life that ran longest (a restart starts a fresh process);
- `soak_frames_sent` (frames the bench's end of the bus sent plus the frames it
  received from the flight software, counted by its FramePipe) and
  `soak_frames_logged` (lines of can.log, counted from the file): equal when no
  frame went unlogged;
- `soak_ticks`, `soak_ticks_acked`, `soak_ticks_lost` (ticks the lockstep gave up
  on after its retries, counted as such) and `soak_ticks_unaccounted` (ticks neither
  acknowledged nor counted lost: must be 0);
- `soak_faults_injected` (rows of faults.parquet), `soak_faults_survived` (those
  after which the run went on to its end: all of them when the run completed),
  `soak_watchdog_restarts`, `soak_end_reason_ok` (1 when the run completed);
- per fault k of the plan: `soak_fault_<k>_detected_after_s` (sim time from its start
  to the flight software's first FDIR decision, or the watchdog's restart) and
  `soak_fault_<k>_recovered_s` (sim time of recovery, bench.outputs.faults.fault_table),
  NaN where there was none; `soak_fault_<k>` names it (unit.type at start_s).

`measure(out)` computes the figures of a finished run directory (its memory samples
are kept in the run's soak_rss.json); `run()` makes the run; `python -m
benchmarks.bench_soak --faults-from DIR --merge-into RESULTS` adds the per-fault
figures of a kept run directory (CUBESAT_BENCH_SOAK_KEEP) to a results file.
docs/reliability.md (benchmarks/reliability_doc.py) quotes them.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench.run.processes import children_of

REPO = Path(__file__).resolve().parents[1]
QUICKSTART = REPO / "scenarios" / "quickstart.toml"
SOAK_SIM_S = 86400.0
SAMPLE_S = 5.0            # wall seconds between memory samples
WARMUP_FRACTION = 0.1     # of each process's sim span, left out of its slope
WATCHDOG_S = 5.0


def soak_plan(sim_s: float) -> list[dict]:
    """The fault plan of a soak of `sim_s`: each fault at a fixed fraction of the run."""
    def at(f: float) -> float:
        return round(f * sim_s, 1)
    return [
        {"unit": "mag", "type": "stuck", "start_s": at(0.05), "end_s": at(0.08)},
        {"unit": "gps", "type": "off", "start_s": at(0.30), "end_s": at(0.33)},
        {"unit": "wheel_drive", "type": "friction", "start_s": at(0.15), "end_s": at(0.20),
         "parameters": {"wheel": 0, "k": 3.0}},
        {"unit": "mtq_driver", "type": "reversed", "start_s": at(0.60), "end_s": at(0.62)},
        {"unit": "bus", "type": "loss", "start_s": at(0.40), "end_s": at(0.45),
         "parameters": {"rate": 0.2, "messages": ["CSS_A"]}},
        {"unit": "bus", "type": "delay", "start_s": at(0.70), "end_s": at(0.72),
         "parameters": {"delay_s": 0.3, "messages": ["TACH_0"]}},
        {"unit": "fsw", "type": "crash", "start_s": at(0.25)},
        {"unit": "ground_link", "type": "lost", "start_s": at(0.50), "end_s": at(0.55)},
        {"unit": "fsw", "type": "hang", "start_s": at(0.80)},
    ]


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def _kind(cmdline: str) -> str | None:
    if "firmware_sim" in cmdline:
        return "fsw"
    if "can_remote" in cmdline or "can_hub" in cmdline:
        return "relay"
    return None


class MemorySampler:
    """Resident memory of this process and its fsw / relay children, every `period_s`
    wall seconds, against the sim time in `out`/fsw_state.json: rows
    (process, pid, sim_s, rss_MB)."""

    def __init__(self, out: Path, period_s: float = SAMPLE_S):
        self.out, self.period_s = Path(out), period_s
        self.rows: list[tuple[str, int, float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="soak-rss", daemon=True)

    def sim_s(self) -> float | None:
        try:
            return float(json.loads((self.out / "fsw_state.json").read_text())["t_s"])
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def sample(self) -> None:
        t = self.sim_s()
        if t is None:
            return
        procs = [("bench", os.getpid())]
        procs += [(k, pid) for pid, cmd in children_of(os.getpid()).items() if (k := _kind(cmd))]
        for kind, pid in procs:
            rss = _rss_mb(pid)
            if rss is not None:
                self.rows.append((kind, pid, t, rss))

    def _loop(self) -> None:
        while not self._stop.wait(self.period_s):
            self.sample()

    def __enter__(self) -> MemorySampler:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=10.0)


def rss_slopes(rows, warmup_fraction: float = WARMUP_FRACTION) -> dict[str, float]:
    """MB per simulated hour of each process kind: the least-squares slope of each
    life (pid) after its warm-up; of several lives, the one spanning the most sim time.
    NaN where a kind has fewer than 3 samples after warm-up."""
    by_life: dict[tuple[str, int], list[tuple[float, float]]] = {}
    for kind, pid, t, rss in rows:
        by_life.setdefault((kind, pid), []).append((t, rss))
    best: dict[str, tuple[float, float]] = {}   # kind -> (span, slope)
    for (kind, _), pts in by_life.items():
        t = np.array([p[0] for p in pts])
        m = np.array([p[1] for p in pts])
        t0, t1 = t.min(), t.max()
        keep = t >= t0 + warmup_fraction * (t1 - t0)
        span = float(t1 - t0)
        if keep.sum() < 3 or np.ptp(t[keep]) <= 0:
            slope = math.nan
        else:
            slope = float(np.polyfit(t[keep] / 3600.0, m[keep], 1)[0])
        if kind not in best or (math.isnan(best[kind][1]) and not math.isnan(slope)) or \
                (span > best[kind][0] and not math.isnan(slope)):
            best[kind] = (span, slope)
    return {kind: slope for kind, (_, slope) in best.items()}


def count_can_log(path: Path) -> int:
    """Frames in a candump log: its non-empty lines."""
    n = 0
    with Path(path).open("rb") as f:
        for line in f:
            n += bool(line.strip())
    return n


def fault_figures(out: Path) -> dict:
    """Per fault of the run in `out`: what it was, detection delay and recovery time."""
    from bench.outputs.faults import fault_table, fsw_lives, read_faults
    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    fig: dict = {}
    for r in fault_table(read_faults(out), fsw_lives(out), summary):
        k = r["index"]
        fig[f"soak_fault_{k}"] = f"{r['unit']}.{r['type']} at {r['start_s']:.0f} s"
        # None (JSON null) where there was none
        fig[f"soak_fault_{k}_detected_after_s"] = r["detection_delay_s"] if math.isfinite(r["detection_delay_s"]) \
            else None
        fig[f"soak_fault_{k}_recovered_s"] = r["recovered_s"] if math.isfinite(r["recovered_s"]) else None
    return fig


def measure(out: Path, rows, wall_s: float) -> dict:
    """The soak figures of the finished run in `out`, with the memory samples `rows`."""
    import pandas as pd
    out = Path(out)
    s = json.loads((out / "summary.json").read_text())
    lock = s.get("lockstep", {})
    pipe = s.get("bus_pipe", {})
    faults = pd.read_parquet(out / "faults.parquet") if (out / "faults.parquet").exists() else pd.DataFrame()
    completed = s.get("end_reason") == "completed"
    ticks, acked, lost = int(s.get("ticks", 0)), int(lock.get("acked", 0)), int(lock.get("timeouts", 0))
    fig = {"soak_sim_s": float(s.get("sim_time_s", 0.0)), "soak_wall_s": float(wall_s),
           "soak_rtf": float(s.get("sim_time_s", 0.0)) / wall_s if wall_s > 0 else 0.0,
           "soak_frames_sent": int(pipe.get("sent", 0)) + int(pipe.get("received", 0)),
           "soak_frames_logged": count_can_log(out / "can.log"),
           "soak_ticks": ticks, "soak_ticks_acked": acked, "soak_ticks_lost": lost,
           "soak_ticks_unaccounted": ticks - acked - lost,
           "soak_faults_injected": int(len(faults)),
           "soak_faults_survived": int(len(faults)) if completed else
           int((faults["t_start_s"] < s.get("sim_time_s", 0.0) - 1.0).sum()) if len(faults) else 0,
           "soak_watchdog_restarts": len(s.get("watchdog", {}).get("restarts", [])),
           "soak_end_reason_ok": int(completed), "soak_memory_samples": len(rows)}
    for kind, slope in rss_slopes(rows).items():
        fig[f"soak_rss_slope_{kind}_MB_per_h"] = slope
    (out / "soak_rss.json").write_text(json.dumps(rows))
    fig.update(fault_figures(out))
    return fig


def soak(out: Path, sim_s: float) -> dict:
    """Run the soak into `out` and measure it."""
    from bench.run.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario, toml_literal
    overrides = {"run.mode": "hil", "run.transport": "remote", "run.duration_s": float(sim_s),
                 "fsw.watchdog_s": WATCHDOG_S, "faults": soak_plan(sim_s), "output.plots": False}
    scn = load_scenario(QUICKSTART, [f"{k}={toml_literal(v)}" for k, v in overrides.items()])
    t0 = time.perf_counter()
    with MemorySampler(out) as sampler:
        run_scenario(scn, RunOptions(out_dir=out, quiet=True, report=False))
    return measure(out, sampler.rows, time.perf_counter() - t0)


def run(sim_s: float | None = None) -> dict:
    sim_s = float(sim_s if sim_s is not None else os.environ.get("CUBESAT_BENCH_SOAK_S", SOAK_SIM_S))
    with tempfile.TemporaryDirectory(prefix="bench_soak_") as tmp:
        out = Path(tmp) / "soak"
        fig = soak(out, sim_s)
        keep = os.environ.get("CUBESAT_BENCH_SOAK_KEEP")   # a directory to copy the run's records to
        if keep:
            import shutil
            shutil.copytree(out, Path(keep), dirs_exist_ok=True, ignore=shutil.ignore_patterns("can.log"))
    return fig


def _merge_fault_figures(run_dir: Path, results: Path) -> None:
    """Add a kept soak run's per-fault figures to `results` (listed under bench_soak)."""
    r = json.loads(results.read_text())
    extra = fault_figures(run_dir)
    r.update(extra)
    info = r.setdefault("modules", {}).setdefault("bench_soak", {"figures": []})
    info["figures"] = sorted(set(info.get("figures", [])) | set(extra))
    results.write_text(json.dumps(r, indent=2, sort_keys=True) + "\n")


if __name__ == "__main__":
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faults-from", help="a kept soak run directory: only its per-fault figures")
    ap.add_argument("--merge-into", help="results.json to add them to (with --faults-from)")
    a = ap.parse_args()
    if a.faults_from:
        if a.merge_into:
            _merge_fault_figures(Path(a.faults_from), Path(a.merge_into))
        else:
            print(json.dumps(fault_figures(Path(a.faults_from)), indent=1))
    else:
        print(json.dumps(run(), indent=1))
