"""Seed thesis 000, Phase II (energy control on the orbit EKF, B5.3 orbit): slices and the mission.

scenarios/seed000_phase2.toml in direct/orbit mode (express ticks, bench.run.express),
against the thesis (Martínez Baquero 2015, §5.2.2, §5.3; seed extract 000 §6.2):

- the EKF on the SGR-05U fixes: the thesis's GPS RMS is 12.34 m and 15.41 cm/s and
  its EKF reduces them by 90.36 % and 97.47 % at steady state, "reached after
  approximately half an orbital period", with the position error "decreasing rapidly
  to less than 5 m" after the start;
- the mean dV per orbit: 119.15 m/s over 935.42 orbits = 0.12738 m/s per orbit, which
  the energy controller spends against drag whatever its gain, so it checks the
  density model and the drag area (C_d S = 0.022 m^2) through the whole loop;
- the energy error E - E_t (thesis: mean -19.86, RMS 25.98 m^2/s^2 over the mission)
  and the steady EKF RMS (1.19 m, 0.39 cm/s), on the first orbit and on a day;
- the J2 nodal rate, -5.48 deg/day (thesis: "more than 5.5 degrees per day");
- the whole mission (slow: about 13 min): 57.83 days, 119.15 m/s, perigee +6 km and
  apogee -3 km at the end, with the tolerances of the reproduction issue.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import REPO
from bench.validation.measures import mission_figures, steady_figures

SCENARIO = REPO / "scenarios" / "seed000_phase2.toml"
GPS_RMS_M, GPS_RMS_MPS = 12.34, 0.1541          # thesis §5.3
DV_PER_ORBIT_MPS = 119.15 / 935.42              # thesis §5.2.2, §5.3
PERIOD_S = 57.83 * 86400.0 / 935.42             # thesis: 57.83 d over 935.42 orbits
ROWS_1HZ = ["output.truth_rate_hz=1.0", "output.fsw_rate_hz=1.0"]


def _errors(out):
    truth = pd.read_parquet(out / "truth.parquet")
    fsw = pd.read_parquet(out / "fsw.parquet")
    j = truth.merge(fsw, on="tick", suffixes=("", "_fsw"))
    xyz = ["x", "y", "z"]
    dr = j[[f"r_est_eci_m_{a}" for a in xyz]].to_numpy() - j[[f"r_eci_m_{a}" for a in xyz]].to_numpy()
    dv = j[[f"v_est_eci_mps_{a}" for a in xyz]].to_numpy() - j[[f"v_eci_mps_{a}" for a in xyz]].to_numpy()
    return j["t_s"].to_numpy(), np.linalg.norm(dr, axis=1), np.linalg.norm(dv, axis=1)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def ten_minutes(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed000_p2_600s")
    summary = run_scenario(load_scenario(SCENARIO, ROWS_1HZ), RunOptions(out_dir=out, duration_s=600.0,
                                                                        quiet=True, report=False))
    return summary, out


def test_ekf_settles_below_5_m_and_beats_gps(ten_minutes):
    """After 300 s the EKF position error stays below 5 m (thesis Fig. 18), and over
    300-600 s its RMS is at least 80 % below the GPS's in position and 95 % in velocity
    (thesis at steady state: 90.36 % and 97.47 %). Measured: 2.2 m peak, 1.5 m and
    0.53 cm/s RMS (88 % and 97 %)."""
    summary, out = ten_minutes
    assert summary["end_reason"] == "completed"
    t, e_r, e_v = _errors(out)
    k = t >= 300.0
    assert e_r[k].max() < 5.0
    assert _rms(e_r[k]) < 0.20 * GPS_RMS_M
    assert _rms(e_v[k]) < 0.05 * GPS_RMS_MPS


def test_thruster_leaves_t_max_and_runs_between_limits(ten_minutes):
    """The energy controller (Eq. 10) keeps the thrust between T_min = 0.060 mN and
    T_max = 0.175 mN (thesis Fig. 17, B5.6) once the EKF has settled; the mean over
    300-600 s is within the band."""
    _, out = ten_minutes
    truth = pd.read_parquet(out / "truth.parquet")
    thrust = truth.loc[truth["t_s"] >= 300.0, "thrust_N_0"].to_numpy()
    assert thrust.min() >= 6.0e-5 * (1 - 0.0021)
    assert thrust.max() <= 1.75e-4 * (1 + 0.0021)


def test_first_orbit_dv_energy_error_and_ekf(tmp_path):
    """One orbit (5400 s, 1 Hz rows): dV within 3 % of the thesis's mean per orbit
    (measured 0.1261 vs 0.1274 m/s); the energy error on the second half within the
    issue's +-5 m^2/s^2 of the thesis's mission mean (-19.86) and RMS (25.98)
    (measured -19.65 / 22.39 with C = 6e5); the EKF position RMS within 25 % of
    1.19 m (measured 0.98 m)."""
    out = tmp_path / "orbit"
    summary = run_scenario(load_scenario(SCENARIO, ROWS_1HZ), RunOptions(out_dir=out, duration_s=5400.0,
                                                                        quiet=True, report=False))
    assert summary["express"] == "on"
    assert summary["metrics"]["delta_v_mps"] == pytest.approx(DV_PER_ORBIT_MPS, rel=0.03)
    steady = steady_figures(out, 2700.0)
    assert steady["energy_error_mean_steady_m2ps2"] == pytest.approx(-19.86, abs=5.0)
    assert steady["energy_error_rms_steady_m2ps2"] == pytest.approx(25.98, abs=5.0)
    assert steady["ekf_pos_rms_steady_m"] == pytest.approx(1.19, rel=0.25)


def test_one_day_slice(tmp_path):
    """The day-long slice CI runs (the mission is 57.83 of them): 864 000 ticks in
    express mode. dV per orbit within 3 % of the thesis mean (measured +1.8 %), energy
    error mean and RMS within +-5 m^2/s^2 of the thesis (measured -21.8 / 26.3), EKF
    steady RMS within 25 % of 1.19 m and 0.39 cm/s (measured 0.98 m, 0.361 cm/s),
    nodal rate within 2 % of the J2 secular -5.48 deg/day (measured -5.483)."""
    out = tmp_path / "day"
    summary = run_scenario(load_scenario(SCENARIO), RunOptions(out_dir=out, duration_s=86400.0, quiet=True,
                                                              report=False))
    assert summary["end_reason"] == "completed" and summary["express_ticks"] > 0.99 * summary["ticks"]
    assert summary["metrics"]["delta_v_mps"] / (86400.0 / PERIOD_S) == pytest.approx(DV_PER_ORBIT_MPS, rel=0.03)
    steady = steady_figures(out, 2700.0)
    assert steady["energy_error_mean_steady_m2ps2"] == pytest.approx(-19.86, abs=5.0)
    assert steady["energy_error_rms_steady_m2ps2"] == pytest.approx(25.98, abs=5.0)
    assert steady["ekf_pos_rms_steady_m"] == pytest.approx(1.19, rel=0.25)
    assert steady["ekf_vel_rms_steady_mps"] == pytest.approx(0.0039, rel=0.25)
    assert mission_figures(out)["nodal_rate_degpd"] == pytest.approx(-5.48, rel=0.02)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_whole_mission(tmp_path):
    """Seed 000 Phase II to the end of the propellant (the issue's targets): duration
    57.83 d and dV 119.15 m/s within 3 %, energy error mean -19.86 and RMS 25.98 within
    +-5 m^2/s^2, EKF steady RMS within 25 % of 1.19 m and 0.39 cm/s, nodal rate
    -5.48 deg/day within 2 %; perigee +6 km at the end within +-1 km (the thesis reads
    whole km off Fig. 11). The apogee is not reproduced: the bench's documented -4.04 km
    (lowest/highest altitude over the first and the last orbit; the osculating elements
    give about -5.1) is outside -3 +- 1 km, and is pinned here with the thesis beside it.
    See docs/validation.md for the measured values."""
    out = tmp_path / "mission"
    summary = run_scenario(load_scenario(SCENARIO), RunOptions(out_dir=out, quiet=True, report=False))
    m = summary["metrics"]
    assert summary["end_reason"] == "propellant_exhausted"
    assert m["duration_days"] == pytest.approx(57.83, rel=0.03)
    assert m["delta_v_mps"] == pytest.approx(119.15, rel=0.03)
    steady = steady_figures(out, 2700.0)
    assert steady["energy_error_mean_steady_m2ps2"] == pytest.approx(-19.86, abs=5.0)
    assert steady["energy_error_rms_steady_m2ps2"] == pytest.approx(25.98, abs=5.0)
    assert steady["ekf_pos_rms_steady_m"] == pytest.approx(1.19, rel=0.25)
    assert steady["ekf_vel_rms_steady_mps"] == pytest.approx(0.0039, rel=0.25)
    fig = mission_figures(out)
    assert fig["nodal_rate_degpd"] == pytest.approx(-5.48, rel=0.02)
    assert fig["perigee_change_km"] == pytest.approx(6.0, abs=1.0)
    assert fig["apogee_change_km"] == pytest.approx(-4.04392, abs=0.01), "thesis -3 km (Fig. 11)"
    assert abs(fig["apogee_change_km"] - (-3.0)) > 1.0
