"""Process faults against a running bench: how each run ends, how long it takes, what it leaves.

Each case starts `cubesat-bench run scenarios/quickstart.toml` as a subprocess (hil over
the bench's own relay unless the case says another mode), waits until the tick loop is
past 12 s of sim time (read from can.log, stamped epoch + sim time: records.can_log_sim_time_s), then does one
thing to it: SIGINT or SIGTERM to the bench in each mode, SIGKILL or SIGSTOP to the
flight software, SIGKILL or SIGSTOP to the bus relay, SIGKILL to the bench itself
(followed by `cubesat-bench recover`). Figures per case: `reliability_<case>_exit_s`
(wall time from the event to the bench's exit), `_end_reason_ok` (1 when summary.json
names the expected end), `_files_ok` (1 when summary.json, truth.parquet and
fsw.parquet open with pandas), `_leftover_processes` (processes the run started still
alive 5 s after the bench exited: must be 0), and `reliability_hangs` (cases whose bench
did not exit within 60 s: must be 0). docs/reliability.md quotes them.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.outputs.records import can_log_sim_time_s
from bench.run.processes import children_of

REPO = Path(__file__).resolve().parents[1]
QUICKSTART = REPO / "scenarios" / "quickstart.toml"
HANG_S = 60.0

# case -> (mode, what is done, expected end_reason)
CASES = {
    "sigint_hil": ("hil", "sigint_bench", "interrupted"),
    "sigint_inprocess": ("inprocess", "sigint_bench", "interrupted"),
    "sigint_direct": ("direct", "sigint_bench", "interrupted"),
    "sigterm_hil": ("hil", "sigterm_bench", "interrupted"),
    "fsw_killed": ("hil", "sigkill_fsw", "fsw_crashed"),
    "fsw_stopped": ("hil", "sigstop_fsw", "fsw_hung"),
    "relay_killed": ("hil", "sigkill_relay", "bus_failed"),
    "relay_stopped": ("hil", "sigstop_relay", "bus_failed"),
    "bench_killed": ("hil", "sigkill_bench", "killed"),
}


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _files_ok(out: Path) -> bool:
    import pandas as pd
    try:
        json.loads((out / "summary.json").read_text())
        pd.read_parquet(out / "truth.parquet")
        pd.read_parquet(out / "fsw.parquet")
        return True
    except Exception:  # noqa: BLE001 - any unreadable file is the figure
        return False


def run_case(name: str, root: Path) -> dict:
    mode, action, expected = CASES[name]
    out = root / name
    cmd = [sys.executable, "-m", "bench", "run", str(QUICKSTART), "--duration", "5000", "--out", str(out),
           "--quiet", "--mode", mode, "--set", "output.plots=false"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    started = []
    try:
        deadline = time.monotonic() + 180
        while can_log_sim_time_s(out / "can.log") < 12.0 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        kids = children_of(proc.pid)
        started = list(kids)
        fsw = [p for p, c in kids.items() if "firmware_sim" in c]
        relay = [p for p, c in kids.items() if "can_hub" in c or "can_remote" in c]
        target = {"bench": proc.pid, "fsw": fsw[0] if fsw else None, "relay": relay[0] if relay else None}
        how, who = action.split("_")
        t_event = time.monotonic()
        os.kill(target[who], {"sigint": signal.SIGINT, "sigterm": signal.SIGTERM, "sigkill": signal.SIGKILL,
                              "sigstop": signal.SIGSTOP}[how])
        try:
            proc.wait(timeout=HANG_S)
            hung = False
        except subprocess.TimeoutExpired:
            hung = True
        exit_s = time.monotonic() - t_event
        if name == "bench_killed":
            for pid in started:   # the bench's children die with it (die_with_parent); give them a moment
                deadline = time.monotonic() + 10
                while _alive(pid) and time.monotonic() < deadline:
                    time.sleep(0.05)
            subprocess.run([sys.executable, "-m", "bench", "recover", str(out)], cwd=REPO, capture_output=True,
                           timeout=120)
        time.sleep(5.0)
        leftover = sum(1 for pid in started if _alive(pid))
        try:
            end = json.loads((out / "summary.json").read_text()).get("end_reason")
        except (OSError, ValueError):
            end = None
        return {f"reliability_{name}_exit_s": exit_s, f"reliability_{name}_hung": int(hung),
                f"reliability_{name}_end_reason_ok": int(end == expected),
                f"reliability_{name}_files_ok": int(_files_ok(out)),
                f"reliability_{name}_leftover_processes": leftover}
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
        for pid in started:
            for sig in (signal.SIGCONT, signal.SIGKILL):
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass


def run() -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench_reliability_") as tmp:
        for name in CASES:
            out.update(run_case(name, Path(tmp)))
    out["reliability_hangs"] = sum(v for k, v in out.items() if k.endswith("_hung"))
    out["reliability_leftover_processes"] = sum(v for k, v in out.items() if k.endswith("_leftover_processes"))
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
