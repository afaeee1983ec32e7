"""Seed thesis 000, Phase I (retrograde deorbit from the ISS orbit): a one-day slice.

The full Phase I (25.21 days in the thesis, §5.2.1) runs in `cubesat-bench validate`
only; this test runs the first day of scenarios/seed000_phase1.toml, flown by the
flight software (energy controller, thruster against the velocity) and open loop on
the plant (bench.validation.measures.run_open_loop_burn, thruster held at T_max), and checks:

- the rocket equation and the mass flow of the thruster data (0.175 mN, Isp 500 s,
  g0 = 9.80665 m/s^2, seed 000 §5.2.1 and Eq. 33: "0.036 mg/s"): dV and propellant of
  the day, analytic;
- the energy budget of the day: dE = -(integral of (a_T + a_D) . v dt), with the
  thrust work from the booked dV and the drag work from the shipped seed-000 density
  table (evaluated independently on the logged states, C_d S = 0.022 m^2, relative
  wind v - w x r, seed 000 Eq. 3);
- the thesis's mean dV rate over Phase I, 96.25 m/s / 25.21 d = 3.818 m/s/day: the
  first day (heaviest vehicle) must lie within 3 % of it;
- the flight-software run against the open-loop one: far above the target energy the
  law saturates at T_max, so the two fly the same deorbit.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import REPO
from bench.validation.measures import run_open_loop_burn
from plant.environment import atmosphere

DAY_S = 86400.0
THRUST_N, ISP_S, G0 = 1.75e-4, 500.0, 9.80665
M0_KG = 3.828 + 0.17202
OMEGA_E = 7.292115e-5         # seed 000 App. B5.1


@pytest.fixture(scope="module")
def day_one(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed000_p1_day")
    scn = load_scenario(REPO / "scenarios" / "seed000_phase1.toml", [f"run.duration_s={DAY_S}"])
    summary = run_open_loop_burn(scn, out)
    return summary, pd.read_parquet(out / "truth.parquet")


def test_delta_v_and_propellant_of_the_first_day(day_one):
    """Rocket equation: dm = T t / (Isp g0) = 3.0836 g, dV = Isp g0 ln(m0 / m1) = 3.7814 m/s
    (the +-0.2 % thrust noise averages out over 86 400 draws)."""
    summary, _ = day_one
    m = summary["metrics"]
    dm = THRUST_N * DAY_S / (ISP_S * G0)
    assert m["propellant_used_kg"] == pytest.approx(dm, rel=1e-3)
    assert m["delta_v_mps"] == pytest.approx(ISP_S * G0 * math.log(M0_KG / (M0_KG - dm)), rel=1e-3)
    assert m["duration_days"] == pytest.approx(1.0, abs=1e-9)


def test_energy_budget_of_the_first_day(day_one):
    """dE over the day = -(thrust work + drag work) within 0.3 % (the drag share is
    about 1.5 %; thrust work from dV times the mean inertial speed)."""
    summary, truth = day_one
    t = truth["t_s"].to_numpy()
    r = truth[["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy()
    v = truth[["v_eci_mps_x", "v_eci_mps_y", "v_eci_mps_z"]].to_numpy()
    m = truth["mass_kg"].to_numpy()
    speed = np.linalg.norm(v, axis=1)
    v_rel = v - np.cross(np.array([0.0, 0.0, OMEGA_E]), r)
    h = np.linalg.norm(r, axis=1) - 6378.137e3
    rho = atmosphere.evaluate(atmosphere.seed000_table(), h, 0.0, 0.0, 2460755.0).rho_kgpm3
    drag_power = 0.5 * 0.022 * rho * np.linalg.norm(v_rel, axis=1) * np.einsum("ij,ij->i", v_rel, v) / m
    work_drag = float(np.sum(0.5 * (drag_power[1:] + drag_power[:-1]) * np.diff(t)))
    work_thrust = summary["metrics"]["delta_v_mps"] * float(np.mean(speed))
    d_e = float(truth["energy_m2ps2"].iloc[-1] - truth["energy_m2ps2"].iloc[0])
    assert 0.005 < work_drag / work_thrust < 0.05            # drag is a small share at 414 km
    assert d_e == pytest.approx(-(work_thrust + work_drag), rel=3e-3)


def test_first_day_rate_is_the_thesis_mean_rate(day_one):
    """Thesis-consistent: 96.25 m/s over 25.21 d is 3.818 m/s/day on average; the first
    day's rate is 1 % lower (the vehicle is heaviest); within 3 %."""
    summary, _ = day_one
    assert summary["metrics"]["delta_v_mps"] == pytest.approx(96.25 / 25.21, rel=0.03)


def test_flight_software_flies_the_open_loop_deorbit(day_one, tmp_path):
    """The bundled flight software (scenarios/seed000_phase1.toml, direct mode, express
    ticks) over the first day: its dV and propellant equal the open-loop plant's
    within 0.1 % (both at T_max with the same thrust-noise stream; the flight software
    quantises the command to the wire's 1 nN), and it never leaves T_max."""
    summary, _ = day_one
    scn = load_scenario(REPO / "scenarios" / "seed000_phase1.toml", ["output.fsw_rate_hz=0.1",
                                                                     "output.truth_rate_hz=0.1"])
    s = run_scenario(scn, RunOptions(out_dir=tmp_path, duration_s=DAY_S, quiet=True, report=False))
    assert s["end_reason"] == "completed" and s["express"] == "on"
    assert s["metrics"]["delta_v_mps"] == pytest.approx(summary["metrics"]["delta_v_mps"], rel=1e-3)
    assert s["metrics"]["propellant_used_kg"] == pytest.approx(summary["metrics"]["propellant_used_kg"], rel=1e-3)
    fsw = pd.read_parquet(tmp_path / "fsw.parquet")
    assert fsw["thrust_cmd_N"].iloc[1:].min() == pytest.approx(THRUST_N, rel=1e-6)
