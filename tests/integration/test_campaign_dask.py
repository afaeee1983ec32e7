"""Campaigns on a Dask LocalCluster: reproducible tables, rerun of one member, resume,
a raising member recorded while the rest complete, expectations and their JUnit XML.

The reference throughout is the campaign itself: the same campaign (same seed and
dispersions) must give the same table whichever worker ran which member and in which
order they finished; one member rerun alone in this process must give its row; an
interrupted campaign resumed must give the uninterrupted table. Columns that depend on
the machine (wall time, worker, resident memory) are left out of every comparison.
Members fly 20 s of seed 001's electric RAAN scenario in direct mode.
"""

import json
import sys
import xml.etree.ElementTree as ET

import cloudpickle
import numpy as np
import pandas as pd
import pytest

from bench.campaign import results
from bench.campaign.execute import rerun, run_campaign, run_member
from bench.campaign.spec import build_spec
from bench.cli.main import main
from bench.scenario import REPO_ROOT

pytestmark = pytest.mark.bus   # starts worker processes

SEED001 = REPO_ROOT / "scenarios" / "seed001_raan_electric.toml"
VARY = ["actuators.thruster.misalignment_deg=grid(0, 15)", "orbit.inclination_deg=normal(sigma=0.05)",
        "spacecraft.overrides.bus.com_offset_m=box([0.001, 0.001, 0.002])"]
# the thesis's noisy QUEST: the members' noise differs with their seeds
NOISY = ["sensors.mag.params=seed001_noisy", "sensors.css.params=seed001"]

# the raising member function below travels to the workers by value
cloudpickle.register_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=40)
    try:
        c = Client(cluster, timeout=60)
        try:
            yield c
        finally:
            c.close(timeout=30)
    finally:
        cluster.close(timeout=30)


def _spec(out, **kw):
    return build_spec(SEED001, out=str(out), runs=2, seed=11, vary=VARY, sets=NOISY, duration_s=20.0, **kw)


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(results.NONDETERMINISTIC)).reset_index(drop=True)


def _assert_same_table(a: pd.DataFrame, b: pd.DataFrame) -> None:
    a, b = _comparable(a), _comparable(b)
    assert list(a.columns) == list(b.columns)
    for col in a.columns:
        for x, y in zip(a[col], b[col]):
            assert results.same_value(_plain(x), _plain(y)), f"{col}: {x!r} != {y!r}"


def _plain(v):
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


@pytest.fixture(scope="module")
def first(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign_a")
    plan, table, _ = run_campaign(_spec(out), client=client, quiet=True)
    return out, plan, table


def test_campaign_table_holds_every_member_with_applied_values(first):
    out, plan, table = first
    assert len(table) == 4 and list(table["index"]) == [0, 1, 2, 3]
    assert set(table["end_reason"]) == {"completed"}
    np.testing.assert_allclose(table["sim_time_s"], 20.0)
    assert list(table["applied.actuators.thruster.misalignment_deg"]) == pytest.approx([0, 0, 15, 15], abs=1e-9)
    for s, a in zip(table["sampled.orbit.inclination_deg"], table["applied.orbit.inclination_deg"]):
        assert a == pytest.approx(s, abs=1e-9)
    assert (out / "manifest.json").exists() and (out / "report.html").exists()
    assert (out / "runs" / "0" / "summary.json").exists()            # --logs summary
    assert not (out / "runs" / "0" / "fsw.parquet").exists()
    # every metric of the summary is a column; the noisy QUEST differs between members
    assert "attitude_error_quest_rms_deg" in table.columns
    assert table["attitude_error_quest_rms_deg"].nunique() == 4


def test_same_campaign_twice_gives_the_same_table(first, client, tmp_path):
    _, _, table = first
    _, again, _ = run_campaign(_spec(tmp_path), client=client, quiet=True)
    _assert_same_table(table, again)


def test_rerun_of_one_member_equals_its_row(first, tmp_path, capsys):
    out, _, table = first
    old, new, diff = rerun(out, 2, tmp_path / "api")
    assert diff == []
    assert new["run_seed"] == int(table.loc[2, "run_seed"])
    assert new["metrics"]["attitude_error_quest_rms_deg"] == table.loc[2, "attitude_error_quest_rms_deg"]
    # the command line: exit 0 and its own files
    assert main(["campaign", "rerun", str(out), "--index", "1", "--out", str(tmp_path / "cli")]) == 0
    assert "rerun identical to its campaign row" in capsys.readouterr().out
    summary = json.loads((tmp_path / "cli" / "runs" / "1" / "summary.json").read_text())
    assert summary["seed"] == int(table.loc[1, "run_seed"])


def test_resume_equals_uninterrupted(first, client, tmp_path):
    _, _, table = first
    spec = _spec(tmp_path)
    run_campaign(spec, client=client, quiet=True, indices=[3, 0])      # interrupted after two members
    partial = results.read_table(tmp_path)
    assert list(partial["index"]) == [0, 3]
    done_before = {i: results.read_row(tmp_path, i)["wall_time_s"] for i in (0, 3)}
    (results.run_dir(tmp_path, 1)).mkdir(parents=True)                # a member killed mid-run: no row
    (results.run_dir(tmp_path, 1) / "truth.arrows").write_bytes(b"partial")
    _, resumed, _ = run_campaign(spec, client=client, quiet=True)
    _assert_same_table(table, resumed)
    # the finished members were not run again
    assert {i: results.read_row(tmp_path, i)["wall_time_s"] for i in (0, 3)} == done_before


def test_resume_refuses_another_campaign_in_the_folder(first, capsys):
    out, _, _ = first
    code = main(["campaign", str(SEED001), "--runs", "3", "--seed", "11", "--out", str(out), "--quiet",
                 *[a for v in VARY for a in ("--vary", v)]])
    assert code == 2 and "holds another campaign" in capsys.readouterr().err


def raising_member(spec, member, out):
    if member.index == 1:
        raise RuntimeError("injected failure of member 1")
    return run_member(spec, member, out)


def test_raising_member_recorded_and_the_rest_complete(client, tmp_path):
    spec = build_spec(SEED001, out=str(tmp_path), runs=3, seed=5, vary=["orbit.raan_deg=uniform(44, 46)"],
                      duration_s=20.0)
    _, table, _ = run_campaign(spec, client=client, quiet=True, member_fn=raising_member)
    assert list(table["index"]) == [0, 1, 2]
    assert table.loc[1, "end_reason"] == "raised"
    assert "injected failure of member 1" in table.loc[1, "end_detail"]
    assert list(table.loc[[0, 2], "end_reason"]) == ["completed", "completed"]
    assert "Members that did not end well: 1 of 3" in (tmp_path / "report.html").read_text()


def test_member_whose_build_fails_is_a_row(tmp_path):
    # run_member itself never raises: a scenario file removed after the campaign was
    # prepared makes this member's load fail inside the run
    import shutil
    scn = tmp_path / "s.toml"
    shutil.copy(SEED001, scn)
    spec = build_spec(scn, out=str(tmp_path / "c"), runs=1, seed=5, duration_s=20.0)
    from bench.campaign.spec import prepare
    member = prepare(spec).members[0]
    scn.unlink()
    row = run_member(spec, member, tmp_path / "c")
    assert row["end_reason"] == "raised" and "file not found" in row["end_detail"]
    assert (results.run_dir(tmp_path / "c", 0) / "error.txt").exists()


def test_expectation_failure_exits_non_zero_with_junit(client, tmp_path, capsys):
    out = tmp_path / "gate"
    args = ["campaign", str(SEED001), "--runs", "2", "--seed", "3", "--duration", "20", "--out", str(out),
            "--quiet", "--vary", "orbit.raan_deg=uniform(44, 46)", "--scheduler", client.scheduler_info()["address"],
            "--expect", "pos_error_rms_m < 100 in 100 %", "--expect", "pos_error_rms_m < 0 in 50 %"]
    assert main(args) == 1
    printed = capsys.readouterr().out
    assert "FAIL: pos_error_rms_m < 0 held in 0 of 2 runs" in printed
    suite = ET.parse(out / "expectations.xml").getroot().find("testsuite")
    assert suite.get("tests") == "2" and suite.get("failures") == "1"
    cases = suite.findall("testcase")
    assert cases[0].find("failure") is None and cases[1].find("failure") is not None


@pytest.mark.slow   # about 100 s: four worker restarts, each importing the bench again
def test_workers_recycled_after_the_given_number_of_runs(client, tmp_path):
    # last in this file: it restarts the module's workers
    spec = build_spec(SEED001, out=str(tmp_path), runs=4, seed=5, vary=["orbit.raan_deg=uniform(44, 46)"],
                      duration_s=20.0, recycle_after=1)
    _, table, _ = run_campaign(spec, client=client, quiet=True, report=False)
    assert set(table["end_reason"]) == {"completed"}
    # two worker processes, each restarted after every run: more than two processes ran members
    assert table["worker"].nunique() > 2
