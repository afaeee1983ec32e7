"""The pytest fixture for flight code tested on the bench: `bench_run(scenario, **overrides)`.

It owns the one way a test runs a scenario and reads what came out: overrides as dotted
scenario keys (checked like `--set`), the run in a fresh directory under the test's
`tmp_path`, and a `BenchRun` with the summary and the truth and flight-software tables
as pandas DataFrames. Use it from a test module or a conftest:

    from bench.testing import bench_run            # or: pytest_plugins = ["bench.testing"]

    def test_detumbles(bench_run):
        run = bench_run("scenarios/quickstart.toml", **{"run.duration_s": 60, "run.mode": "direct"})
        assert run.summary["end_reason"] == "completed"

`run_bench(scenario, out_dir, ...)` does the same outside pytest.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario, toml_literal


@dataclass(frozen=True)
class BenchRun:
    """What one run left: `summary` (summary.json as a dict), `truth` and `fsw` (the
    Parquet tables), `out_dir` (every file of docs/scenarios.md's outputs)."""

    out_dir: Path
    summary: dict
    truth: pd.DataFrame
    fsw: pd.DataFrame


def run_bench(scenario: str | Path, out_dir: str | Path, *, fsw_command: str | None = None,
              transport: str | None = None, realtime: float | None = None, report: bool = False,
              quiet: bool = True, **overrides: Any) -> BenchRun:
    """Run `scenario` with `overrides` (dotted keys: {"run.duration_s": 60}) into `out_dir`.

    Raises bench.scenario.ScenarioError for a bad scenario or override, before anything runs.
    `report=False` skips report.html (plots take seconds); `fsw_command` flies foreign
    flight code (hil), as `cubesat-bench run --fsw`.
    """
    scenario = Path(scenario)
    if not scenario.exists() and (REPO_ROOT / scenario).exists():
        scenario = REPO_ROOT / scenario  # "scenarios/quickstart.toml" from any working directory
    scn = load_scenario(scenario, [f"{key}={toml_literal(value)}" for key, value in overrides.items()])
    out = Path(out_dir)
    summary = run_scenario(scn, RunOptions(out_dir=out, transport=transport, realtime=realtime, quiet=quiet,
                                           fsw_command=fsw_command, report=report))
    return BenchRun(out, summary, pd.read_parquet(out / "truth.parquet"), pd.read_parquet(out / "fsw.parquet"))


@pytest.fixture
def bench_run(tmp_path):
    """`bench_run(scenario, **overrides) -> BenchRun`; each call writes to its own
    directory under the test's tmp_path (run-1, run-2, ...)."""
    calls = []

    def run(scenario: str | Path, **kwargs: Any) -> BenchRun:
        calls.append(scenario)
        return run_bench(scenario, tmp_path / f"run-{len(calls)}", **kwargs)
    return run
