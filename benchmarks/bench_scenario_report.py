"""Speed figures of the run tooling: the per-tick progress call, scenario loading, report building.

`run()` returns flat figures with the unit in the name, collected by `make bench-perf`.
The report is built from a synthetic two-orbit run (2 Hz logs, 400 km circular orbit)
written to a temporary directory, so the figure does not depend on an earlier run.
"""

from __future__ import annotations

import io
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from bench.run.progress import Progress
from bench.outputs.figures import MU_EARTH_M3PS2, R_EARTH_EQ_M
from bench.outputs.report import build_report
from bench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


def _per_call_ns(progress: Progress, calls: int = 200_000) -> float:
    update = progress.update
    t0 = time.perf_counter()
    for k in range(calls):
        update(k * 0.1)
    return (time.perf_counter() - t0) / calls * 1e9


def _synthetic_run(out: Path, duration_s: float = 11107.0, rate_hz: float = 2.0) -> None:
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    a = R_EARTH_EQ_M + 400e3
    th = math.sqrt(MU_EARTH_M3PS2 / a ** 3) * t
    truth = {"t_s": t, "tick": np.round(t * 10).astype(int),
             "r_eci_m_x": a * np.cos(th), "r_eci_m_y": a * np.sin(th), "r_eci_m_z": 0 * t,
             "v_eci_mps_x": -a * np.sin(th) * th[1] / t[1], "v_eci_mps_y": a * np.cos(th) * th[1] / t[1],
             "v_eci_mps_z": 0 * t, "q_ib_w": np.cos(th / 2), "q_ib_x": 0 * t, "q_ib_y": 0 * t,
             "q_ib_z": np.sin(th / 2), "lat_deg": 0 * t, "lon_deg": np.degrees(th) % 360 - 180,
             "sun_fraction": (np.cos(th) > -0.6).astype(float)}
    pd.DataFrame(truth).to_parquet(out / "truth.parquet")
    fsw = {"t_s": t, "tick": truth["tick"], "mode": np.minimum(t // 3000, 2).astype(int),
           "q_est_w": np.cos(th / 2 + 0.001), "q_est_x": 0 * t, "q_est_y": 0 * t, "q_est_z": np.sin(th / 2 + 0.001)}
    pd.DataFrame(fsw).to_parquet(out / "fsw.parquet")
    (out / "summary.json").write_text('{"end_reason": "duration", "ticks": 111070}')


def run() -> dict:
    figures: dict[str, float] = {}
    figures["progress_update_disabled_ns"] = _per_call_ns(Progress(1e6, enabled=False))
    figures["progress_update_enabled_ns"] = _per_call_ns(Progress(1e6, enabled=True, stream=io.StringIO()))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "spacecraft").mkdir()
        (tmp / "spacecraft" / "3u.toml").write_text('name = "3U"\n')
        shutil.copy(REPO / "scenarios" / "quickstart.toml", tmp / "quickstart.toml")
        load_scenario(tmp / "quickstart.toml")  # first call imports python-can's interface list
        t0 = time.perf_counter()
        for _ in range(20):
            load_scenario(tmp / "quickstart.toml", ["run.seed=2"])
        figures["scenario_load_ms"] = (time.perf_counter() - t0) / 20 * 1e3
        _synthetic_run(tmp)
        t0 = time.perf_counter()
        build_report(tmp)
        figures["report_build_two_orbits_2hz_s"] = time.perf_counter() - t0
    return figures


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key}: {value:.4g}")
