"""The flight software's answer to faults: detection times, reactions, a watchdog restart.

One short quick-start run per fault class (the cases of tests/integration/test_fdir_run.py
and test_fsw_watchdog.py, here with their figures instead of their bounds): the
magnetometer stuck at 20 s while tumbling, GPS off from 30 s, the z wheel off at 1 s of
a slew, 30 % of the sensor frames lost from 5 s (direct mode, bit-identical to hil),
and the flight software killed at 12 s of a hil run with a 4 s watchdog. Detection
times are sim time from the fault to the first fsw.parquet row (2 Hz) showing it; the
restart's wall time is the bench's, on a shared 2-core machine.
"""

from __future__ import annotations

import json
import math
import os
import signal
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench.run.processes import children_of
from bench.testing import run_bench
from firmware_sim import nvm
from firmware_sim.stages.modes import STALE_BIT

QUICKSTART = "scenarios/quickstart.toml"


def _first_t(fsw, col: str, bit: int) -> float:
    hit = fsw[(fsw[col].to_numpy(int) >> bit) & 1 == 1]
    return float(hit["t_s"].iloc[0]) if len(hit) else math.nan


def _att_err_deg(run) -> np.ndarray:
    fsw = run.fsw.set_index("t_s")
    truth = run.truth.set_index("t_s").reindex(fsw.index)
    dot = np.abs(np.sum(fsw[["q_est_w", "q_est_x", "q_est_y", "q_est_z"]].to_numpy()
                        * truth[["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy(), axis=1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def _direct(root: Path, name: str, duration_s: float, plan: list, **over):
    return run_bench(QUICKSTART, root / name, **{"run.mode": "direct", "run.duration_s": duration_s,
                                                  "faults": plan, **over})


def _killed_hil(root: Path) -> dict:
    out = root / "watchdog"
    out.mkdir()
    seen: dict = {}

    def kill():
        while "pid" not in seen:
            try:
                state = json.loads((out / nvm.STATE_FILE).read_text())
            except (OSError, ValueError):
                state = None
            if state is not None and state["t_s"] >= 12.0:
                for pid, cmd in children_of(os.getpid()).items():
                    if "firmware_sim" in cmd:
                        os.kill(pid, signal.SIGKILL)
                        seen["pid"] = pid
                return
            time.sleep(0.05)
    t = threading.Thread(target=kill, daemon=True)
    t.start()
    run = run_bench(QUICKSTART, out, **{"run.mode": "hil", "run.duration_s": 25.0, "fsw.watchdog_s": 4.0})
    t.join(timeout=5.0)
    r = run.summary.get("watchdog", {}).get("restarts", [])
    return {"fdir_watchdog_end_reason_ok": int(run.summary["end_reason"] == "completed"),
            "fdir_watchdog_restarts": len(r),
            "fdir_watchdog_sim_gap_s": round(r[0]["t_s"] - r[0]["resumed_from_t_s"], 3) if r else math.nan,
            "fdir_watchdog_restart_wall_s": round(r[0]["restart_wall_s"], 2) if r else math.nan}


def run() -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench_fdir_") as tmp:
        root = Path(tmp)
        clean = _direct(root, "clean", 60.0, [])
        mag = _direct(root, "mag", 60.0, [{"unit": "mag", "type": "stuck", "start_s": 20.0}])
        t = _first_t(mag.fsw, "fdir_isolated_mask", STALE_BIT["mag"])
        after = mag.fsw["t_s"].to_numpy() >= t
        out.update({"fdir_clean_isolations": int(clean.summary["fsw"]["counters"]["fdir_isolations"]),
                    "fdir_clean_gate_refused": int(clean.summary["fsw"]["counters"]["fdir_gate_refused"]),
                    "fdir_mag_stuck_detect_s": round(t - 20.0, 2),
                    "fdir_mag_stuck_att_err_max_deg": round(float(np.nanmax(_att_err_deg(mag)[after])), 3),
                    "fdir_mag_clean_att_err_max_deg": round(float(np.nanmax(_att_err_deg(clean)[after])), 3)})
        gps = _direct(root, "gps", 120.0, [{"unit": "gps", "type": "off", "start_s": 30.0}])
        f = gps.fsw.set_index("t_s")
        tr = gps.truth.set_index("t_s").reindex(f.index)
        err = np.linalg.norm(f[["r_est_eci_m_x", "r_est_eci_m_y", "r_est_eci_m_z"]].to_numpy()
                             - tr[["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy(), axis=1)
        k0 = int(np.searchsorted(f.index.to_numpy(), 30.0))
        out.update({"fdir_gps_off_pos_err_at_outage_m": round(float(err[k0]), 2),
                    "fdir_gps_off_pos_err_after_90s_m": round(float(err[-1]), 2)})
        wheel = _direct(root, "wheel", 20.0, [{"unit": "wheel_drive", "type": "off", "start_s": 1.0,
                                               "parameters": {"wheel": 2}}],
                        **{"fsw.mode_sequence": ["sun_point", "nominal"], "attitude.w_body_degps": [0.0, 0.0, 0.0]})
        t = _first_t(wheel.fsw, "fdir_failed_wheel_mask", 2)
        out.update({"fdir_wheel_off_detect_s": round(t - 1.0, 2),
                    "fdir_wheel_off_mode_after": str(wheel.fsw["mode_name"].iloc[-1])})
        loss = _direct(root, "loss", 30.0, [{"unit": "bus", "type": "loss", "start_s": 5.0,
                                             "parameters": {"rate": 0.3, "direction": "to_fsw"}}])
        out.update({"fdir_bus_loss_frames_lost": int(loss.summary["faults"]["bus_frames"].get("lost", 0)),
                    "fdir_bus_loss_isolations": int(loss.summary["fsw"]["counters"]["fdir_isolations"]),
                    "fdir_bus_loss_end_reason_ok": int(loss.summary["end_reason"] == "completed")})
        out.update(_killed_hil(root))
        ended = [r.summary["end_reason"] == "completed" for r in (mag, gps, wheel, loss)]
    out["fdir_faults_injected"] = 5
    out["fdir_faults_survived"] = int(sum(ended)) + out["fdir_watchdog_end_reason_ok"]
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
