"""Process faults from the scenario's [[faults]] plan in short hil quick-start runs, and their refusals.

One run with the ground link lost from 4 s to 14 s, the flight software killed at 10 s
and hung at 22 s, under a 3 s watchdog; one run whose bus relay is killed at 5 s.
References: the watchdog's contract (bench.run.processes.Watchdog: a dead flight
software restarted on the first tick it leaves unanswered, a hung one once no tick
is acknowledged for the period, each resuming from the state persisted once a
second of sim time, firmware_sim.nvm); the radio switch of the bundled flight
software (firmware_sim.ground.Radio: counted outages); the runner's end reasons (a
relay that exited: bus_failed). Every process a run starts is stopped by the run;
the fixture's finally stops any the test itself would leave.
"""

from __future__ import annotations

import json
import os

import pandas as pd
import pytest

from bench.run.processes import kill_children
from bench.scenario import ScenarioError
from bench.testing import run_bench

QUICKSTART = "scenarios/quickstart.toml"
WATCHDOG_S = 3.0
PLAN = [{"unit": "ground_link", "type": "lost", "start_s": 4.0, "end_s": 14.0},
        {"unit": "fsw", "type": "crash", "start_s": 10.0},
        {"unit": "fsw", "type": "hang", "start_s": 22.0}]


def _stop_leftovers():
    kill_children(os.getpid(), ("firmware_sim", "can_remote"))


@pytest.fixture(scope="module")
def faulted(tmp_path_factory):
    out = tmp_path_factory.mktemp("process_faults")
    try:
        run = run_bench(QUICKSTART, out, **{"run.mode": "hil", "run.transport": "remote", "run.duration_s": 35.0,
                                            "fsw.watchdog_s": WATCHDOG_S, "faults": PLAN})
    finally:
        _stop_leftovers()
    return out, run.summary


def test_crash_and_hang_restarted_from_persisted_state(faulted):
    out, s = faulted
    assert s["end_reason"] == "completed", s.get("end_detail")
    restarts = s["watchdog"]["restarts"]
    assert len(restarts) == 2
    crash, hang = restarts
    # the crash at the tick of 10 s: restarted on that tick or the next; resumed from the
    # state of at most one persistence period (1 s) before the fault, so at most that plus
    # one tick (0.1 s: the fault can land just before a second's state is written) before
    # the restart
    assert crash["t_s"] == pytest.approx(10.0, abs=0.1 + 1e-9) and "exited" in crash["why"]
    assert 0.0 <= crash["t_s"] - crash["resumed_from_t_s"] <= 1.0 + 0.1 + 1e-9
    # the hang: restarted when no tick was acknowledged for the watchdog period
    assert hang["t_s"] == pytest.approx(22.0, abs=0.1 + 1e-9) and f"for {WATCHDOG_S:.0f} s" in hang["why"]
    assert 0.0 <= hang["t_s"] - hang["resumed_from_t_s"] <= 1.0 + 0.1 + 1e-9
    for n, r in enumerate(restarts, start=1):
        life = pd.read_parquet(out / f"fsw.restart-{n}.parquet")
        state = json.loads((out / f"fsw_state.restart-{n}.json").read_text())
        assert life.iloc[0]["mode_name"] == state["mode"]       # resumed, not started from scratch
        assert 0.0 < life.iloc[0]["t_s"] - r["t_s"] <= 0.5 + 1e-9
    faults = pd.read_parquet(out / "faults.parquet").set_index("index")
    assert list(faults["unit"]) == ["ground_link", "fsw", "fsw"]
    assert faults.loc[1, "t_start_s"] == pytest.approx(10.0) and faults.loc[1, "affected"] == 1
    # every life on the same MAVLink port and system id: the ground station keeps its link
    import re
    links = re.findall(r"MAVLink udpout (\S+) from \S+, system (\d+)", (out / "fsw_stderr.log").read_text())
    assert len(links) == 3 and len(set(links)) == 1, links
    # every tick ran: acknowledged, or given up on while the flight computer rebooted
    assert s["ticks"] == 350 and s["lockstep"]["acked"] + s["lockstep"]["timeouts"] == s["ticks"]


def test_ground_link_lost_and_back(faulted):
    """The first life was told its radio was off at 4 s (one outage); its restart at
    10 s, inside the outage, was told again, and the link came back at 14 s."""
    out, s = faulted
    faults = pd.read_parquet(out / "faults.parquet").set_index("index")
    assert faults.loc[0, "t_start_s"] == pytest.approx(4.0) and faults.loc[0, "t_end_s"] == pytest.approx(14.0)
    assert faults.loc[0, "affected"] == 2   # two lives of the flight software told
    stderr = (out / "fsw_stderr.log").read_text()
    # the life after the crash lived through the outage's end and stopped in order
    assert "'radio_outages': 1" in stderr


def test_bus_relay_killed_ends_the_run_named(tmp_path):
    try:
        run = run_bench(QUICKSTART, tmp_path, **{"run.mode": "hil", "run.transport": "remote",
                                                 "run.duration_s": 30.0,
                                                 "faults": [{"unit": "bus_server", "type": "killed",
                                                             "start_s": 5.0}]})
    finally:
        _stop_leftovers()
    s = run.summary
    assert s["end_reason"] == "bus_failed", s.get("end_detail")
    assert 5.0 <= s["sim_time_s"] <= 5.5
    assert len(run.truth) and len(run.fsw)   # the logs up to the failure are readable
    assert pd.read_parquet(tmp_path / "faults.parquet")["type"].tolist() == ["killed"]


@pytest.mark.parametrize("plan, overrides, key, words", [
    ([{"unit": "fsw", "type": "crash", "start_s": 5.0}], {"run.mode": "direct", "fsw.watchdog_s": 3.0},
     "faults.0.unit", 'run.mode = "hil"'),
    ([{"unit": "fsw", "type": "crash", "start_s": 5.0}], {"run.mode": "hil"}, "faults.0.unit", "fsw.watchdog_s > 0"),
    ([{"unit": "ground_link", "type": "lost", "start_s": 5.0}], {"run.mode": "inprocess"}, "faults.0.unit",
     'run.mode = "hil"'),
    ([{"unit": "bus_server", "type": "killed", "start_s": 5.0}], {"run.mode": "hil", "run.transport": "virtual"},
     "faults.0.unit", "relay the bench starts"),
    ([{"unit": "fsw", "type": "crash", "start_s": 5.0, "end_s": 6.0}], {"run.mode": "hil", "fsw.watchdog_s": 3.0},
     "faults.0.end_s", "leave end_s out"),
])
def test_process_faults_refused_where_they_cannot_apply(tmp_path, plan, overrides, key, words):
    with pytest.raises(ScenarioError) as err:
        run_bench(QUICKSTART, tmp_path / "run", **{"run.duration_s": 10.0, "faults": plan, **overrides})
    assert key in str(err.value) and words in str(err.value)
    assert not (tmp_path / "run").exists()   # refused before anything was made
