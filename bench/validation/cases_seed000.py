"""Seed thesis 000's validation cases (the deorbit and orbit-keeping mission): Phase I
flown by the flight software and open loop, Phase II's first orbit, its gain
sensitivity and the whole mission; beyond the thesis, the 6dof day against its
orbit-fidelity twin, and the orbit EKF against the UKF.
"""

from __future__ import annotations

import math

from bench.validation.rows import (BEYOND_KIND, CALIBRATED, CROSS_CHECK, ORBIT_TWIN, SENSITIVITY, Case, Figure,
                                   beyond)

# (the rows they touch are "calibrated", and not counted in the headline)
CAL_DENSITY = ("the seed-000 density table (plant/environment/data/atm_seed000_table.csv), fitted to the "
               "thesis's T-axis drag range (2.19e-10 kg/m³ at 210.4 km, 9.33e-11 at 239.5 km); the flight "
               "software's exponential model shares those two points and C_d S")
CAL_GAIN = ("the energy gain C = 6e5 on ΔE/|E_t| (printed C = 40 cannot hold the orbit), fitted on the first "
            "orbit to the thesis's energy-error mean −19.86 m²/s²")
CAL_EKF_Q = ("the EKF's process noise √q = 2.5e-4 m s^-1.5, fitted to the thesis's steady EKF errors "
             "(seed extract 000 §9); the onboard model shares the truth's J2–J6, density points and C_d S")
P3_TOL = "±3 %: the reproduction issue's band (the thesis prints 4 significant digits); not derived"
E_TOL = ("±5 m²/s²: the reproduction issue's band; the thesis reads its mean and RMS off one mission (Fig. 16); "
         "not derived")
EKF_TOL = "±25 %: the reproduction issue's band for an RMS over one noisy run; not derived"
# the apogee-perigee band of Fig. 11 is read to whole kilometres
KM_TOL = "±1 km: the thesis gives whole kilometres read off Fig. 11 (±0.5 km), doubled for the reading"
PHASE1_XCHECK = ("the same deorbit physics as the open-loop rows (the law sits at T_max until the last tens of "
                 "m²/s²), so not a separate result; here the end is the flight software's own declaration, from "
                 "its EKF's energy, not the truth's")
# the flight software's declared end against the truth: the EKF's 1σ of its energy is what
# the declaration can know, so a consistent estimate puts the truth within 3σ of the target
PHASE1_END_TOL = ("≤ 3σ: the EKF's own 1σ of its energy at the declared end (its covariance through ∂E/∂x); "
                  "a consistent estimate leaves the truth within 3σ 99.7 % of the time")
# the declared end falls on a 10 s check (fsw.end_check_period_s): logged at 0.1 Hz, its row is in both logs
PHASE1_LOG = ("output.truth_rate_hz=0.1", "output.fsw_rate_hz=0.1")
SEED000_ORBIT1 = ("run.duration_s=5400.0", "output.truth_rate_hz=1.0", "output.fsw_rate_hz=1.0")

SEED000_CASES: tuple[Case, ...] = (
    Case("seed000_phase1", "000", "scenarios/seed000_phase1.toml", (
        Figure("Phase I duration (§5.2.1), flown by the flight software", "duration_days", 25.21, tol_rel=0.03,
               unit="d", kind=CROSS_CHECK, tol_reason=P3_TOL + "; " + PHASE1_XCHECK),
        Figure("Phase I ΔV (§5.2.1), flown by the flight software", "delta_v_mps", 96.25, tol_rel=0.03,
               unit="m/s", kind=CROSS_CHECK, tol_reason=P3_TOL),
        Figure("Phase I propellant (§5.2.1), flown by the flight software", "propellant_used_kg", 0.07780,
               tol_rel=0.03, scale=1e3, unit="g", kind=CROSS_CHECK, tol_reason=P3_TOL),
        Figure("Phase I end declared by the flight software (its EKF's energy down to the target's): the truth's "
               "E − E_t then, in units of the EKF's energy 1σ", "end_energy_error_truth_sigmas", 3.0, bound=True,
               kind=BEYOND_KIND, tol_reason=PHASE1_END_TOL),
        beyond("same: the truth's E − E_t at the declared end", "end_energy_error_truth_m2ps2", unit="m²/s²"),
        beyond("same: the flight software's estimate E − E_t at the declared end", "end_energy_error_est_m2ps2",
               unit="m²/s²"),
        beyond("same: the EKF's 1σ of its energy at the declared end", "end_energy_sigma_m2ps2", unit="m²/s²"),
    ), overrides=PHASE1_LOG, slice_s=86400.0),
    Case("seed000_phase1_open_loop", "000", "scenarios/seed000_phase1.toml", (
        Figure("Phase I duration (§5.2.1), open loop on the plant", "duration_days", 25.21, tol_rel=0.03, unit="d",
               kind=CALIBRATED, calibration=CAL_DENSITY, tol_reason=P3_TOL),
        Figure("Phase I ΔV (§5.2.1), open loop on the plant", "delta_v_mps", 96.25, tol_rel=0.03, unit="m/s",
               kind=CALIBRATED, calibration=CAL_DENSITY, tol_reason=P3_TOL),
        Figure("Phase I propellant (§5.2.1), open loop on the plant", "propellant_used_kg", 0.07780, tol_rel=0.03,
               scale=1e3, unit="g", kind=CALIBRATED, calibration=CAL_DENSITY, tol_reason=P3_TOL),
    ), driver="open_loop_burn", slice_s=86400.0),
    Case("seed000_phase2_orbit1", "000", "scenarios/seed000_phase2.toml", (
        Figure("Phase II ΔV, first orbit (thesis: mission mean 119.15 m/s / 935.42 orbits)", "delta_v_mps",
               119.15 / 935.42, tol_rel=0.03, unit="m/s", kind=CALIBRATED, calibration=CAL_DENSITY,
               tol_reason=P3_TOL),
        Figure("Phase II energy error E − E_t mean, 2nd half of orbit 1 (thesis: whole mission)",
               "energy_error_mean_steady_m2ps2", -19.86, tol_abs=5.0, unit="m²/s²", kind=CALIBRATED,
               calibration=CAL_GAIN, tol_reason=E_TOL),
        Figure("Phase II energy error RMS, 2nd half of orbit 1 (thesis: whole mission)",
               "energy_error_rms_steady_m2ps2", 25.98, tol_abs=5.0, unit="m²/s²", kind=CALIBRATED,
               calibration=CAL_GAIN, tol_reason=E_TOL),
        Figure("Phase II EKF position error RMS, 2nd half of orbit 1 (thesis: steady state)",
               "ekf_pos_rms_steady_m", 1.19, tol_rel=0.25, unit="m", kind=CALIBRATED, calibration=CAL_EKF_Q,
               tol_reason=EKF_TOL),
        Figure("Phase II EKF velocity error RMS, 2nd half of orbit 1 (thesis: steady state)",
               "ekf_vel_rms_steady_mps", 0.0039, tol_rel=0.25, scale=100.0, unit="cm/s", kind=CALIBRATED,
               calibration=CAL_EKF_Q, tol_reason=EKF_TOL),
    ), overrides=SEED000_ORBIT1, steady_from_s=2700.0),
    *(Case(f"seed000_phase2_orbit1_c{c:.1e}".replace("+0", "").replace(".0e", "e"), "000",
           "scenarios/seed000_phase2.toml", (
        Figure(f"Sensitivity of the calibrated gain: C = {c:.2g} instead of 6e5, energy error mean, 2nd half of "
               "orbit 1", "energy_error_mean_steady_m2ps2", math.nan, unit="m²/s²", kind=SENSITIVITY),
        Figure("same: energy error RMS", "energy_error_rms_steady_m2ps2", math.nan, unit="m²/s²",
               kind=SENSITIVITY),
    ), overrides=(*SEED000_ORBIT1, f"fsw.gains.energy.c={c:.2e}"), steady_from_s=2700.0) for c in (8.0e5, 5.2e5)),
    Case("seed000_phase2", "000", "scenarios/seed000_phase2.toml", (
        Figure("Phase II duration, until the propellant is gone (§5.2.2)", "duration_days", 57.83, tol_rel=0.03,
               unit="d", kind=CALIBRATED, calibration=CAL_DENSITY, tol_reason=P3_TOL),
        Figure("Phase II ΔV (§5.2.2)", "delta_v_mps", 119.15, tol_rel=0.03, unit="m/s", kind=CALIBRATED,
               calibration=CAL_DENSITY, tol_reason=P3_TOL),
        Figure("Phase II energy error E − E_t of the actual state, mean (§5.3, Fig. 16)",
               "energy_error_mean_steady_m2ps2", -19.86, tol_abs=5.0, unit="m²/s²", kind=CALIBRATED,
               calibration=CAL_GAIN, tol_reason=E_TOL),
        Figure("Phase II energy error E − E_t of the actual state, RMS (§5.3)",
               "energy_error_rms_steady_m2ps2", 25.98, tol_abs=5.0, unit="m²/s²", kind=CALIBRATED,
               calibration=CAL_GAIN, tol_reason=E_TOL),
        Figure("Phase II EKF position error RMS, steady state (§5.3)", "ekf_pos_rms_steady_m", 1.19, tol_rel=0.25,
               unit="m", kind=CALIBRATED, calibration=CAL_EKF_Q, tol_reason=EKF_TOL),
        Figure("Phase II EKF velocity error RMS, steady state (§5.3)", "ekf_vel_rms_steady_mps", 0.0039,
               tol_rel=0.25, scale=100.0, unit="cm/s", kind=CALIBRATED, calibration=CAL_EKF_Q,
               tol_reason=EKF_TOL),
        Figure("Phase II nodal rate (§5.2.2: \"more than 5.5 °/day\"; J2 secular −5.48)", "nodal_rate_degpd",
               -5.48, tol_rel=0.02, unit="°/day",
               tol_reason="±2 %: the thesis's \"more than 5.5\" against the J2 secular −5.48 °/day differ by 0.4 %; "
                          "the band is the issue's, not derived"),
        Figure("Phase II perigee change at the end (§5.2.2), lowest altitude over the first and the last orbit",
               "perigee_change_km", 6.0, tol_abs=1.0, unit="km", tol_reason=KM_TOL),
        Figure("Phase II apogee change at the end (§5.2.2), highest altitude over the first and the last orbit",
               "apogee_change_km", -3.0, tol_abs=1.0, unit="km", tol_reason=KM_TOL),
        Figure("Phase II perigee change, osculating a(1 − e) − R_E averaged over the first and the last orbit",
               "perigee_change_elements_km", 6.0, tol_abs=1.0, unit="km", tol_reason=KM_TOL),
        Figure("Phase II apogee change, osculating a(1 + e) − R_E averaged over the first and the last orbit",
               "apogee_change_elements_km", -3.0, tol_abs=1.0, unit="km", tol_reason=KM_TOL),
    ), steady_from_s=2700.0, mission=True, slice_s=5400.0),
)


SEED000_6DOF = "scenarios/seed000_phase2_6dof.toml"
# seed 000: with the flight software's roll, and the attitude held by an external unit
# (no attitude sensors, fsw.adcs = "external", as seed000_phase2.toml): the GPS, its
# noise stream, the EKF and the energy law are those of the 6dof run, and the run takes
# the compiled express ticks (bench.run.express)
SEED000_ORBIT_TWIN = ORBIT_TWIN + ("attitude.pointing_error_rsw_deg=[0.0, 90.0, 0.0]", "fsw.adcs=external",
                                   "sensors.mag.enabled=false", "sensors.css.enabled=false",
                                   "sensors.imu.enabled=false", "sensors.tach.enabled=false")


# what the attitude loop costs: 6dof minus the orbit-fidelity twin, per figure
ATTITUDE_COST = ("energy_error_mean_m2ps2", "energy_error_rms_m2ps2", "propellant_used_kg", "delta_v_mps")


def attitude_loop_cost(m_6dof: dict, m_orbit: dict, prefix: str = "attitude_cost_") -> dict:
    """`<prefix><figure>` = the 6dof run's figure minus its orbit-fidelity twin's (or,
    with another prefix, minus any other run's)."""
    return {f"{prefix}{k}": float(m_6dof[k]) - float(m_orbit[k]) for k in ATTITUDE_COST
            if k in m_6dof and k in m_orbit}


def add_attitude_cost(by_name: dict) -> None:
    """The seed 000 6dof day against its orbit twin (the attitude loop) and against the
    thesis's model, scenarios/seed000_phase2.toml (the loop and the weathercock tabs)."""
    a = by_name.get("seed000_6dof_day")
    for other, prefix in (("seed000_6dof_orbit_twin", "attitude_cost_"),
                          ("seed000_6dof_phase2_day", "cost_vs_phase2_")):
        b = by_name.get(other)
        if a is not None and b is not None and not a.error and not b.error:
            a.metrics.update(attitude_loop_cost(a.metrics, b.metrics, prefix))


_S000 = "Seed 000 Phase II, one day"
SEED000_BEYOND: tuple[Case, ...] = (
    Case("seed000_6dof_phase2_day", "000", "scenarios/seed000_phase2.toml", (
        beyond(f"{_S000}, the thesis's model (scenarios/seed000_phase2.toml: attitude held, no tabs): "
               "energy error E − E_t mean", "energy_error_mean_m2ps2", unit="m²/s²"),
        beyond("same: energy error RMS", "energy_error_rms_m2ps2", unit="m²/s²"),
        beyond("same: propellant used", "propellant_used_kg", scale=1e3, unit="g"),
        beyond("same: ΔV", "delta_v_mps", unit="m/s"),
    ), overrides=("run.duration_s=86400.0",), slice_s=5400.0),
    Case("seed000_6dof_orbit_twin", "000", SEED000_6DOF, (
        beyond(f"{_S000}, same file on the orbit fidelity (attitude held by an external unit): energy error "
               "E − E_t mean", "energy_error_mean_m2ps2", unit="m²/s²"),
        beyond("same: energy error RMS", "energy_error_rms_m2ps2", unit="m²/s²"),
        beyond("same: propellant used", "propellant_used_kg", scale=1e3, unit="g"),
        beyond("same: ΔV", "delta_v_mps", unit="m/s"),
    ), overrides=SEED000_ORBIT_TWIN, slice_s=5400.0),
    Case("seed000_6dof_day", "000", SEED000_6DOF, (
        beyond(f"{_S000} in 6dof (wheels, magnetorquers, weathercock tabs): energy error E − E_t mean",
               "energy_error_mean_m2ps2", unit="m²/s²"),
        beyond("same: energy error RMS", "energy_error_rms_m2ps2", unit="m²/s²"),
        beyond("same: propellant used", "propellant_used_kg", scale=1e3, unit="g"),
        beyond("same: ΔV", "delta_v_mps", unit="m/s"),
        beyond("same: pointing error (true attitude − flight-software target) RMS", "pointing_error_rms_deg",
               unit="°"),
        beyond("same: pointing error, 99th percentile", "pointing_error_p99_deg", unit="°"),
        beyond("same: pointing error, largest", "pointing_error_max_deg", unit="°"),
        beyond("same: thruster on (within 10° of the target), fraction of the day", "thrust_on_fraction"),
        beyond("same: largest wheel speed", "wheel_speed_max_radps", unit="rad/s"),
        beyond("what the attitude loop costs: energy error mean, 6dof − orbit", "attitude_cost_energy_error_mean_m2ps2",
               unit="m²/s²"),
        beyond("what the attitude loop costs: energy error RMS, 6dof − orbit", "attitude_cost_energy_error_rms_m2ps2",
               unit="m²/s²"),
        beyond("what the attitude loop costs: propellant, 6dof − orbit", "attitude_cost_propellant_used_kg",
               scale=1e6, unit="mg"),
        beyond("what the attitude loop costs: ΔV, 6dof − orbit", "attitude_cost_delta_v_mps", scale=1e3,
               unit="mm/s"),
        beyond("loop and tabs against the thesis's model: energy error mean, 6dof − phase2",
               "cost_vs_phase2_energy_error_mean_m2ps2", unit="m²/s²"),
        beyond("loop and tabs against the thesis's model: energy error RMS, 6dof − phase2",
               "cost_vs_phase2_energy_error_rms_m2ps2", unit="m²/s²"),
        beyond("loop and tabs against the thesis's model: propellant, 6dof − phase2",
               "cost_vs_phase2_propellant_used_kg", scale=1e3, unit="g"),
        beyond("loop and tabs against the thesis's model: ΔV, 6dof − phase2", "cost_vs_phase2_delta_v_mps",
               unit="m/s"),
    ), slice_s=600.0),
)

# the orbit EKF against the UKF (firmware_sim.orbit.ukf) on the same fixes of one
# open-loop Phase II orbit (no thrust: the filters see only gravity, drag and the GPS)
SEED000_FILTERS: tuple[Case, ...] = (
    Case("seed000_orbit_filters", "000", "scenarios/seed000_phase2.toml", (
        beyond("Orbit filters on one open-loop orbit of the Phase II start, SGR-05U fixes at 1 Hz, 2nd half: EKF "
               "position error RMS", "ekf_pos_rms_m", unit="m"),
        beyond("same: UKF (filterpy, Merwe sigma points, the EKF's model and noise) position error RMS",
               "ukf_pos_rms_m", unit="m"),
        beyond("same: UKF − EKF position error RMS", "ukf_minus_ekf_pos_rms_m", scale=1e3, unit="mm"),
        beyond("same: EKF velocity error RMS", "ekf_vel_rms_mps", scale=100.0, unit="cm/s"),
        beyond("same: UKF velocity error RMS", "ukf_vel_rms_mps", scale=100.0, unit="cm/s"),
        beyond("same: EKF mean NEES (6 for a consistent filter)", "ekf_nees_mean"),
        beyond("same: UKF mean NEES", "ukf_nees_mean"),
        beyond("same: EKF mean NIS (6 for a consistent filter)", "ekf_nis_mean"),
        beyond("same: UKF mean NIS", "ukf_nis_mean"),
    ), overrides=("run.duration_s=5400.0", "run.tick_hz=1.0"), driver="orbit_filters"),
)
