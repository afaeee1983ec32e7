"""[fsw.knowledge]: the flight software's knowledge of its vehicle, apart from the truth.

References: without the table the configuration holds the spacecraft spec's own mass
properties and thruster (`SpacecraftSpec.mass_properties`, the spec's thruster entry)
and the scenario hash is the one of a file without the key; with it, the configuration
holds exactly the values written, whatever the truth (the spacecraft spec, its
overrides, the sensors' error models) says.
"""

import numpy as np
import pytest

from bench.run.build import KNOWLEDGE_KEYS, build_plant, build_sensors, fsw_config, knowledge_of, spacecraft_of
from bench.scenario import REPO_ROOT, Knowledge, ScenarioError, load_scenario

SPINUP = REPO_ROOT / "scenarios" / "seed001_spinup.toml"
QUICK = REPO_ROOT / "scenarios" / "quickstart.toml"


def _cfg(scn):
    spec = spacecraft_of(scn)
    return fsw_config(scn, spec, build_sensors(scn, spec))


def test_keys_are_configuration_fields_and_documented():
    from firmware_sim.config import FswConfig
    assert set(KNOWLEDGE_KEYS) == set(Knowledge.model_fields)
    assert set(KNOWLEDGE_KEYS) <= set(FswConfig.__dataclass_fields__)
    doc = (REPO_ROOT / "docs" / "scenarios.md").read_text()
    for key in KNOWLEDGE_KEYS:
        assert f"`{key}`" in doc, f"docs/scenarios.md must describe fsw.knowledge.{key}"


def test_without_the_table_the_flight_software_knows_the_nominal_spacecraft():
    scn = load_scenario(SPINUP)
    spec = spacecraft_of(scn)
    m, com, inertia = spec.mass_properties()
    cfg = _cfg(scn)
    assert cfg.mass_kg == pytest.approx(5.0, abs=1e-12)           # spacecraft/seed001_apex.toml: 4.95 + 0.05
    assert cfg.mass_kg == m
    assert np.array_equal(np.asarray(cfg.inertia_kgm2), inertia)
    assert np.array_equal(np.asarray(cfg.com_body_m), com)
    assert cfg.thruster_axis_body == tuple(spec.thrusters[0].direction)
    assert cfg.thruster_position_body_m == (-0.1, 0.0, 0.0)        # the scenario's actuators.thruster.position_m
    assert scn.fsw.knowledge.given() == {}
    bare = scn.scenario_hash()
    written = load_scenario(SPINUP, ["fsw.knowledge.mass_kg=5.0"])
    assert written.scenario_hash() != bare                          # a table given is part of the run


def test_given_values_reach_the_configuration_exactly():
    sets = ["fsw.knowledge.mass_kg=5.1", "fsw.knowledge.com_body_m=[0.003, -0.001, 0.017]",
            "fsw.knowledge.thruster_axis_body=[0.9998476951563913, 0.0, 0.01745240643728351]",
            "fsw.knowledge.inertia_kgm2=[[0.09, 0.0, 0.0], [0.0, 0.12, 0.0], [0.0, 0.0, 0.05]]",
            "fsw.knowledge.mag_sigma_nT=900.0", "fsw.knowledge.gyro_rrw_rad_s1p5=2e-7",
            "fsw.knowledge.drag_area_m2=0.06"]
    cfg = _cfg(load_scenario(SPINUP, sets))
    assert cfg.mass_kg == 5.1
    assert cfg.com_body_m == (0.003, -0.001, 0.017)
    assert cfg.thruster_axis_body == (0.9998476951563913, 0.0, 0.01745240643728351)
    assert cfg.inertia_kgm2 == ((0.09, 0.0, 0.0), (0.0, 0.12, 0.0), (0.0, 0.0, 0.05))
    assert (cfg.mag_sigma_nT, cfg.gyro_rrw_rad_s1p5, cfg.drag_area_m2) == (900.0, 2e-7, 0.06)


def test_truth_changes_leave_the_given_knowledge_alone():
    pin = ["fsw.knowledge.mass_kg=5.0", "fsw.knowledge.com_body_m=[0.002184, -0.001538, 0.016558]",
           "fsw.knowledge.mag_sigma_nT=1667.0", "fsw.knowledge.thruster_position_body_m=[-0.1, 0.0, 0.0]"]
    truth = ["spacecraft.overrides.bus.dry_mass_kg=6.0", "spacecraft.overrides.bus.com_offset_m=[0.0, 0.0, 0.03]",
             "sensors.mag.overrides.noise_nT=50.0", "actuators.thruster.position_m=[-0.1, 0.0, 0.05]"]
    scn = load_scenario(SPINUP, pin + truth)
    cfg = _cfg(scn)
    plant = build_plant(scn)
    m_true, com_true, _ = plant.spec.mass_properties()
    assert m_true == pytest.approx(6.05, abs=1e-12)                 # the truth moved ...
    assert com_true[2] != pytest.approx(0.016558, abs=1e-4)
    assert plant.spec.thrusters[0].position_m == [-0.1, 0.0, 0.05]
    assert cfg.mass_kg == 5.0                                       # ... the knowledge did not
    assert cfg.com_body_m == (0.002184, -0.001538, 0.016558)
    assert cfg.mag_sigma_nT == 1667.0
    assert cfg.thruster_position_body_m == (-0.1, 0.0, 0.0)


def test_knowledge_of_is_plain_and_complete():
    scn = load_scenario(QUICK)
    k = knowledge_of(scn, spacecraft_of(scn))
    assert list(k) == list(KNOWLEDGE_KEYS)
    assert all(type(x) is float for row in k["inertia_kgm2"] for x in row)   # writable as TOML, round-trips
    assert type(k["mass_kg"]) is float


@pytest.mark.parametrize("item, named, says", [
    ("fsw.knowledge.inertia_kgm2=[[0.1, 0.01, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.05]]",
     "fsw.knowledge.inertia_kgm2", "not symmetric"),
    ("fsw.knowledge.inertia_kgm2=[[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.05]]",
     "fsw.knowledge.inertia_kgm2", "triangle"),
    ("fsw.knowledge.inertia_kgm2=[[0.1, 0.0, 0.0], [0.0, -0.1, 0.0], [0.0, 0.0, 0.05]]",
     "fsw.knowledge.inertia_kgm2", "positive-definite"),
    ("fsw.knowledge.thruster_axis_body=[1.0, 0.1, 0.0]", "fsw.knowledge.thruster_axis_body", "unit vector"),
    ("fsw.knowledge.mass_kg=-1.0", "fsw.knowledge.mass_kg", "expected a value > 0"),
    ("fsw.knowledge.mag_sigma_nT=0.0", "fsw.knowledge.mag_sigma_nT", "expected a value > 0"),
    ("fsw.knowledge.com_body_m=[0.0, 0.0]", "fsw.knowledge.com_body_m", "3"),
    ("fsw.knowledge.mass_kgs=4.0", "fsw.knowledge.mass_kgs", "mass_kg"),
])
def test_bad_knowledge_refused_naming_the_key(item, named, says):
    with pytest.raises(ScenarioError) as err:
        load_scenario(SPINUP, [item])
    text = str(err.value)
    assert named in text and says in text, text


def test_thrust_range_order_checked():
    with pytest.raises(ScenarioError) as err:
        load_scenario(SPINUP, ["fsw.knowledge.thrust_min_N=0.3", "fsw.knowledge.thrust_max_N=0.25"])
    assert "fsw.knowledge.thrust_min_N" in str(err.value) and "swap" in str(err.value)
