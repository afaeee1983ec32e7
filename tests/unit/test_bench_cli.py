"""`cubesat-bench run` refuses a bad scenario before anything starts.

Reference: docs/scenarios.md, "Validation": the whole file is checked before anything
starts and every problem is reported as `key.path: what is wrong`; the CLI exits 2.
"Before anything starts" is checked directly: no output directory, and neither a
subprocess (flight software, bus relay) nor a python-can-remote server was launched.
"""

import pytest

import bench.run.runner  # noqa: F401 - imported before Popen is watched (a library probes on import)
from bench import cli
from bench.scenario import REPO_ROOT
from bench.scenario.variants import refuse_processes
from protocols import transport

QUICKSTART = (REPO_ROOT / "scenarios" / "quickstart.toml").read_text()


@pytest.fixture
def no_processes(monkeypatch):
    return refuse_processes(monkeypatch)


def _scenario(tmp_path, old: str, new: str):
    assert old in QUICKSTART
    path = tmp_path / "bad.toml"
    path.write_text(QUICKSTART.replace(old, new, 1))
    return path


CASES = {
    "unknown key": (("duration_s = 11107.0", "durration_s = 11107.0"), [], "run.durration_s"),
    "wrong type": (("duration_s = 11107.0", 'duration_s = "2h"'), [], "run.duration_s"),
    "missing spacecraft file": (('file = "spacecraft/3u.toml"', 'file = "spacecraft/6u_missing.toml"'), [],
                                "spacecraft.file"),
    "bad --set path": (None, ["--set", "orbit.inclination=51.6"], "orbit.inclination"),
    "bad --set type": (None, ["--set", "run.seed=one"], "run.seed"),
    "realtime in direct mode": (None, ["--mode", "direct", "--realtime", "1"], "--realtime"),
    "foreign fsw outside hil": (None, ["--mode", "inprocess", "--fsw", "python x.py"], "--fsw"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_scenario_refused_before_anything_starts(case, tmp_path, capsys, no_processes):
    edit, extra, key = CASES[case]
    scenario = _scenario(tmp_path, *edit) if edit else REPO_ROOT / "scenarios" / "quickstart.toml"
    out = tmp_path / "out"
    code = cli.main(["run", str(scenario), "--out", str(out), "--quiet", *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert key in err
    assert not out.exists()
    assert no_processes == []


def test_default_output_dir_is_runs_name_or_output_dir(tmp_path):
    """docs/scenarios.md [output]: dir absent -> runs/<run.name>; --out wins over both."""
    from bench.cli.runcmd import default_out_dir
    from bench.scenario import load_scenario
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml")
    assert str(default_out_dir(scn)) == "runs/quickstart"
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml", [f"output.dir={tmp_path / 'here'}"])
    assert default_out_dir(scn) == tmp_path / "here"


def test_doctor_names_the_transport_make_run_uses(capsys):
    """`cubesat-bench doctor`: the transport of transport = "auto" (protocols.transport.best_transport)."""
    assert cli.main(["doctor"]) == 0
    text = capsys.readouterr().out
    spec, why = transport.best_transport()
    assert "`make run`" in text and why in text
    assert ("socketcan:vcan0" in text) and ("protocols.can_hub" in text)


def test_replay_refuses_an_unknown_config_field(tmp_path, capsys):
    """`cubesat-bench replay --set FIELD=VALUE` takes fields of FswConfig only (bench/run/replay.py)."""
    from firmware_sim.config import FswConfig
    (tmp_path / "can.log").write_text("")
    (tmp_path / "fsw_config.json").write_text(FswConfig().to_json())
    assert cli.main(["replay", str(tmp_path), "--set", "kp=3e-4"]) == 2
    assert "kp=3e-4" in capsys.readouterr().err


def test_report_of_a_missing_folder_exits_2(tmp_path, capsys):
    """`cubesat-bench report DIR` on a folder that is not there: a message, exit 2."""
    assert cli.main(["report", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert "not a folder" in err and "Traceback" not in err


def test_model_export_to_an_unwritable_place_exits_2(capsys):
    """`cubesat-bench model --export` where no file can be made (/proc takes none)."""
    assert cli.main(["model", str(REPO_ROOT / "spacecraft" / "3u.toml"), "--export", "/proc/cubesat/x.xml"]) == 2
    assert "--export" in capsys.readouterr().err
