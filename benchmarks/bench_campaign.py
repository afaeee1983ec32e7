"""Campaign figures: speed-up of 2 Dask workers over 1, scheduling and collection cost per
member, and a worker's resident memory across many members.

- `campaign_speedup_2workers`: the same campaign (8 members of seed 001's electric RAAN
  scenario, 300 s of sim each, direct mode) on a LocalCluster of 1 worker and of 2
  workers, each cluster warmed first by one member per worker (imports and compiled
  kernels loaded), wall time of the campaign 1 / wall time 2, each the best of two
  interleaved measurements (other load on a shared machine only ever slows a campaign
  down). Ideal: 2.
- `campaign_overhead_per_run_s`: on the 1-worker cluster, (campaign wall time - sum of the
  members' own wall times) / members: submitting, the manifest and rows, collection.
- `campaign_worker_rss_*_MB`: one worker (never recycled) runs `MEMORY_RUNS` members of
  20 s each in sequence; its resident memory after member 10 and after the last, and the
  growth between them per 100 members (flat: ~0); then the same with the worker recycled
  every 50 members (the default), its memory after the last member.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

SPEED_MEMBERS = 8
SPEED_SIM_S = 300.0
MEMORY_RUNS = int(os.environ.get("BENCH_CAMPAIGN_MEMORY_RUNS", "200"))


def _spec(out: Path, runs: int, duration_s: float, workers: int, recycle_after: int = 10_000):
    from bench.campaign.spec import build_spec
    from bench.scenario import REPO_ROOT
    return build_spec(REPO_ROOT / "scenarios" / "seed001_raan_electric.toml", out=str(out), runs=runs, seed=1,
                      vary=["orbit.raan_deg=uniform(44, 46)"], duration_s=duration_s, workers=workers,
                      recycle_after=recycle_after, logs="none")


def _timed_campaign(tmp: Path, workers: int) -> tuple[float, float]:
    """(campaign wall s, sum of member wall s) on a fresh, warmed cluster of `workers`."""
    from bench.campaign.execute import dask_client, run_campaign
    tmp.mkdir(parents=True, exist_ok=True)
    with dask_client(workers, None) as client:
        run_campaign(_spec(tmp / f"warm{workers}", workers, 20.0, workers), client=client, quiet=True, report=False)
        t0 = time.perf_counter()
        _, table, _ = run_campaign(_spec(tmp / f"speed{workers}", SPEED_MEMBERS, SPEED_SIM_S, workers),
                                   client=client, quiet=True, report=False)
        wall = time.perf_counter() - t0
    if set(table["end_reason"]) != {"completed"}:
        raise RuntimeError(f"campaign members ended {set(table['end_reason'])}")
    return wall, float(table["wall_time_s"].sum())


def run() -> dict:
    from bench.campaign.execute import dask_client, run_campaign
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        tmp = Path(tmp)
        one, two = [], []
        for rep in range(2):
            one.append(_timed_campaign(tmp / f"r{rep}", 1))
            two.append(_timed_campaign(tmp / f"r{rep}", 2))
        wall1, members1 = min(one)
        wall2, _ = min(two)
        out["campaign_wall_1worker_s"] = wall1
        out["campaign_wall_2workers_s"] = wall2
        out["campaign_speedup_2workers"] = wall1 / wall2
        out["campaign_overhead_per_run_s"] = (wall1 - members1) / SPEED_MEMBERS
        with dask_client(1, None) as client:
            _, table, _ = run_campaign(_spec(tmp / "memory", MEMORY_RUNS, 20.0, 1), client=client, quiet=True,
                                       report=False)
        rss = table.sort_values("index")["worker_rss_MB"].to_numpy()
        out["campaign_worker_rss_after_10_runs_MB"] = float(rss[min(9, len(rss) - 1)])
        out[f"campaign_worker_rss_after_{MEMORY_RUNS}_runs_MB"] = float(rss[-1])
        out["campaign_worker_rss_growth_per_100_runs_MB"] = float(
            (rss[-1] - rss[min(9, len(rss) - 1)]) / max(len(rss) - 10, 1) * 100)
        out["campaign_memory_runs"] = len(rss)
        with dask_client(1, None) as client:
            _, table, _ = run_campaign(_spec(tmp / "memory_recycled", MEMORY_RUNS, 20.0, 1, recycle_after=50),
                                       client=client, quiet=True, report=False)
        rss = table.sort_values("index")["worker_rss_MB"].to_numpy()
        out[f"campaign_worker_rss_after_{MEMORY_RUNS}_runs_recycled_50_MB"] = float(rss[-1])
        out["campaign_worker_rss_max_recycled_50_MB"] = float(rss.max())
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=1))
