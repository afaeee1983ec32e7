"""The validation cases: each reproduced figure (thesis value, tolerance, scenario and overrides), and the pending ones.

`Figure` is one row of docs/validation.md, `Case` one run that yields figures,
`CASES` the seed-thesis reproductions and the beyond-the-thesis cases, `PENDING` the
figures not run yet with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path



REPO = Path(__file__).resolve().parents[2]
CLI = "cubesat-bench"
# how the validation cases are run from a shell; "cubesat-bench validate" once the
# subcommand (add_parser below) is registered in bench/cli/main.py
VALIDATE_CMD = "cubesat-bench validate"



# ------------------------------------------------------------------------------ figures

# What a row is. Only "reproduced" rows count in the document's headline.
REPRODUCED = "reproduced"    # thesis inputs in, thesis figure out, nothing fitted to that figure
CALIBRATED = "calibrated"    # a bench parameter was fitted to this figure (Figure.calibration says which)
CROSS_CHECK = "cross-check"  # the same physics as another row, flown another way: not a separate result
SENSITIVITY = "sensitivity"  # the bench's answer with one parameter moved (no thesis value)
BEYOND_KIND = "beyond"       # a case the thesis did not fly
KINDS = (REPRODUCED, CALIBRATED, CROSS_CHECK, SENSITIVITY, BEYOND_KIND)


@dataclass(frozen=True)
class Figure:
    """One thesis number and how the bench's is read from a run's metrics.

    `kind` says what the row is (KINDS); a calibrated row names, in `calibration`, the
    parameter fitted and the figure it was fitted to. `tol_reason` says where the
    tolerance comes from. `undefined` (non-empty) says the estimator has no value in
    this configuration (e.g. a denominator that goes to zero): the row prints that
    reason instead of a number, and is not within."""

    label: str                 # what it is, where in the thesis
    metric: str                # key of summary.json "metrics" (unit in the name)
    thesis: float              # in the metric's unit
    tol_rel: float | None = None
    tol_abs: float | None = None
    scale: float = 1.0         # shown value = metric * scale (e.g. kg -> g)
    unit: str = ""             # unit of the shown value
    bound: bool = False        # the thesis gives a bound: within when |bench| <= thesis
    kind: str = REPRODUCED
    calibration: str = ""
    tol_reason: str = ""
    undefined: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Figure {self.label!r}: kind {self.kind!r} is not one of {KINDS}")
        if self.kind == CALIBRATED and not self.calibration:
            raise ValueError(f"Figure {self.label!r}: a calibrated row names the parameter fitted and "
                             "the figure it was fitted to (calibration=...)")
        if self.kind in (REPRODUCED, CALIBRATED, CROSS_CHECK) and not self.undefined and not self.tol_reason:
            raise ValueError(f"Figure {self.label!r}: a thesis row says where its tolerance comes from "
                             "(tol_reason=...)")

    @property
    def counted(self) -> bool:
        """Counted in the headline: a reproduced row (not calibrated, not a cross-check)."""
        return self.kind == REPRODUCED

    def tolerance_text(self) -> str:
        if self.undefined:
            return "—"
        if self.bound:
            return f"≤ {self.thesis * self.scale:g} {self.unit} in magnitude".replace("  ", " ")
        if self.tol_rel is not None:
            return f"±{self.tol_rel * 100:g} % of the thesis value"
        if self.tol_abs is not None:
            return f"±{self.tol_abs * self.scale:g} {self.unit}".rstrip()
        return "—"

    def within(self, value: float) -> bool | None:
        if self.undefined:
            return False
        if not math.isfinite(self.thesis):
            return None
        if not math.isfinite(value):
            return False
        if self.bound:
            return abs(value) <= self.thesis
        if self.tol_rel is not None:
            return abs(value - self.thesis) <= self.tol_rel * abs(self.thesis)
        if self.tol_abs is not None:
            return abs(value - self.thesis) <= self.tol_abs
        return None


@dataclass(frozen=True)
class Case:
    """One run: a scenario with overrides, and the figures it reproduces."""

    name: str
    seed: str                  # "000", "001", "002"
    scenario: str              # path from the repository root
    figures: tuple[Figure, ...]
    overrides: tuple[str, ...] = ()
    driver: str = "run"        # "run" | "open_loop_burn"
    steady_from_s: float | None = None   # also compute steady-state figures from this sim time on
    raan_burn: bool = False               # also compute seed 001's thrust-determination figures
    mission: bool = False                 # also compute seed 000's end-of-mission figures (mission_figures)
    # the regression tests' fast slice: the same case cut to this much sim time (None: the
    # whole case is fast enough to rerun in `make test`)
    slice_s: float | None = None

    def command(self, out_root: str = "out/validation") -> str:
        if self.driver == "run" and self.steady_from_s is None and not self.raan_burn and not self.mission:
            sets = " ".join(f'--set "{o}"' for o in self.overrides)
            return f"{CLI} run {self.scenario} {sets} --out {out_root}/{self.name}".replace("  ", " ")
        return f"{VALIDATE_CMD} --only {self.name} --out {out_root}"


@dataclass
class CaseResult:
    case: Case
    metrics: dict = field(default_factory=dict)
    end_reason: str = ""
    sim_time_s: float = math.nan
    wall_time_s: float = math.nan
    error: str = ""
    commit: str = ""           # the commit it ran on ("+modified": with local changes)
    source_hash: str = ""      # bench.validation.validate.source_hash of the code it ran on
    scenario_hash: str = ""    # the scenario's hash, overrides applied
    case_hash: str = ""        # bench.validation.validate.case_hash: what the case runs
    slice_metrics: dict = field(default_factory=dict)   # metrics of the fast slice (Case.slice_s)




# ------------------------------------------------------------------------------ cases

# Seed thesis 002 (Bickett 2019) Table 3.3: fall time 150 -> 50 km at fixed angle of attack.
_T33 = {0: 1603, 5: 1723, 10: 2132, 15: 2769, 20: 3321, 25: 3576, 30: 3549, 35: 3344, 40: 3056}
# Table 3.1: the step study, no lift (dt -> orbit time).
_T31 = {10.0: 1610.0, 5.0: 1605.0, 1.0: 1603.0, 0.5: 1603.0, 0.1: 1602.60, 0.01: 1602.42}
# the last digit Table 3.1 prints for each row (s)
_T31_DIGIT = {10.0: 1.0, 5.0: 1.0, 1.0: 1.0, 0.5: 1.0, 0.1: 0.01, 0.01: 0.01}
# Table 3.3's tolerance: twice the thesis's own spread of the same fall over its step
# study (Table 3.1: 1610 s at 10 s to 1602.42 s at 0.01 s, 0.47 %), chosen before the
# bench ran; the table prints whole seconds (0.03 %), far tighter
T33_TOL = ("±1 %: twice the thesis's own step-size spread of the fall (Table 3.1, 0.47 %); it prints "
           "whole seconds")

SEED002 = "scenarios/seed002_lift.toml"


def aoa_override(alpha_deg: float) -> str:
    """seed002_lift.toml's angle of attack: a nose-up pitch is -alpha about W."""
    return f"attitude.pointing_error_rsw_deg=[0.0, 0.0, {-float(alpha_deg) + 0.0:.1f}]"


def _seed002_cases() -> list[Case]:
    cases = []
    for a, t in _T33.items():
        cases.append(Case(f"seed002_t33_a{a:02d}", "002", SEED002,
                          (Figure(f"Table 3.3 run {a // 5 + 1}, α = {a}°: fall time 150 → 50 km", "fall_time_s",
                                  float(t), tol_rel=0.01, unit="s", tol_reason=T33_TOL),),
                          overrides=(aoa_override(a),)))
    for dt, t in _T31.items():
        hz = 1.0 / dt
        rate = min(hz, 1.0)
        cases.append(Case(f"seed002_t31_dt{dt:g}", "002", SEED002,
                          (Figure(f"Table 3.1, dt = {dt:g} s, no lift: fall time", "fall_time_s", t,
                                  tol_abs=dt + 0.5 * _T31_DIGIT[dt], unit="s",
                                  tol_reason=f"one step ({dt:g} s: the fall ends on a whole step) plus half the "
                                             f"last digit the thesis prints ({_T31_DIGIT[dt]:g} s)"),),
                          overrides=(aoa_override(0), f"run.tick_hz={hz:g}", f"output.truth_rate_hz={rate:g}",
                                     f"output.fsw_rate_hz={rate:g}")))
    return cases


# Seed thesis 001 (Watson 2019). Tables 6.1 / 6.2: spin-up thrust error (%) by thruster offset (m).
_T61 = {0.00: -0.568652, 0.01: -0.164162, 0.02: -0.093138, 0.03: -0.043176, 0.04: -0.037717, 0.05: -0.027525,
        0.06: -0.020874, 0.07: -0.022429, 0.08: -0.013066, 0.09: -0.018514, 0.10: -0.009012}
_T62 = {0.00: -0.1821846, 0.01: -0.0878631, 0.02: -0.0276766, 0.03: -0.0281053, 0.04: -0.0118143,
        0.05: -0.0111088, 0.06: -0.0096565, 0.07: -0.0052913, 0.08: -0.0098424, 0.09: -0.0039118,
        0.10: -0.0092389}
# a thesis bound is its own tolerance
BOUND_TOL = "the thesis states a bound"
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


def _seed001_cases() -> list[Case]:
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


# Seed thesis 000's calibrations: which bench parameter was fitted to which thesis figure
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
PHASE1_XCHECK = ("the same deorbit as the open-loop rows: the run ends on the truth's energy and the law sits at "
                 "T_max throughout, so it repeats the open-loop physics")
SEED000_ORBIT1 = ("run.duration_s=5400.0", "output.truth_rate_hz=1.0", "output.fsw_rate_hz=1.0")

CASES: tuple[Case, ...] = tuple(_seed002_cases()) + tuple(_seed001_cases()) + (
    Case("seed000_phase1", "000", "scenarios/seed000_phase1.toml", (
        Figure("Phase I duration (§5.2.1), flown by the flight software", "duration_days", 25.21, tol_rel=0.03,
               unit="d", kind=CROSS_CHECK, tol_reason=P3_TOL + "; " + PHASE1_XCHECK),
        Figure("Phase I ΔV (§5.2.1), flown by the flight software", "delta_v_mps", 96.25, tol_rel=0.03,
               unit="m/s", kind=CROSS_CHECK, tol_reason=P3_TOL),
        Figure("Phase I propellant (§5.2.1), flown by the flight software", "propellant_used_kg", 0.07780,
               tol_rel=0.03, scale=1e3, unit="g", kind=CROSS_CHECK, tol_reason=P3_TOL),
    ), slice_s=86400.0),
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


# ------------------------------------------------------------------------------ beyond the thesis
# Cases the theses did not fly: no thesis value (the table says so), the bench's figures.

BEYOND = "beyond the thesis"
SEED000_6DOF = "scenarios/seed000_phase2_6dof.toml"
SEED002_6DOF = "scenarios/seed002_lift_6dof.toml"
# the orbit-fidelity twin of a 6dof file: the same run with the attitude given (velocity-
# aligned plus a fixed rotation, as the theses assume) instead of flown
_ORBIT_TWIN = ("run.fidelity=orbit", "attitude.q_ib=", "attitude.w_body_degps=", "attitude.align=velocity")
# seed 000: with the flight software's roll, and the attitude held by an external unit
# (no attitude sensors, fsw.adcs = "external", as seed000_phase2.toml): the GPS, its
# noise stream, the EKF and the energy law are those of the 6dof run, and the run takes
# the compiled express ticks (bench.run.express)
SEED000_ORBIT_TWIN = _ORBIT_TWIN + ("attitude.pointing_error_rsw_deg=[0.0, 90.0, 0.0]", "fsw.adcs=external",
                                    "sensors.mag.enabled=false", "sensors.css.enabled=false",
                                    "sensors.imu.enabled=false", "sensors.tach.enabled=false")


def seed002_held_attitude(alpha_deg: float) -> tuple[str, ...]:
    """Overrides of scenarios/seed002_lift_6dof.toml for its orbit-fidelity twin: the
    attitude held at angle of attack alpha (what the thesis assumes), 1 Hz as seed002_lift."""
    return _ORBIT_TWIN + (aoa_override(alpha_deg), "run.tick_hz=1.0", "output.truth_rate_hz=1.0")


# what the attitude loop costs: 6dof minus the orbit-fidelity twin, per figure
ATTITUDE_COST = ("energy_error_mean_m2ps2", "energy_error_rms_m2ps2", "propellant_used_kg", "delta_v_mps")


def _beyond(label: str, metric: str, scale: float = 1.0, unit: str = "") -> Figure:
    return Figure(label, metric, math.nan, scale=scale, unit=unit, kind=BEYOND_KIND)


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
CASES += (
    Case("seed000_6dof_phase2_day", "000", "scenarios/seed000_phase2.toml", (
        _beyond(f"{_S000}, the thesis's model (scenarios/seed000_phase2.toml: attitude held, no tabs): "
                "energy error E − E_t mean", "energy_error_mean_m2ps2", unit="m²/s²"),
        _beyond("same: energy error RMS", "energy_error_rms_m2ps2", unit="m²/s²"),
        _beyond("same: propellant used", "propellant_used_kg", scale=1e3, unit="g"),
        _beyond("same: ΔV", "delta_v_mps", unit="m/s"),
    ), overrides=("run.duration_s=86400.0",), slice_s=5400.0),
    Case("seed000_6dof_orbit_twin", "000", SEED000_6DOF, (
        _beyond(f"{_S000}, same file on the orbit fidelity (attitude held by an external unit): energy error "
                "E − E_t mean", "energy_error_mean_m2ps2", unit="m²/s²"),
        _beyond("same: energy error RMS", "energy_error_rms_m2ps2", unit="m²/s²"),
        _beyond("same: propellant used", "propellant_used_kg", scale=1e3, unit="g"),
        _beyond("same: ΔV", "delta_v_mps", unit="m/s"),
    ), overrides=SEED000_ORBIT_TWIN, slice_s=5400.0),
    Case("seed000_6dof_day", "000", SEED000_6DOF, (
        _beyond(f"{_S000} in 6dof (wheels, magnetorquers, weathercock tabs): energy error E − E_t mean",
                "energy_error_mean_m2ps2", unit="m²/s²"),
        _beyond("same: energy error RMS", "energy_error_rms_m2ps2", unit="m²/s²"),
        _beyond("same: propellant used", "propellant_used_kg", scale=1e3, unit="g"),
        _beyond("same: ΔV", "delta_v_mps", unit="m/s"),
        _beyond("same: pointing error (true attitude − flight-software target) RMS", "pointing_error_rms_deg",
                unit="°"),
        _beyond("same: pointing error, 99th percentile", "pointing_error_p99_deg", unit="°"),
        _beyond("same: pointing error, largest", "pointing_error_max_deg", unit="°"),
        _beyond("same: thruster on (within 10° of the target), fraction of the day", "thrust_on_fraction"),
        _beyond("same: largest wheel speed", "wheel_speed_max_radps", unit="rad/s"),
        _beyond("what the attitude loop costs: energy error mean, 6dof − orbit", "attitude_cost_energy_error_mean_m2ps2",
                unit="m²/s²"),
        _beyond("what the attitude loop costs: energy error RMS, 6dof − orbit", "attitude_cost_energy_error_rms_m2ps2",
                unit="m²/s²"),
        _beyond("what the attitude loop costs: propellant, 6dof − orbit", "attitude_cost_propellant_used_kg",
                scale=1e6, unit="mg"),
        _beyond("what the attitude loop costs: ΔV, 6dof − orbit", "attitude_cost_delta_v_mps", scale=1e3,
                unit="mm/s"),
        _beyond("loop and tabs against the thesis's model: energy error mean, 6dof − phase2",
                "cost_vs_phase2_energy_error_mean_m2ps2", unit="m²/s²"),
        _beyond("loop and tabs against the thesis's model: energy error RMS, 6dof − phase2",
                "cost_vs_phase2_energy_error_rms_m2ps2", unit="m²/s²"),
        _beyond("loop and tabs against the thesis's model: propellant, 6dof − phase2",
                "cost_vs_phase2_propellant_used_kg", scale=1e3, unit="g"),
        _beyond("loop and tabs against the thesis's model: ΔV, 6dof − phase2", "cost_vs_phase2_delta_v_mps",
                unit="m/s"),
    ), slice_s=600.0),
    Case("seed002_6dof_orbit_a00", "002", SEED002_6DOF, (
        _beyond("Sentman diffuse + NRLMSIS 2.1, attitude held at α = 0° (orbit fidelity; thesis's flat-plate "
                "model, Table 3.3 run 1: 1603 s): fall time 150 → 50 km", "fall_time_s", unit="s"),
    ), overrides=seed002_held_attitude(0.0)),
    Case("seed002_6dof_orbit_a25", "002", SEED002_6DOF, (
        _beyond("Sentman diffuse + NRLMSIS 2.1, attitude held at α = 25° (orbit fidelity; thesis's flat-plate "
                "model, Table 3.3 run 6: 3576 s): fall time 150 → 50 km", "fall_time_s", unit="s"),
    ), overrides=seed002_held_attitude(25.0)),
    Case("seed002_6dof_free", "002", SEED002_6DOF, (
        _beyond("same models in 6dof, attitude free from α = 25° (no controller): fall time 150 → 50 km",
                "fall_time_s", unit="s"),
        _beyond("same: angle of attack in the relative wind, mean over the fall", "aoa_mean_deg", unit="°"),
        _beyond("same: angle of attack, standard deviation", "aoa_std_deg", unit="°"),
        _beyond("same: angle of attack, largest magnitude", "aoa_abs_max_deg", unit="°"),
        _beyond("same: angle of attack at 50 km", "aoa_final_deg", unit="°"),
        _beyond("same: largest body rate", "body_rate_max_degps", unit="°/s"),
    )),
)

# the orbit EKF against the UKF (firmware_sim.orbit.ukf) on the same fixes of one
# open-loop Phase II orbit (no thrust: the filters see only gravity, drag and the GPS)
CASES += (
    Case("seed000_orbit_filters", "000", "scenarios/seed000_phase2.toml", (
        _beyond("Orbit filters on one open-loop orbit of the Phase II start, SGR-05U fixes at 1 Hz, 2nd half: EKF "
                "position error RMS", "ekf_pos_rms_m", unit="m"),
        _beyond("same: UKF (filterpy, Merwe sigma points, the EKF's model and noise) position error RMS",
                "ukf_pos_rms_m", unit="m"),
        _beyond("same: UKF − EKF position error RMS", "ukf_minus_ekf_pos_rms_m", scale=1e3, unit="mm"),
        _beyond("same: EKF velocity error RMS", "ekf_vel_rms_mps", scale=100.0, unit="cm/s"),
        _beyond("same: UKF velocity error RMS", "ukf_vel_rms_mps", scale=100.0, unit="cm/s"),
        _beyond("same: EKF mean NEES (6 for a consistent filter)", "ekf_nees_mean"),
        _beyond("same: UKF mean NEES", "ukf_nees_mean"),
        _beyond("same: EKF mean NIS (6 for a consistent filter)", "ekf_nis_mean"),
        _beyond("same: UKF mean NIS", "ukf_nis_mean"),
    ), overrides=("run.duration_s=5400.0", "run.tick_hz=1.0"), driver="orbit_filters"),
)

# Figures with no case yet: (seed, figure, thesis value, reason).
PENDING: tuple[tuple[str, str, str, str], ...] = (
    ("001", "The attitude loop's own α: the electric mode's steady offset (Fig. 6.7) and the α growth during "
     "the chemical burn (Fig. 6.3); the STK cross-checks (App. B)", "4.715°; ΔΩ −1.136° / −8.394°",
     "not run as figures: the RAAN rows above hold α constant (the orbit fidelity), and the drift comes from "
     "the thesis's PD loop, whose gains are not given (seed extract 001 §8 item 4). The 6-DOF fidelity flies "
     "it closed loop: `cubesat-bench run scenarios/seed001_raan_chemical.toml --set run.fidelity=6dof` "
     "(the 4.1e-3 N m bias torque of the centre-of-mass offset, from the spacecraft file, beats the "
     "1e-3 N m wheels and α grows through the burn; not a row yet). The STK 10 N case needs STK's fuel "
     "settings (extract §8 item 16)."),
    ("002", "Table 3.5 (controlled angle of attack, 3555 s)", "3555 s",
     "not yet run: the thesis's altitude-hold α loop is not in the bundled flight software; "
     "seed extract 002 §7.2 shows the printed gain and limits do not give 3555 s anyway."),
    ("002", "Table 3.6 (thrust-matching impulse)", "7.85e-13 / 1.44e-14 kN·s",
     "not reproducible: seed extract 002 §7.1 item 11 finds the documented model needs about 12 orders "
     "of magnitude more impulse; not a validation target."),
)


