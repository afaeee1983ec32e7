"""The run's stop conditions (bench.run.stops): the target-energy stop in the scenario's own
gravity model, and the stop list's order and phases.

Reference for the energy: the J2 potential in closed form, U = mu/r [1 - J2 (R/r)^2 P2(z/r)]
with P2(s) = (3 s^2 - 1)/2 (Vallado, Fundamentals of Astrodynamics, 4th ed., eq. 8-20,
the J2 term), mu and R of EGM96 (plant.constants), zonal terms about GCRF z (the scenario's
`pole_frame = "eci"`). Before this test the stop took the J2-J6 energy whatever the
scenario's gravity: on a J2-only scenario that is off by the J3-J6 terms (tens of m^2/s^2).
"""

import math

import numpy as np
import pytest

from bench.run.build import build_plant, build_sensors, fsw_config, spacecraft_of
from bench.run.stops import (NO_STOP, STOP_PROPELLANT, STOP_REENTRY, STOP_TARGET_ENERGY, PlantStops, Stop,
                             StopList, duration_stop, interrupt_stop)
from bench.scenario import REPO_ROOT, load_scenario
from plant.constants import GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M
from plant.environment.gravity import specific_energy_zonal

PHASE1 = REPO_ROOT / "scenarios" / "seed000_phase1.toml"
J2_ONLY = ["environment.zonal_degree=2"]


def _j2_energy(r, v) -> float:
    r = np.asarray(r, float)
    rn = float(np.linalg.norm(r))
    s = r[2] / rn
    u = GM_EARTH_M3PS2 / rn * (1.0 - J_ZONAL_EGM96[2] * (R_EQ_EGM96_M / rn) ** 2 * (3.0 * s * s - 1.0) / 2.0)
    return 0.5 * float(np.dot(v, v)) - u


@pytest.fixture(scope="module")
def j2_run():
    scn = load_scenario(PHASE1, J2_ONLY)
    spec = spacecraft_of(scn)
    plant = build_plant(scn, spec)
    cfg = fsw_config(scn, spec, build_sensors(scn, spec))
    return scn, plant, cfg


def test_target_energy_is_the_analytic_j2_energy_on_a_j2_only_scenario(j2_run):
    scn, plant, cfg = j2_run
    stops = PlantStops.of(plant, reentry_altitude_km=None, on_propellant=False,
                          target_r_eci_m=cfg.target_r_eci_m, target_v_eci_mps=cfg.target_v_eci_mps)
    e_ref = _j2_energy(cfg.target_r_eci_m, cfg.target_v_eci_mps)
    # round-off of a -3e7 m^2/s^2 sum: 1e-6 m^2/s^2 is 3e-14 of it
    assert stops.target_energy_m2ps2 == pytest.approx(e_ref, abs=1e-6)
    # the J2-J6 energy the stop used to take is tens of m^2/s^2 away: the test can fail
    e_j6 = specific_energy_zonal(np.asarray(cfg.target_r_eci_m), np.asarray(cfg.target_v_eci_mps))
    assert abs(e_j6 - e_ref) > 1.0


def test_target_energy_stop_fires_at_the_analytic_energy_of_the_truth(j2_run):
    scn, plant, cfg = j2_run
    r, v = plant.com_state()
    e_now = _j2_energy(r, v)
    below = PlantStops.of(plant, reentry_altitude_km=None, on_propellant=False,
                          target_r_eci_m=r, target_v_eci_mps=v * (1.0 - 1e-9))
    above = PlantStops.of(plant, reentry_altitude_km=None, on_propellant=False,
                          target_r_eci_m=r, target_v_eci_mps=v * (1.0 + 1e-9))
    # 1e-9 of v is ~6e-5 m^2/s^2 of energy either side of the truth's
    assert below.target_energy_m2ps2 < e_now < above.target_energy_m2ps2
    assert below.code(plant) == NO_STOP
    assert above.code(plant) == STOP_TARGET_ENERGY
    assert above.describe(STOP_TARGET_ENERGY, plant)[0] == "target_energy"


def test_reentry_and_propellant_stops(j2_run):
    scn, plant, cfg = j2_run
    alt_km = plant.altitude_m / 1e3
    assert PlantStops.of(plant, reentry_altitude_km=alt_km - 1.0, on_propellant=False).code(plant) == NO_STOP
    assert PlantStops.of(plant, reentry_altitude_km=alt_km + 1.0, on_propellant=False).code(plant) == STOP_REENTRY
    on = PlantStops.of(plant, reentry_altitude_km=None, on_propellant=True)
    assert on.code(plant) == NO_STOP          # the tank is full
    saved = plant.thrusters.propellant_kg.copy()
    try:
        plant.thrusters.propellant_kg[:] = 0.0
        assert on.code(plant) == STOP_PROPELLANT
        # re-entry is checked first: both firing, the run ends as a re-entry
        both = PlantStops.of(plant, reentry_altitude_km=alt_km + 1.0, on_propellant=True)
        assert both.code(plant) == STOP_REENTRY
    finally:
        plant.thrusters.propellant_kg[:] = saved


def test_stop_list_checks_by_phase_in_order(j2_run):
    plant = j2_run[1]
    signals: list = []
    stops = StopList([interrupt_stop(signals), Stop("first", "step", lambda t, p: "a" if t >= 5 else None),
                      Stop("second", "step", lambda t, p: "b"), duration_stop(10)])
    assert stops.check("start", 0, plant) is None
    assert stops.check("step", 4, plant) == ("second", "b")
    assert stops.check("step", 5, plant) == ("first", "a")
    assert StopList([duration_stop(10)]).check("step", 8, plant) is None
    assert StopList([duration_stop(10)]).check("step", 9, plant) == ("completed", "")
    signals.append("SIGTERM")
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
        stops.check("start", 1, plant)
    with pytest.raises(ValueError, match="phase 'later'"):
        StopList([Stop("x", "later", lambda t, p: None)])


def test_the_limits_are_nan_where_a_stop_is_off(j2_run):
    plant = j2_run[1]
    off = PlantStops.of(plant, reentry_altitude_km=None, on_propellant=False)
    assert all(math.isnan(x) for x in off.limits) and off.stops() == []
    assert off.target_energy_m2ps2 is None
