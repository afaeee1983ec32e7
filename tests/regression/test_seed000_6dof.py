"""Seed thesis 000 beyond the thesis: scenarios/seed000_phase2_6dof.toml, the Phase II
mission in the 6dof fidelity with the real attitude loop (velocity pointing by the
wheels, momentum dumping by the magnetorquers, thrust at the rear face, weathercock
tabs), on short slices of its one-day run.

References:
- the energy error's bound is the quasi-steady error of the thesis's proportional law
  (seed thesis 000, Eq. 10: T = C T_max (E_t - E)/|E_t|) where it is largest, at the
  perigee drag peak: thrust equal to drag needs |E - E_t| = |E_t| D_max / (C T_max),
  with D_max = rho V_rel^2 C_d S / 2 from the shipped table's perigee density
  (2.19e-10 kg/m^3 at 210.4 km, seed extract 000 §8), V_rel = v_p - w_E r_p cos i and
  C_d S = 0.022 m^2 (+2 % for the tabs at the relative-wind angle, scenario header):
  39 m^2/s^2; the bound allows 50 % more for the loop's lag behind the drag and the
  EKF's deterministic initial offset (seed extract 000 §9), which hold the thruster
  at T_min for the first ~6 minutes;
- the pointing limit is the flight software's own: it thrusts only within 10 deg of
  its target (firmware_sim.config.FswConfig.pointing_ok_rad);
- the wheels' limit is the flight software's momentum limit, 90 % of 650 rad/s;
- the attitude loop's cost (slow test) is against the orbit fidelity of the same file,
  the attitude held by an external unit (the validate case seed000_6dof_orbit_twin).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import REPO, SEED000_6DOF, SEED000_ORBIT_TWIN, attitude_loop_cost
from plant.environment.gravity import specific_energy_zonal

SCENARIO = REPO / SEED000_6DOF
POINTING_LIMIT_DEG = 10.0
WHEEL_LIMIT_RADPS = 0.9 * 650.0


def quasi_steady_energy_error_m2ps2(e_t: float) -> float:
    """|E - E_t| at which Eq. 10's thrust equals the perigee drag (module doc)."""
    mu, r_p = 3.986004415e14, 6378137.0 + 210.44e3
    a, e = 6603.1e3, 0.0022
    v_p = math.sqrt(mu * (1 + e) / (a * (1 - e)))
    v_rel = v_p - 7.292115e-5 * r_p * math.cos(math.radians(51.6274))
    d_max = 0.5 * 2.19e-10 * v_rel ** 2 * 0.022 * 1.02
    return abs(e_t) * d_max / (6.0e5 * 1.75e-4)


def _slice(tmp_path, name: str, duration_s: float, overrides=()):
    scn = load_scenario(SCENARIO, list(overrides))
    out = tmp_path / name
    summary = run_scenario(scn, RunOptions(out_dir=out, duration_s=duration_s, quiet=True, report=False))
    cfg = json.loads((out / "fsw_config.json").read_text())
    e_t = float(specific_energy_zonal(np.asarray(cfg["target_r_eci_m"]), np.asarray(cfg["target_v_eci_mps"])))
    return summary, pd.read_parquet(out / "truth.parquet"), pd.read_parquet(out / "fsw.parquet"), e_t


@pytest.fixture(scope="module")
def slice_40min(tmp_path_factory):
    return _slice(tmp_path_factory.mktemp("seed000_6dof"), "6dof", 2400.0)


def test_energy_error_within_the_quasi_steady_bound(slice_40min):
    """40 min from the B5.3 start in 6dof: E - E_t (truth, J2-J6) stays within 1.5x the
    quasi-steady error of Eq. 10 at the perigee drag peak, and the thruster, held at
    T_min while the EKF's energy is above the target, has caught up by the end."""
    summary, truth, _, e_t = slice_40min
    assert summary["end_reason"] == "completed"
    bound = 1.5 * quasi_steady_energy_error_m2ps2(e_t)
    assert 35.0 < bound / 1.5 < 45.0          # the number of the module doc
    de = truth["energy_m2ps2"].to_numpy() - e_t
    assert np.max(np.abs(de)) <= bound
    # the last 10 min: within the quasi-steady value itself, below the target (drag wins)
    late = de[truth["t_s"].to_numpy() >= 1800.0]
    assert np.all(late < 0.0) and np.max(np.abs(late)) <= bound / 1.5 * 1.1


def test_pointing_error_below_the_thrust_limit(slice_40min):
    """True attitude against the flight software's target at every logged tick: always
    inside the 10 deg thrusting limit, RMS below 1 deg; the thruster is on whenever the
    energy law asks (seed 000 holds T_min above the target), i.e. at every logged tick
    after the first flight-software cycle; the wheels far from their limit."""
    summary, truth, fsw, _ = slice_40min
    m = summary["metrics"]
    j = truth.merge(fsw, on="tick", suffixes=("", "_fsw"))
    j = j[j["t_s"] >= 1.0]
    q = j[["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    qt = j[["q_target_w", "q_target_x", "q_target_y", "q_target_z"]].to_numpy()
    err = np.degrees(2.0 * np.arccos(np.clip(np.abs(np.sum(q * qt, axis=1)), 0.0, 1.0)))
    assert np.max(err) < POINTING_LIMIT_DEG
    assert np.sqrt(np.mean(err ** 2)) < 1.0
    assert m["pointing_error_rms_deg"] < 1.0
    # T_min less its +-0.2 % uniform error (seed 000 Eq. 33)
    assert np.all(truth.loc[truth["t_s"] >= 1.0, "thrust_N_0"].to_numpy() >= 6.0e-5 * (1 - 0.0021))
    assert m["wheel_speed_max_radps"] < 0.1 * WHEEL_LIMIT_RADPS


@pytest.mark.slow
def test_attitude_loop_cost_two_hours(tmp_path):
    """Two hours in 6dof against the orbit fidelity of the same file: the attitude loop
    changes the energy error's mean and RMS by less than 2 m^2/s^2 and the propellant by
    less than 1 % (both hold the same Eq. 10 law on the same EKF; the loop costs only
    through its pointing error, cos(1 deg) = 0.99985, and the tabs' drag)."""
    s6, _, _, _ = _slice(tmp_path, "6dof", 7200.0)
    so, _, _, _ = _slice(tmp_path, "orbit", 7200.0, SEED000_ORBIT_TWIN)
    cost = attitude_loop_cost(s6["metrics"], so["metrics"])
    assert abs(cost["attitude_cost_energy_error_mean_m2ps2"]) < 2.0
    assert abs(cost["attitude_cost_energy_error_rms_m2ps2"]) < 2.0
    assert abs(cost["attitude_cost_propellant_used_kg"]) < 0.01 * so["metrics"]["propellant_used_kg"]
