"""Each bad scenario or CLI input of the hardening issue, refused before anything starts.

Reference: docs/scenarios.md, "Validation" and "Limits", and docs/scenarios.md's
"Output folder": every case below exits 2 from `cubesat-bench run` with a message
naming the key (or option) and what is expected, no traceback, no process or relay
started (subprocess.Popen and the python-can-remote server are watched), and nothing
written in --out. The physical limits (start >= 100 km, |w| <= 360 deg/s) are those
of bench.scenario.base, each with its reason there.
"""

from __future__ import annotations

import pytest

import bench.run.runner  # noqa: F401 - imported before Popen is watched (a library probes on import)
from bench import cli
from bench.scenario import REPO_ROOT
from bench.scenario.variants import refuse_processes

QUICKSTART = (REPO_ROOT / "scenarios" / "quickstart.toml").read_text(encoding="utf-8")
SPACECRAFT = str(REPO_ROOT / "spacecraft" / "3u.toml")
CARTESIAN = ('altitude_km = 400.0\ninclination_deg = 51.64\nraan_deg = 0.0\nargp_deg = 0.0\ntrue_anomaly_deg = 0.0',
             "r_eci_m = {r}\nv_eci_mps = {v}")


def _cartesian(r: str, v: str) -> tuple[str, str]:
    return CARTESIAN[0], CARTESIAN[1].format(r=r, v=v)


def _overrides(table: str) -> tuple[str, str]:
    return 'file = "spacecraft/3u.toml"', f'file = "spacecraft/3u.toml"\noverrides = {table}'


# case: ((old, new) text edit of the quick-start or None, extra CLI arguments, text the message must hold)
CASES = {
    # reached the user as tracebacks
    "duration_s = inf": (("duration_s = 11107.0", "duration_s = inf"), [], "run.duration_s"),
    "duration_s = 1e20": (("duration_s = 11107.0", "duration_s = 1e20"), [], "run.duration_s"),
    "--duration inf": (None, ["--duration", "inf"], "--duration"),
    "--duration nan": (None, ["--duration", "nan"], "--duration"),
    "NaN in v_eci_mps": (_cartesian("[6778137.0, 0.0, 0.0]", "[0.0, nan, 5999.0]"), [], "orbit.v_eci_mps"),
    "NaN in r_eci_m": (_cartesian("[nan, 0.0, 0.0]", "[0.0, 4751.0, 5999.0]"), [], "orbit.r_eci_m"),
    "NaN in w_body_degps": (("w_body_degps = [3.0, -2.0, 1.5]", "w_body_degps = [nan, -2.0, 1.5]"), [],
                            "attitude.w_body_degps"),
    "NaN in q_ib": (("q_ib = [1.0, 0.0, 0.0, 0.0]", "q_ib = [nan, 0.0, 0.0, 0.0]"), [], "attitude.q_ib"),
    "NaN in fsw.gains": (("c = 8.0e5", "c = nan"), [], "fsw.gains.energy.c"),
    "unknown sensor parameter set": (('params = "sgr05u"', 'params = "sgr5u"'), [], "sensors.gps.params"),
    "wheels = []": (_overrides("{wheels = []}"), [], "sensors.tach"),
    "NaN centre of mass": (_overrides("{bus = {com_offset_m = [0.0, nan, 0.0]}}"), [],
                           "spacecraft.overrides.bus.com_offset_m"),
    "infinite mass": (_overrides("{bus = {dry_mass_kg = inf}}"), [], "spacecraft.overrides.bus.dry_mass_kg"),
    # silently accepted
    "unknown fsw.gains key": (("c = 8.0e5", "cc = 8.0e5"), [], "fsw.gains.energy.cc"),
    "unknown fsw.gains group": (("[fsw.gains.energy]", "[fsw.gains.energie]"), [], "fsw.gains.energie"),
    "magnetorquer max_dipole = [-1, nan, inf]": (_overrides("{magnetorquers = {max_dipole_Am2 = [-1, nan, inf]}}"),
                                                 [], "spacecraft.overrides.magnetorquers.max_dipole_Am2"),
    '"4" for a spacecraft number': (_overrides('{bus = {dry_mass_kg = "4"}}'), [],
                                    "spacecraft.overrides.bus.dry_mass_kg"),
    '"4" for a sensor number': (('params = "sgr05u"', 'params = "sgr05u"\noverrides = {pos_noise_m = "4"}'), [],
                                "sensors.gps.overrides.pos_noise_m"),
    '"4" for a scenario number': (("seed = 1", 'seed = "4"'), [], "run.seed"),
    "duration_s = 1e-9 (no tick)": (("duration_s = 11107.0", "duration_s = 1e-9"), [], "shorter than one tick"),
    "--duration 1e-9 (no tick)": (None, ["--duration", "1e-9"], "--duration"),
    "MAVLink port 99999": (('mavlink_url = "udp:127.0.0.1:14550"', 'mavlink_url = "udp:127.0.0.1:99999"'), [],
                           "fsw.mavlink_url"),
    "MAVLink udp:garbage": (('mavlink_url = "udp:127.0.0.1:14550"', 'mavlink_url = "udp:garbage"'), [],
                            "fsw.mavlink_url"),
    "--transport bogus": (None, ["--transport", "bogus"], "--transport"),
    '--fsw ""': (None, ["--fsw", ""], "--fsw"),
    "--fsw unknown program": (None, ["--fsw", "no-such-flight-software {can}"], "--fsw"),
    "--fsw bad placeholder": (None, ["--fsw", "python fsw.py {bus}"], "--fsw"),
    "--realtime inf": (None, ["--realtime", "inf"], "--realtime"),
    # states the plant cannot survive
    "altitude below 100 km": (("altitude_km = 400.0", "altitude_km = 90.0"), [], "orbit.altitude_km"),
    "perigee below 100 km": (("altitude_km = 400.0", "perigee_altitude_km = 80.0\napogee_altitude_km = 400.0"),
                             [], "orbit.perigee_altitude_km"),
    "a(1-e) below 100 km": (("altitude_km = 400.0", "a_km = 6800.0\ne = 0.05"), [], "orbit.e"),
    "inside the Earth": (_cartesian("[6000000.0, 0.0, 0.0]", "[0.0, 7000.0, 0.0]"), [], "orbit.r_eci_m"),
    "w_body_degps = [1e9, 0, 0]": (("w_body_degps = [3.0, -2.0, 1.5]", "w_body_degps = [1e9, 0.0, 0.0]"), [],
                                   "attitude.w_body_degps"),
    "NaN thruster position (scenario)": (("thrust_noise = \"uniform\"",
                                          "thrust_noise = \"uniform\"\nposition_m = [nan, 0.0, 0.0]"), [],
                                         "actuators.thruster.position_m"),
    "NaN thruster position (spacecraft)": (_overrides(
        "{thrusters = [{name = \"t\", position_m = [nan, 0.0, -0.17], thrust_max_N = 1.75e-4, isp_s = 500.0}]}"),
        [], "spacecraft.overrides.thrusters.0.position_m"),
    "wheel faster than the tachometer reads": (_overrides(
        "{wheels = [{name = \"w\", axis = [1.0, 0.0, 0.0], rotor_inertia_kgm2 = 1.9e-5, max_torque_Nm = 1e-3, "
        "max_speed_radps = 5000.0}]}"), [], "spacecraft.overrides.wheels.0.max_speed_radps"),
    # names that would leave runs/
    'name = ".."': (('name = "quickstart"', 'name = ".."'), [], "run.name"),
    'name = "a/b"': (('name = "quickstart"', 'name = "a/b"'), [], "run.name"),
    'name = "/tmp/x"': (('name = "quickstart"', 'name = "/tmp/x"'), [], "run.name"),
    'output.dir = ""': (("[output]", '[output]\ndir = ""'), [], "output.dir"),
}


@pytest.fixture
def no_processes(monkeypatch):
    return refuse_processes(monkeypatch)


def _run(argv, capsys) -> tuple[int, str]:
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip() and "\n\n" not in err.strip()  # one paragraph, no traceback
    return code, err


@pytest.mark.parametrize("case", list(CASES))
def test_refused_naming_the_key(case, tmp_path, capsys, no_processes):
    edit, extra, key = CASES[case]
    scenario = REPO_ROOT / "scenarios" / "quickstart.toml"
    if edit is not None:
        assert edit[0] in QUICKSTART
        scenario = tmp_path / "bad.toml"
        scenario.write_text(QUICKSTART.replace(edit[0], edit[1], 1).replace(
            'file = "spacecraft/3u.toml"', f'file = "{SPACECRAFT}"'), encoding="utf-8")
    out = tmp_path / "out"
    code, err = _run(["run", str(scenario), "--out", str(out), "--quiet", *extra], capsys)
    assert code == 2
    assert key in err, err
    assert not out.exists()
    assert no_processes == []


def test_non_utf8_file_refused(tmp_path, capsys, no_processes):
    scenario = tmp_path / "latin1.toml"
    scenario.write_bytes(QUICKSTART.replace('description = "', 'description = "déploiement ', 1).encode("latin-1"))
    code, err = _run(["run", str(scenario), "--out", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2 and "not UTF-8" in err and "offset" in err
    assert not (tmp_path / "out").exists() and no_processes == []


# ------------------------------------------------------------------ output folders

def _old_run(folder):
    """A previous run's folder, as bench.run.runner leaves it (the markers and a tlog)."""
    folder.mkdir()
    for name in ("summary.json", "scenario.json", "fsw_config.json"):
        (folder / name).write_text("{}")
    (folder / "mavlink.tlog").write_bytes(b"\x00" * 64)
    return folder


def test_out_at_a_file_refused(tmp_path, capsys, no_processes):
    target = tmp_path / "a_file"
    target.write_text("mine")
    code, err = _run(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", str(target), "--quiet"],
                     capsys)
    assert code == 2 and "is a file" in err and target.read_text() == "mine"


def test_out_under_a_file_refused(tmp_path, capsys, no_processes):
    target = tmp_path / "a_file"
    target.write_text("mine")
    code, err = _run(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", str(target / "sub"),
                      "--quiet"], capsys)
    assert code == 2 and "no folder can be made" in err and target.read_text() == "mine"


def test_out_where_no_folder_can_be_made_refused(capsys, no_processes):
    """/proc takes no new folders, even for root (for whom every permission check passes)."""
    code, err = _run(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", "/proc/cubesat_bench_out",
                      "--quiet", "--mode", "direct", "--duration", "1"], capsys)
    assert code == 2 and "--out '/proc/cubesat_bench_out'" in err


def test_out_empty_string_refused(tmp_path, capsys, no_processes, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = _run(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", "", "--quiet"], capsys)
    assert code == 2 and "--out ''" in err
    assert list(tmp_path.iterdir()) == []  # not silently runs/quickstart


def test_reused_out_refused_and_left_as_it_was(tmp_path, capsys, no_processes):
    old = _old_run(tmp_path / "old")
    before = {p.name: p.read_bytes() for p in old.iterdir()}
    code, err = _run(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", str(old), "--quiet"], capsys)
    assert code == 2 and "--overwrite" in err
    assert {p.name: p.read_bytes() for p in old.iterdir()} == before


def test_overwrite_refuses_a_folder_that_is_not_a_run(tmp_path, capsys, no_processes):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    code, err = _run(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", str(mine), "--overwrite",
                      "--quiet"], capsys)
    assert code == 2 and "not a run folder" in err and (mine / "notes.txt").read_text() == "keep me"


def test_overwrite_refuses_a_run_folder_holding_a_scenario(tmp_path, capsys, no_processes):
    old = _old_run(tmp_path / "old")
    (old / "my_scenario.toml").write_text(QUICKSTART)
    code, err = _run(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", str(old), "--overwrite",
                      "--quiet"], capsys)
    assert code == 2 and "my_scenario.toml" in err and (old / "my_scenario.toml").exists()


def test_clearing_stays_inside_the_folder(tmp_path):
    """bench.run.outdir.prepare_out_dir: entries removed, a symbolic link removed as a link
    (what it points at is untouched), a sub-folder removed, the folder kept."""
    from bench.run.outdir import prepare_out_dir
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.txt").write_text("keep")
    old = _old_run(tmp_path / "old")
    (old / "plots").mkdir()
    (old / "plots" / "a.png").write_bytes(b"png")
    (old / "link_to_outside").symlink_to(outside, target_is_directory=True)
    assert prepare_out_dir(old, overwrite=True) == old
    assert old.is_dir() and list(old.iterdir()) == []
    assert (outside / "precious.txt").read_text() == "keep"


def test_overwrite_run_does_not_count_the_old_tlog(tmp_path, capsys):
    """The issue's mixed run: an old mavlink.tlog stayed and the new summary counted its
    messages. With --overwrite the folder is cleared first: a direct run writes no tlog,
    so the summary counts 0 messages and the old files are gone."""
    import json
    old = _old_run(tmp_path / "old")
    (old / "report.html").write_text("old report")
    code = cli.main(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", str(old), "--overwrite",
                     "--quiet", "--mode", "direct", "--duration", "1", "--set", "output.plots=false"])
    assert code == 0
    summary = json.loads((old / "summary.json").read_text())
    assert summary["mavlink_messages"] == 0 and summary["ticks"] == 10
    assert not (old / "mavlink.tlog").exists() and not (old / "report.html").exists()


# ------------------------------------------------------------------ what stays accepted

@pytest.mark.parametrize("url", ["udp:127.0.0.1:14550", "udpin:0.0.0.0:14550", "udpout:localhost:14551",
                                 "udpbcast:192.168.1.255:14550", "tcp:127.0.0.1:5760", "tcpin:127.0.0.1:5760",
                                 "/dev/ttyUSB0,57600", "COM3", "COM12,115200"])
def test_pymavlink_connection_strings_accepted(url):
    """pymavlink's mavutil.mavlink_connection forms (udp/udpin/udpout/udpbcast/tcp/tcpin
    HOST:PORT, a serial device with an optional baud rate) stay valid."""
    from bench.scenario import mavlink_url_problem
    assert mavlink_url_problem(url) is None


@pytest.mark.parametrize("url", ["udp:127.0.0.1:0", "udp:127.0.0.1:65536", "udp::14550", "udp:999.1.1.1:14550",
                                 "udp:127.0.0.1:-1", "tcp:host name:5760", "/dev/", "COMX"])
def test_pymavlink_connection_strings_refused(url):
    from bench.scenario import mavlink_url_problem
    assert url.split(",")[0][:20].split(":")[0] in mavlink_url_problem(url)


def test_new_and_empty_out_folders_accepted(tmp_path):
    """bench.run.outdir: a new folder (parents made) and an existing empty one are fine."""
    from bench.run.outdir import check_out_dir, prepare_out_dir
    check_out_dir(tmp_path / "a" / "b")
    (tmp_path / "empty").mkdir()
    check_out_dir(tmp_path / "empty")
    assert prepare_out_dir(tmp_path / "a" / "b").is_dir()
    assert not (tmp_path / "a" / "b" / "x").exists()


def test_foreign_fsw_command_accepted(tmp_path):
    """The forms docs/interface.md gives: the interpreter with a script and placeholders."""
    import sys
    from bench.scenario import fsw_command_problem
    script = tmp_path / "my_fsw.py"
    script.write_text("pass\n")
    assert fsw_command_problem(f"{sys.executable} {script} --can {{can}} --config {{config}} --out {{out}}") is None
    assert fsw_command_problem(f"'{sys.executable}' -c 'import sys; print({{{{1: 2}}}})'") is None


def test_plant_survives_the_limits(tmp_path):
    """At the limits themselves (start at 100 km, |w| = 360 deg/s, bench.scenario.base) the
    plant steps 20 s with every truth value finite: the bounds refuse only what it cannot
    carry. Reference: the limits table of docs/scenarios.md."""
    import numpy as np
    import pandas as pd
    out = tmp_path / "edge"
    code = cli.main(["run", str(REPO_ROOT / "scenarios" / "quickstart.toml"), "--out", str(out), "--quiet",
                     "--mode", "direct", "--duration", "20", "--set", "attitude.w_body_degps=[0.0, 360.0, 0.0]",
                     "--set", "orbit.altitude_km=100", "--set", "run.stop_on_reentry_altitude_km=50",
                     "--set", "output.plots=false"])
    assert code == 0
    truth = pd.read_parquet(out / "truth.parquet")
    assert len(truth) == 41  # 20 s at output.truth_rate_hz = 2, and the state after the last step
    assert np.isfinite(truth.select_dtypes("number").to_numpy()).all()
    assert truth["altitude_m"].iloc[0] == pytest.approx(100e3, abs=1.0)  # a circular start at the bound


@pytest.mark.parametrize("field,value", [pytest.param("duration_s", 10**400, id="duration 400 digits"),
                                         pytest.param("duration_s", 10**5000, id="duration 5000 digits"),
                                         pytest.param("duration_s", "600", id="duration text"),
                                         pytest.param("realtime", 10**5000, id="realtime 5000 digits"),
                                         pytest.param("realtime", True, id="realtime bool")])
def test_run_options_that_are_no_float_refused(field, value, tmp_path):
    """RunOptions from Python code (bench.run.options.check_options): a value float() cannot
    hold or that is not a number is a RunOptionsError naming the option (found by
    benchmarks/fuzz_scenario.py: a 400-digit integer raised OverflowError)."""
    from bench.run.options import RunOptions, RunOptionsError, check_options
    from bench.scenario import load_scenario
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml")
    with pytest.raises(RunOptionsError, match=f"--{field.split('_')[0]}"):
        check_options(scn, RunOptions(out_dir=tmp_path / "out", **{field: value}))
    assert not (tmp_path / "out").exists()
