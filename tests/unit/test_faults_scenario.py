"""The [[faults]] section: entries accepted, bad ones refused naming the key and the fix,
entries addressed by index from --set and from a campaign's --vary.

References: docs/scenarios.md ([[faults]]: units, types, parameters and their ranges);
the rule that a unit × type the bench does not implement is refused with the list of
what is (unlike PX4, which accepts combinations its simulator ignores).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.campaign.spec import build_spec, member_scenario, prepare
from bench.run.faults import check_plan
from bench.run.build import spacecraft_of
from bench.scenario import ScenarioError, load_scenario
from bench.scenario.faults import implemented

QUICKSTART = Path(__file__).resolve().parents[2] / "scenarios" / "quickstart.toml"


def _with_faults(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "faulty.toml"
    path.write_text(QUICKSTART.read_text() + "\n" + text)
    return path


def _problems(tmp_path: Path, text: str, sets=()) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        scn = load_scenario(_with_faults(tmp_path, text), list(sets))
        check_plan(scn, spacecraft_of(scn))
    return [f"{p.path}: {p.message}" for p in err.value.problems]


def test_entries_accepted_with_defaults_filled(tmp_path):
    scn = load_scenario(_with_faults(tmp_path, """
[[faults]]
unit = "mag"
type = "stuck"
start_s = 10.0
end_s = 20.0
parameters = { axes = [1] }

[[faults]]
unit = "bus"
type = "loss"
start_s = 5
parameters = { rate = 0.5, messages = ["MAG", "CSS_A"] }
"""))
    assert [(f.unit, f.type, f.start_s, f.end_s) for f in scn.faults] == [("mag", "stuck", 10.0, 20.0),
                                                                          ("bus", "loss", 5.0, None)]
    assert scn.faults[1].resolved() == {"rate": 0.5, "messages": ["MAG", "CSS_A"], "direction": "both"}


def test_a_scenario_without_faults_hashes_as_before():
    """An empty plan leaves the scenario hash as it was before [[faults]] existed (the
    key is left out), so recorded runs still match their scenario."""
    scn = load_scenario(QUICKSTART)
    assert scn.faults == []
    assert load_scenario(QUICKSTART, ["faults=[]"]).scenario_hash() == scn.scenario_hash()


def test_unit_and_type_not_implemented_are_refused_with_the_list(tmp_path):
    (msg,) = _problems(tmp_path, '[[faults]]\nunit = "wheel_drive"\ntype = "garbage"\nstart_s = 1.0\n')
    assert msg.startswith("faults.0.type: wheel_drive has no fault type 'garbage'")
    assert "implemented for wheel_drive: off, stiction, friction, power_limited" in msg
    assert "bus: loss, bit_flip, delay, babbling, bus_off" in msg
    (msg,) = _problems(tmp_path, '[[faults]]\nunit = "star_tracker"\ntype = "off"\nstart_s = 1.0\n')
    assert msg.startswith("faults.0.unit: 'star_tracker' is not a fault unit; units: gps, mag")


@pytest.mark.parametrize("params, key, words", [
    ("{ rate = 1.5 }", "faults.0.parameters.rate", "outside [0, 1]"),
    ("{ }", "faults.0.parameters.rate", "needs rate"),
    ("{ rate = 0.5, speed = 2 }", "faults.0.parameters.speed", "has no parameter 'speed'"),
    ("{ rate = 'half' }", "faults.0.parameters.rate", "must be a number"),
    ("{ rate = 0.5, messages = ['MAGNETO'] }", "faults.0.parameters.messages", "not sensor or command messages"),
    ("{ rate = 0.5, direction = 'up' }", "faults.0.parameters.direction", "not one of to_fsw, to_devices, both"),
    ("{ rate = 0.5, messages = ['THRUST_CMD'], direction = 'to_fsw' }", "faults.0.parameters.messages",
     "do not travel to_fsw"),
])
def test_bad_bus_parameters_named(tmp_path, params, key, words):
    (msg,) = _problems(tmp_path, f'[[faults]]\nunit = "bus"\ntype = "loss"\nstart_s = 1.0\nparameters = {params}\n')
    assert msg.startswith(key) and words in msg


def test_times_and_fitted_parts_checked(tmp_path):
    """end_s before start_s, a start after the run, a disabled sensor, a wheel or a
    tachometer channel the spacecraft does not have: each refused by its key."""
    (msg,) = _problems(tmp_path, '[[faults]]\nunit = "mag"\ntype = "off"\nstart_s = 5.0\nend_s = 2.0\n')
    assert msg.startswith("faults.0.end_s: end_s (2.0) must be after start_s (5.0)")
    (msg,) = _problems(tmp_path, '[[faults]]\nunit = "mag"\ntype = "off"\nstart_s = 1e5\n')
    assert msg.startswith("faults.0.start_s: the fault starts at 100000.0 s, after the run ends")
    (msg,) = _problems(tmp_path, '[[faults]]\nunit = "fss"\ntype = "off"\nstart_s = 1.0\n')
    assert msg.startswith("faults.0.unit: sensors.fss is not fitted")
    (msg,) = _problems(tmp_path, '[[faults]]\nunit = "wheel_drive"\ntype = "off"\nstart_s = 1.0\n'
                                 'parameters = { wheel = 3 }\n')
    assert msg.startswith("faults.0.parameters.wheel: wheel 3 is not fitted (3 wheels") and "wheel = 0..2" in msg
    (msg,) = _problems(tmp_path, '[[faults]]\nunit = "tach"\ntype = "stuck"\nstart_s = 1.0\n'
                                 'parameters = { axes = [4] }\n')
    assert msg.startswith("faults.0.parameters.axes: tachometer channels [4] have no wheel")


def test_every_unit_has_a_type_and_sensors_share_theirs():
    table = implemented()
    assert set(table) == {"gps", "mag", "css", "fss", "imu", "tach", "wheel_drive", "thruster_unit", "mtq_driver",
                          "bus", "fsw", "ground_link", "bus_server"}
    assert len({table[u] for u in ("gps", "mag", "css", "fss", "imu", "tach")}) == 1


def test_set_and_campaign_address_entries_by_index(tmp_path):
    """--set faults.0.start_s=12.5 and faults.0.parameters.axes=[2] change the first
    entry; a campaign disperses its start (uniform), its type (choice) and a bus rate,
    each member's scenario holding the drawn values."""
    path = _with_faults(tmp_path, '[[faults]]\nunit = "mag"\ntype = "stuck"\nstart_s = 10.0\n'
                                  '[[faults]]\nunit = "bus"\ntype = "loss"\nstart_s = 1.0\n'
                                  'parameters = { rate = 0.1 }\n')
    scn = load_scenario(path, ["faults.0.start_s=12.5", "faults.0.parameters.axes=[2]"])
    assert (scn.faults[0].start_s, scn.faults[0].parameters) == (12.5, {"axes": [2]})
    spec = build_spec(path, out=str(tmp_path / "camp"), runs=4, seed=7,
                      vary=["faults.0.start_s=uniform(5, 15)", 'faults.0.type=choice("stuck", "off")',
                            "faults.1.parameters.rate=uniform(0.2, 0.8)"])
    plan = prepare(spec)
    seen_types = set()
    for member in plan.members:
        m = member_scenario(spec, member)
        assert 5.0 <= m.faults[0].start_s <= 15.0 and m.faults[0].start_s == member.values["faults.0.start_s"]
        assert 0.2 <= m.faults[1].parameters["rate"] <= 0.8
        seen_types.add(m.faults[0].type)
    assert seen_types <= {"stuck", "off"}


def test_campaign_disperses_a_faults_unit(tmp_path):
    """The unit is a dimension too: each member's scenario holds the unit drawn, the
    value the campaign recorded for it, and the type still checked against it."""
    path = _with_faults(tmp_path, '[[faults]]\nunit = "mag"\ntype = "stuck"\nstart_s = 10.0\n')
    spec = build_spec(path, out=str(tmp_path / "camp"), runs=8, seed=3,
                      vary=['faults.0.unit=choice("mag", "gps", "css")', "faults.0.start_s=uniform(10, 50)"])
    units = set()
    for member in prepare(spec).members:
        m = member_scenario(spec, member)
        assert m.faults[0].unit == member.values["faults.0.unit"] and m.faults[0].type == "stuck"
        assert 10.0 <= m.faults[0].start_s <= 50.0
        units.add(m.faults[0].unit)
    assert len(units) >= 2 and units <= {"mag", "gps", "css"}


def test_mav_cmd_inject_failure_maps_onto_the_plan():
    """PX4's FAILURE_UNIT × FAILURE_TYPE (numbers from pymavlink's common.xml: GYRO 0,
    MAG 2, GPS 4, MOTOR 101; OFF 1, STUCK 2, DELAYED 6) become plan entries; a
    combination the bench does not implement is refused with the list."""
    from bench.scenario.faults import check_fault, from_inject_failure, px4_enum_values
    v = px4_enum_values()
    assert (v["FAILURE_UNIT_SENSOR_GYRO"], v["FAILURE_UNIT_SENSOR_MAG"], v["FAILURE_UNIT_SYSTEM_MOTOR"]) == (0, 2, 101)
    assert from_inject_failure(2, 2) == ("mag", "stuck", {})
    assert from_inject_failure(0, 3) == ("imu", "garbage", {"axes": [0, 1, 2]})
    assert from_inject_failure(101, 1, 2) == ("wheel_drive", "off", {"wheel": 1})
    unit, kind, params = from_inject_failure(4, 6)
    assert (unit, kind) == ("gps", "delayed") and check_fault(unit, kind, params)[1] == []
    with pytest.raises(ValueError, match="not implemented; implemented: units FAILURE_UNIT_SENSOR_GYRO"):
        from_inject_failure(3, 1)   # barometer
    with pytest.raises(ValueError, match="only FAILURE_TYPE_OFF"):
        from_inject_failure(101, 2, 1)


def test_scenario_check_refuses_a_process_fault_its_own_run_cannot_carry(tmp_path):
    """check_parts (what `cubesat-bench run` and a campaign call before anything starts)
    refuses a flight-software crash in a scenario whose own run is `direct`, with the
    fix named, as the runner's check with the run's options does."""
    from bench.scenario import check_parts
    scn = load_scenario(_with_faults(tmp_path, """
[[faults]]
unit = "fsw"
type = "crash"
start_s = 5.0
"""), ['run.mode="direct"', "fsw.watchdog_s=3.0"])
    with pytest.raises(ScenarioError) as err:
        check_parts(scn)
    assert [p.path for p in err.value.problems] == ["faults.0.unit"]
    assert 'run.mode = "hil"' in err.value.problems[0].message
    # the same scenario in hil passes the check
    check_parts(load_scenario(_with_faults(tmp_path, """
[[faults]]
unit = "fsw"
type = "crash"
start_s = 5.0
"""), ['run.mode="hil"', "fsw.watchdog_s=3.0"]))


def test_scenario_check_judges_process_faults_by_the_run_options(tmp_path):
    """A direct-mode scenario with a flight-software crash run with `--mode hil`: the
    options' check (bench.run.options.check_options -> check_parts) accepts it, and
    refuses it when the options keep the scenario's direct mode."""
    from bench.run.options import RunOptions, check_options
    scn = load_scenario(_with_faults(tmp_path, """
[[faults]]
unit = "fsw"
type = "crash"
start_s = 5.0
"""), ['run.mode="direct"', "fsw.watchdog_s=3.0"])
    check_options(scn, RunOptions(out_dir=tmp_path / "hil", mode="hil"))
    with pytest.raises(ScenarioError) as err:
        check_options(scn, RunOptions(out_dir=tmp_path / "direct"))
    assert [p.path for p in err.value.problems] == ["faults.0.unit"]
