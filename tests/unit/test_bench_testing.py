"""The user-facing fixture `bench.testing.bench_run` and the runner's failure paths.

References: docs/interface.md ("Testing your flight code with pytest") for the fixture's
contract; docs/scenarios.md for the override syntax (TOML literals); bench/run/runner.py's
end_reason list for the failure paths; the scenario's own numbers (tick_hz, rates) for
row counts. Runs are direct mode (no bus) and short, so this file stays fast.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest

from bench.scenario import ScenarioError
from bench.testing import BenchRun, bench_run, run_bench, toml_literal  # noqa: F401 - bench_run is the fixture

QUICKSTART = "scenarios/quickstart.toml"
DIRECT_20S = {"run.duration_s": 20.0, "run.mode": "direct"}


def test_fixture_runs_with_dotted_overrides(bench_run, tmp_path):
    run = bench_run(QUICKSTART, **DIRECT_20S, **{"output.truth_rate_hz": 10.0, "run.seed": 7})
    assert isinstance(run, BenchRun)
    assert run.out_dir.parent == tmp_path
    assert run.summary["end_reason"] == "completed"
    assert run.summary["seed"] == 7 and run.summary["mode"] == "direct"
    assert run.summary["ticks"] == 200                     # 20 s x tick_hz 10
    assert isinstance(run.truth, pd.DataFrame) and len(run.truth) == 201   # truth at 10 Hz, and the state after the last step
    assert isinstance(run.fsw, pd.DataFrame) and len(run.fsw) == 40        # fsw at the quickstart's 2 Hz
    assert json.loads((run.out_dir / "summary.json").read_text())["ticks"] == 200
    # the initial tumble of the quickstart: w_body = [3, -2, 1.5] deg/s
    w0 = run.truth[["w_body_radps_x", "w_body_radps_y", "w_body_radps_z"]].iloc[0].to_numpy()
    assert np.allclose(np.degrees(w0), [3.0, -2.0, 1.5], atol=1e-9)


def test_fixture_gives_each_run_its_own_directory(bench_run):
    a = bench_run(QUICKSTART, **DIRECT_20S)
    b = bench_run(QUICKSTART, **DIRECT_20S, **{"run.seed": 2})
    assert a.out_dir != b.out_dir
    # different seeds, different sensor noise: the estimates differ, the truth starts the same
    assert not a.fsw.equals(b.fsw)
    assert a.truth.iloc[0].equals(b.truth.iloc[0])


def test_bad_override_is_refused_with_its_key(bench_run):
    with pytest.raises(ScenarioError, match="orbit.inclination"):
        bench_run(QUICKSTART, **{"orbit.inclination": 51.6})


@pytest.mark.parametrize("value,literal", [(True, "true"), (600, "600"), (1.5e-4, "0.00015"), ("direct", '"direct"'),
                                           ([0.0, 1, "a"], '[0.0, 1, "a"]')])
def test_toml_literal(value, literal):
    """TOML 1.0 literals for booleans, integers, floats, basic strings and arrays."""
    assert toml_literal(value) == literal


def test_toml_literal_refuses_nan():
    with pytest.raises(ValueError):
        toml_literal(math.nan)


def test_plant_exception_ends_run_as_plant_crashed(tmp_path, monkeypatch):
    """A plant failure at tick 50 ends the run there, files readable up to it."""
    from plant.plant import Plant
    step = Plant.step

    def failing_step(self):
        if self.tick == 50:
            raise FloatingPointError("integrator blew up")
        step(self)
    monkeypatch.setattr(Plant, "step", failing_step)
    run = run_bench(QUICKSTART, tmp_path, **DIRECT_20S)
    assert run.summary["end_reason"] == "plant_crashed"
    assert "integrator blew up" in run.summary["end_detail"]
    assert run.summary["ticks"] == 50
    assert run.truth["tick"].max() <= 50 and len(run.truth) >= 10   # 2 Hz rows of ticks 0..50


@pytest.mark.parametrize("mode", ["direct", "inprocess"])
def test_flight_software_exception_ends_run_as_fsw_crashed(tmp_path, monkeypatch, mode):
    """direct: the exception surfaces in the plant's tick; inprocess: the flight-software
    thread dies and the first unanswered tick (4 x 1 s lockstep waits) finds it dead."""
    from firmware_sim.core import FlightSoftware
    cycle = FlightSoftware.cycle

    def failing_cycle(self, t_us, *args):
        if t_us >= 3_000_000:
            raise ZeroDivisionError("bad gain")
        return cycle(self, t_us, *args)
    monkeypatch.setattr(FlightSoftware, "cycle", failing_cycle)
    run = run_bench(QUICKSTART, tmp_path, **{**DIRECT_20S, "run.mode": mode})
    assert run.summary["end_reason"] == "fsw_crashed"
    assert "bad gain" in run.summary["end_detail"]
    assert run.summary["ticks"] == 30                      # stopped at the failing tick, t = 3 s at 10 Hz
    assert len(run.fsw) == 6                               # 2 Hz rows of t = 0.0 .. 2.5 s


def test_realtime_inprocess_paces_to_wall_clock(tmp_path):
    """Absolute deadlines t0 + k dt / f (docs/interface.md, real-time mode): 2 s of sim at
    f = 4 last 0.5 s of wall, never less; jitter figures are reported."""
    run = run_bench(QUICKSTART, tmp_path, realtime=4.0, **{"run.duration_s": 2.0, "run.mode": "inprocess"})
    rt = run.summary["realtime"]
    assert run.summary["end_reason"] == "completed" and rt["requested_factor"] == 4.0
    assert rt["achieved_factor"] <= 4.0 * 1.01
    assert run.summary["loop_wall_s"] >= 0.5 * 0.99
    assert {"tick_jitter_p50_ms", "tick_jitter_p99_ms", "tick_jitter_max_ms"} <= set(rt)
    assert 0.0 <= rt["tick_jitter_p50_ms"] <= rt["tick_jitter_p99_ms"] <= rt["tick_jitter_max_ms"]
