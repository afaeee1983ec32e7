"""Truth and knowledge dispersed apart in a campaign.

Reference: the values read back from the flight-software configuration and the plant
built for each member (`bench.campaign.applied.Built`, the `bench.run.build` functions
a run uses). A truth dispersion must leave every knowledge value at the campaign
scenario's nominal one (bench.run.build.knowledge_of of the unperturbed scenario); a
knowledge dispersion must reach the configuration exactly and leave the truth alone.
"""

import numpy as np
import pytest

from bench.campaign.applied import Built
from bench.campaign.dispersions import draw_tilt
from bench.campaign.spec import build_spec, load_base, member_scenario, prepare
from bench.run.build import KNOWLEDGE_KEYS, knowledge_of, spacecraft_of
from bench.scenario import REPO_ROOT

SPINUP = REPO_ROOT / "scenarios" / "seed001_spinup.toml"


def _config_knowledge(cfg):
    return {k: np.asarray(getattr(cfg, k), float) for k in KNOWLEDGE_KEYS}


def test_truth_dispersions_leave_the_flight_knowledge_at_nominal(tmp_path):
    spec = build_spec(SPINUP, out=str(tmp_path), runs=4, seed=3, vary=[
        "spacecraft.overrides.bus.dry_mass_kg=normal(sigma=0.2)",
        "spacecraft.overrides.bus.com_offset_m=box(0.003)",
        "spacecraft.overrides.bus.inertia_kgm2=inertia(0.05, 1.0)",
        "spacecraft.overrides.thrusters.0.direction=cone(2.0)",
        "actuators.thruster.position_m=box(0.01)",
        "sensors.mag.overrides.noise_nT=uniform(10, 2000)",
        "sensors.imu.overrides.gyro_arw_rad_per_sqrt_s=uniform(1e-5, 1e-4)"])
    plan = prepare(spec)
    base = load_base(spec)
    nominal = knowledge_of(base, spacecraft_of(base))
    for member in plan.members:
        built = Built(member_scenario(spec, member))
        # the truth took the drawn values ...
        assert built.plant.spec.bus.dry_mass_kg == member.values["spacecraft.overrides.bus.dry_mass_kg"]
        assert built.applied(["sensors.mag.overrides.noise_nT"])["sensors.mag.overrides.noise_nT"] == \
            member.values["sensors.mag.overrides.noise_nT"]
        m_true, com_true, _ = built.plant.spec.mass_properties()
        assert abs(m_true - nominal["mass_kg"]) > 0 and np.any(com_true != np.asarray(nominal["com_body_m"]))
        # ... and the flight software still believes the nominal vehicle, bit for bit
        got = _config_knowledge(built.cfg)
        for k in KNOWLEDGE_KEYS:
            assert np.array_equal(got[k], np.asarray(nominal[k], float)), k


def test_knowledge_dispersions_reach_the_configuration_and_leave_the_truth(tmp_path):
    spec = build_spec(SPINUP, out=str(tmp_path), runs=4, seed=5, vary=[
        "fsw.knowledge.mass_kg=normal(sigma=0.1)", "fsw.knowledge.com_body_m=normal(sigma=0.001)",
        "fsw.knowledge.thruster_axis_body=cone(sigma_deg=1.0)", "fsw.knowledge.gps_sigma_r_m=uniform(1, 10)"])
    plan = prepare(spec)
    base = load_base(spec)
    truth_m, truth_com, _ = spacecraft_of(base).mass_properties()
    truth_dir = spacecraft_of(base).thrusters[0].direction
    for member in plan.members:
        built = Built(member_scenario(spec, member))
        assert built.cfg.mass_kg == member.values["fsw.knowledge.mass_kg"]
        assert list(built.cfg.com_body_m) == member.values["fsw.knowledge.com_body_m"]
        assert list(built.cfg.thruster_axis_body) == member.values["fsw.knowledge.thruster_axis_body"]
        assert built.cfg.gps_sigma_r_m == member.values["fsw.knowledge.gps_sigma_r_m"]
        m, com, _ = built.plant.spec.mass_properties()
        assert m == truth_m and np.array_equal(com, truth_com)
        assert built.plant.spec.thrusters[0].direction == truth_dir
        assert np.array_equal(built.plant.spec.thrusters[0].force_direction_body(), np.asarray(truth_dir, float))


def test_tilt_has_the_stated_one_sigma():
    # reference: the tilt's two components across the axis are N(0, sigma) each, so the
    # mean square tilt angle is 2 sigma^2 (Rayleigh); 4000 draws give it to about 3 %
    rng = np.random.default_rng(7)
    d0 = np.array([1.0, 0.0, 0.0])
    tilts = np.array([draw_tilt(d0, 1.0, rng) for _ in range(4000)])
    assert np.allclose(np.linalg.norm(tilts, axis=1), 1.0, atol=1e-14)
    ang = np.degrees(np.arccos(np.clip(tilts @ d0, -1.0, 1.0)))
    assert np.sqrt(np.mean(ang ** 2)) == pytest.approx(np.sqrt(2.0), rel=0.05)
    assert np.std(np.degrees(tilts[:, 1])) == pytest.approx(1.0, rel=0.05)
