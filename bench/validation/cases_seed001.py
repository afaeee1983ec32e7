"""Seed thesis 001's validation cases (Watson 2019: thrust determination): the RAAN
burns (chemical and electric, ideal and noisy attitude knowledge, u = 90° and 180°),
the spin-up tables 6.1/6.2, and the beyond-the-thesis flight-like sensor cases.
"""

from __future__ import annotations

import math

from bench.validation.rows import BEYOND_KIND, BOUND_TOL, SENSITIVITY, Case, Figure

# Seed thesis 001 (Watson 2019). Tables 6.1 / 6.2: spin-up thrust error (%) by thruster offset (m).
_T61 = {0.00: -0.568652, 0.01: -0.164162, 0.02: -0.093138, 0.03: -0.043176, 0.04: -0.037717, 0.05: -0.027525,
        0.06: -0.020874, 0.07: -0.022429, 0.08: -0.013066, 0.09: -0.018514, 0.10: -0.009012}
_T62 = {0.00: -0.1821846, 0.01: -0.0878631, 0.02: -0.0276766, 0.03: -0.0281053, 0.04: -0.0118143,
        0.05: -0.0111088, 0.06: -0.0096565, 0.07: -0.0052913, 0.08: -0.0098424, 0.09: -0.0039118,
        0.10: -0.0092389}
# a thesis bound is its own tolerance
# Eq. 3.4 divides by cos θ_i − cos θ_f, which is zero at the end of a burn centred on the node
U180_UNDEFINED = ("undefined: Eq. 3.4's denominator cos θ_i − cos θ_f goes to zero at the end of a burn centred "
                  "on θ = 180° (seed extract 001 §8 item 14), so the estimate over the whole burn has no value")
# Tables 6.1/6.2 print errors of 0.004–0.57 %: an absolute band would pass a perfect 0 %
# estimate, so the band is relative. Half the value: the tables' own neighbouring rows
# differ by that much where a smooth trend would not (Table 6.1: −0.0131 % at 0.08 m,
# −0.0185 % at 0.09 m; Table 6.2: −0.0053 % at 0.07 m, −0.0098 % at 0.08 m), so the
# tables do not resolve an error more finely than that.
SPINUP_TOL_REL = 0.5
SPINUP_TOL = ("±50 % of the value: the tables' own neighbouring rows scatter by that much (Table 6.1 "
              "−0.0131 / −0.0185 % at 0.08 / 0.09 m), so they resolve the error no finer")
SEED001_CHEM = "scenarios/seed001_raan_chemical.toml"
SEED001_ELEC = "scenarios/seed001_raan_electric.toml"
SEED001_SPIN = "scenarios/seed001_spinup.toml"
# the thesis's attitude-knowledge cases on the bench: noise-free magnetometer and Sun
# sensors (the scenarios' default; the thesis's true attitude and noise-free QUEST,
# which it found "nearly identical") or its noisy QUEST (σ_mag 1667 nT, σ_sun 1°)
SEED001_KNOWLEDGE = {"ideal": (), "noisy": ("sensors.mag.params=seed001_noisy", "sensors.css.params=seed001")}
SEED001_ELEC_SPINUP = ("fsw.burns.0.thrust_N=0.00025", "fsw.burns.0.duration_s=1500", "run.duration_s=1720",
                       "output.truth_rate_hz=1", "output.fsw_rate_hz=1")
# beyond the thesis: a flight-like GPS and IMU (their data-sheet noise is the error budget)
SEED001_REAL_SENSORS = ("sensors.gps.params=dual_freq_class", "sensors.imu.params=adis16505_class",
                        "fsw.gains.ekf.burn_q_frac=0.05")   # the EKF tuned for that GPS (its default)
SEED001_ALONG = ("attitude.pointing_error_rsw_deg=[-90.0, 0.0, 0.0]", "fsw.burns.0.direction=along",
                 "fsw.burns.0.kind=along_track")


def alpha_override(alpha_deg: float) -> str:
    """Seed thesis 001's pointing error α: the thrust tilted by α from h toward the
    along-track axis, unknown to the flight software (see the seed001 scenarios)."""
    return f"actuators.thruster.misalignment_deg={float(alpha_deg):g}"


def seed001_cases() -> list[Case]:
    cases = []
    know_label = {"ideal": "true attitude / noise-free QUEST", "noisy": "noisy QUEST"}
    for know, k_over in SEED001_KNOWLEDGE.items():
        bound = 0.14 if know == "ideal" else 3.0
        where = "§6.1.1.1: within 0.14 %" if know == "ideal" else "§6.1.3: within ±3 %"
        for a in (0, 5, 10, 15):
            cases.append(Case(f"seed001_chem_u90_a{a:02d}_{know}", "001", SEED001_CHEM, (
                Figure(f"RAAN burn, chemical 0.25 N × 5 s, u = 90°, α = {a}°, {know_label[know]}: final thrust "
                       f"error ({where})", "thrust_error_final_pct", bound, bound=True, unit="%",
                       tol_reason=BOUND_TOL),
                Figure("same, largest error during the estimate", "thrust_error_peak_pct", bound, bound=True,
                       unit="%", tol_reason=BOUND_TOL),
            ), overrides=(alpha_override(a), *k_over)))
        for a in (0, 5, 10, 15):
            peak = {0: 55.66, 15: 57.62}.get(a)
            figs = [Figure(f"RAAN burn, electric 0.25 mN × 1500 s, u = 90°, α = {a}°, {know_label[know]}: peak "
                           f"error (§6.1.1.2: 55.66 % at α = 0°, 57.62 % at α = 15°)" if peak else
                           f"RAAN burn, electric, u = 90°, α = {a}°, {know_label[know]}: peak error (§6.1.1.2: "
                           "within 3 % of the α = 0° peak across α)", "thrust_error_peak_pct",
                           peak or 55.66, tol_abs=2.0 if peak else 3.0, unit="%",
                           tol_reason="±2 points at α = 0 and 15° (the thesis prints them to 0.01; its burn "
                                      "starts 2.5° off the node-centred burn the bench flies, whose effect on the "
                                      "peak was not measured: a chosen tolerance, 3.6 % of the value)" if peak else
                                      "±3 points: the thesis's own statement (within 3 % of the α = 0° peak "
                                      "across α)"),
                    Figure("same, time of the peak after thrust-on (§6.1.1.2: 705 s; the peak is flat, "
                           "within 0.1 percentage points over 700-760 s)", "thrust_error_peak_time_s",
                           705.0, tol_abs=50.0, unit="s",
                           tol_reason="±50 s: the thesis's peak is flat within 0.1 point over 700–760 s, so "
                                      "its time is defined only to that window")]
            if know == "noisy" and a in (0, 15):
                figs += [Figure(f"same, largest step between 1 s estimates in the first 500 s (§6.1.3: within "
                                f"{6 if a == 0 else 10} %)", "thrust_error_step_max_early_pct",
                                6.0 if a == 0 else 10.0, bound=True, unit="%", tol_reason=BOUND_TOL),
                         Figure("same, in the last 500 s (§6.1.3: less than 2 %)", "thrust_error_step_max_late_pct",
                                2.0, bound=True, unit="%", tol_reason=BOUND_TOL)]
            cases.append(Case(f"seed001_elec_u90_a{a:02d}_{know}", "001", SEED001_ELEC, tuple(figs),
                              overrides=(alpha_override(a), *k_over), slice_s=600.0))
        for a in (0, 15):
            cases.append(Case(f"seed001_elec_u180_a{a:02d}_{know}", "001", SEED001_ELEC, (
                Figure(f"RAAN burn, electric, centred on u = 180°, α = {a}°, {know_label[know]}: largest error "
                       "during the burn (Figs. 6.9-6.10: ±25 %)", "thrust_error_peak_pct", 25.0, bound=True,
                       unit="%", undefined=U180_UNDEFINED),
                Figure("same, over the first half of the burn", "thrust_error_absmax_first_half_pct", 25.0,
                       bound=True, unit="%", tol_reason=BOUND_TOL),
            ), overrides=(alpha_override(a), "fsw.burns.0.true_latitude_deg=180", "run.duration_s=3700", *k_over),
                slice_s=600.0))
    for mode, table, extra in (("chem", _T61, ()), ("elec", _T62, SEED001_ELEC_SPINUP)):
        name = {"chem": "Table 6.1, chemical 0.25 N × 5 s", "elec": "Table 6.2, electric 0.25 mN × 1500 s"}[mode]
        for off, pct in table.items():
            cases.append(Case(f"seed001_spinup_{mode}_o{round(off * 100):02d}", "001", SEED001_SPIN, (
                Figure(f"Spin-up, {name}, thruster offset {off:.2f} m: thrust error", "thrust_error_final_pct",
                       pct, tol_rel=SPINUP_TOL_REL, unit="%", tol_reason=SPINUP_TOL),
            ), overrides=(f"actuators.thruster.position_m=[-0.1, 0.0, {off:.2f}]", *extra),
                slice_s=300.0 if mode == "elec" else None))
    # the extract's reading of the lever (§5.4, ambiguous): the thruster on the far side of
    # the centre of mass, ℓ = 36.6 mm, for the electric 0.02 m row
    cases.append(Case("seed001_spinup_elec_om02", "001", SEED001_SPIN, (
        Figure("Sensitivity of the lever's reading: Table 6.2's electric spin-up with the thruster at z = −0.02 m "
               "(ℓ = 36.6 mm, the extract's alternative reading of the 0.02 m row, −0.0277 %): thrust error",
               "thrust_error_final_pct", math.nan, unit="%", kind=SENSITIVITY),
    ), overrides=("actuators.thruster.position_m=[-0.1, 0.0, -0.02]", *SEED001_ELEC_SPINUP), slice_s=300.0))
    # beyond the thesis: the same thrust from the accelerometer and from an along-track
    # burn, against the bounds the thesis quotes from SERT II (§2: thrust within 1 % by
    # accelerometer, within 5 % from the orbit change), each with its 1σ budget
    for mode, scn in (("chem", SEED001_CHEM), ("elec", SEED001_ELEC)):
        for burn, b_over in (("raan", ()), ("along", SEED001_ALONG)):
            orbit_est = "raan_coast" if burn == "raan" else "along"
            how = ("RAAN change, coast-referenced (firmware_sim.thrust.gve)" if burn == "raan"
                   else "energy change of an along-track burn")
            figs = [Figure(f"Beyond the thesis, {mode} {burn} burn, flight-like GPS and IMU: thrust from the {how} "
                           "(SERT II: within 5 %)", f"thrust_error_final_{orbit_est}_pct", 5.0, bound=True, unit="%",
                           kind=BEYOND_KIND, tol_reason=BOUND_TOL),
                    Figure("same, its 1σ budget (GPS noise through the EKF)", f"thrust_sigma_final_{orbit_est}_pct",
                           5.0, bound=True, unit="%", kind=BEYOND_KIND, tol_reason=BOUND_TOL),
                    Figure("same burn, thrust from the accelerometer (SERT II: within 1 %)",
                           "thrust_error_final_accel_pct", 1.0, bound=True, unit="%", kind=BEYOND_KIND,
                           tol_reason=BOUND_TOL),
                    Figure("same, its 1σ budget (noise, bias, drag model)", "thrust_sigma_final_accel_pct", 1.0,
                           bound=True, unit="%", kind=BEYOND_KIND, tol_reason=BOUND_TOL)]
            if burn == "raan":
                figs.insert(2, Figure("same burn, thrust from the RAAN change with the J2 term (Eq. 3.4), final",
                                      "thrust_error_final_raan_pct", 5.0, bound=True, unit="%", kind=BEYOND_KIND,
                                      tol_reason=BOUND_TOL))
            cases.append(Case(f"seed001_beyond_{mode}_{burn}", "001", scn, tuple(figs),
                              overrides=(*SEED001_REAL_SENSORS, *b_over)))
    return cases


