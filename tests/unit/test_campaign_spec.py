"""Campaign specs: refused before any run with the key named; parameters as applied.

The reference for "applied" is the sampled value itself: every dispersion kind is read
back from the plant, the sensors and the flight-software configuration built from the
member's scenario (`bench.campaign.applied.Built`, the `bench.run.build` functions a
run uses) and must equal what was drawn (AVSLab/basilisk #1164: dispersions silently
never applied because no one read the state back).
"""

import math

import numpy as np
import pytest

from bench.campaign.applied import Built, reads_back
from bench.campaign.spec import CampaignError, build_spec, member_scenario, prepare
from bench.cli.main import main
from bench.scenario import REPO_ROOT

SEED001 = REPO_ROOT / "scenarios" / "seed001_raan_electric.toml"
QUICK = REPO_ROOT / "scenarios" / "quickstart.toml"


def _refused(tmp_path, capsys, *vary, scenario=SEED001, extra=()):
    out = tmp_path / "c"
    code = main(["campaign", str(scenario), "--runs", "2", "--out", str(out), "--quiet",
                 *[a for v in vary for a in ("--vary", v)], *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert not (out / "runs").exists()          # refused before any run started
    return err


@pytest.mark.parametrize("vary, named", [
    ("orbit.inclinaton_deg=normal(sigma=0.1)", "orbit.inclinaton_deg: unknown key"),
    ("orbit.inclination_deg=normal(45, -0.1)", "orbit.inclination_deg: sigma = -0.1 < 0"),
    ("environment.atmosphere=grid(1, 2)", "environment.atmosphere: grid over a non-numeric key"),
    ("spacecraft.overrides.bus.inertia=inertia(0.05)", "spacecraft.overrides.bus.inertia: unknown key"),
    ("fsw.gains.energy.gain=uniform(0, 1)", "fsw.gains.energy.gain: unknown key"),
    ("run.seed=uniform(0, 10)", "run.seed:"),
    ("fsw.knowledge.mass=normal(sigma=0.1)", "fsw.knowledge.mass: unknown key"),
    ("fsw.knowledge.thruster_axis_body=cone(half_angle_deg=1, sigma_deg=1)", "exactly one of"),
])
def test_bad_dispersion_refused_naming_the_key(tmp_path, capsys, vary, named):
    assert named in _refused(tmp_path, capsys, vary)


def test_sampled_value_the_loader_refuses_is_refused_before_any_run(tmp_path, capsys):
    # inclination above 180 deg: the scenario schema refuses the drawn value of some member
    err = _refused(tmp_path, capsys, "orbit.inclination_deg=uniform(170, 200)")
    assert "orbit.inclination_deg" in err and "out of range" in err


def test_unknown_option_values_refused(tmp_path, capsys):
    err = _refused(tmp_path, capsys, "orbit.raan_deg=uniform(0, 1)", extra=["--scheduler", "10.0.0.1:8786"])
    assert "--scheduler" in err


def test_campaign_file_and_command_line_merge():
    spec = build_spec(REPO_ROOT / "scenarios" / "campaign_seed001_alpha.toml", out="x", runs=3)
    assert spec.runs == 3                                   # the command line wins
    assert spec.scenario == SEED001.resolve()              # relative to the campaign file
    assert [d.kind for d in spec.dispersions][0] == "grid"
    assert spec.expectations and spec.expectations[0].metric


# one key per dispersion kind, on the scenario that has it
KINDS = [
    (SEED001, "orbit.inclination_deg=normal(sigma=0.2)"),
    (SEED001, "orbit.raan_deg=uniform(40, 50)"),
    (SEED001, "orbit.a_km=normal(6787.072, 2.0, low=6780, high=6795)"),
    (SEED001, "sensors.mag.overrides.noise_nT=loguniform(10, 2000)"),
    (SEED001, "environment.eclipse=choice('conical', 'cylindrical', 'none')"),
    (SEED001, "actuators.thruster.misalignment_deg=grid(0, 5, 10, 15)"),
    (SEED001, "spacecraft.overrides.bus.inertia_kgm2=inertia(0.05, 2.0)"),
    (SEED001, "attitude.pointing_error_rsw_deg=rotation(sigma_deg=1.0)"),
    (SEED001, "spacecraft.overrides.thrusters.0.direction=cone(2.0)"),
    (SEED001, "spacecraft.overrides.bus.com_offset_m=box([0.001, 0.001, 0.002])"),
    (SEED001, "fsw.gains.ekf.burn_q_frac=uniform(1.0, 3.0)"),
    (SEED001, "fsw.burns.0.thrust_N=normal(0.00025, 0.00001)"),
    (SEED001, "sensors.gps.overrides.pos_noise_m=uniform(0.0, 5.0)"),
    (SEED001, "fsw.knowledge.mass_kg=normal(sigma=0.1)"),
    (SEED001, "fsw.knowledge.com_body_m=box(0.002)"),
    (SEED001, "fsw.knowledge.thruster_axis_body=cone(sigma_deg=1.0)"),
    (SEED001, "fsw.knowledge.inertia_kgm2=inertia(0.05, 1.0)"),
    (SEED001, "fsw.knowledge.mag_sigma_nT=loguniform(100, 2000)"),
    (QUICK, "attitude.q_ib=rotation(angle_deg=10.0)"),
    (QUICK, "attitude.w_body_degps=normal(0.0, 1.0)"),
    (QUICK, "actuators.thruster.thrust_noise_frac=uniform(0.0, 0.01)"),
]


def _close(applied, sampled, key):
    if isinstance(sampled, str):
        return applied == sampled
    a, s = np.asarray(applied, dtype=float), np.asarray(sampled, dtype=float)
    if key.endswith(("raan_deg", "argp_deg", "true_anomaly_deg")):
        return abs((a - s + 180.0) % 360.0 - 180.0) < 1e-7
    if key == "attitude.q_ib":
        return np.allclose(a, s, atol=1e-12) or np.allclose(a, -s, atol=1e-12)
    if key == "orbit.a_km":       # a from vis-viva of the built state: round-off of r, v in m
        return abs(a - s) < 1e-6
    return np.allclose(a, s, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("scenario, vary", KINDS, ids=[v.split("=")[0] + ":" + v.split("=")[1].split("(")[0]
                                                        for _, v in KINDS])
def test_applied_equals_sampled_for_every_kind(tmp_path, scenario, vary):
    spec = build_spec(scenario, out=str(tmp_path), runs=4, seed=4, vary=[vary])
    plan = prepare(spec)
    key = spec.dispersions[0].key
    assert reads_back(key), f"{key} must be read back from a built object"
    drawn = set()
    for member in plan.members:
        sampled = member.values[key]
        applied = Built(member_scenario(spec, member)).applied([key])[key]
        assert _close(applied, sampled, key), f"{key}: applied {applied} != sampled {sampled}"
        drawn.add(repr(sampled))
    if spec.dispersions[0].kind not in ("choice", "grid"):
        assert len(drawn) == len(plan.members)   # every member got its own value
    else:
        assert len(drawn) >= 2


def test_members_differ_from_the_nominal_and_grid_is_full_factorial(tmp_path):
    spec = build_spec(SEED001, out=str(tmp_path), runs=3, seed=1,
                      vary=["actuators.thruster.misalignment_deg=grid(0, 15)", "orbit.raan_deg=grid(44, 46)",
                            "orbit.inclination_deg=normal(sigma=0.1)"])
    plan = prepare(spec)
    cells = [(m.values["actuators.thruster.misalignment_deg"], m.values["orbit.raan_deg"]) for m in plan.members]
    assert cells == [(0, 44)] * 3 + [(0, 46)] * 3 + [(15, 44)] * 3 + [(15, 46)] * 3
    incl = [m.values["orbit.inclination_deg"] for m in plan.members]
    assert len(set(incl)) == 12 and all(abs(i - 45.0) < 1.0 for i in incl)


def test_a_key_the_plant_does_not_take_is_marked_not_read_back():
    # environment.corotating_atmosphere is a scenario key the plant's environment has no field for
    assert not reads_back("environment.corotating_atmosphere")
    assert reads_back("environment.eclipse")


def test_refusal_of_a_member_names_run_and_key(tmp_path):
    spec = build_spec(SEED001, out=str(tmp_path), runs=50, seed=2,
                      vary=["orbit.e=normal(0.005, 0.01)"])   # some members draw e < 0
    with pytest.raises(CampaignError) as err:
        prepare(spec)
    text = str(err.value)
    assert text.startswith("run ") and "orbit.e" in text
    assert math.isfinite(float(text.split("orbit.e=")[1].split(")")[0].split(",")[0]))
