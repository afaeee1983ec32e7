"""Validation against the seed theses: run every reproduction case, write docs/validation.md.

This module owns the list of reproduced figures (thesis value, tolerance, the scenario
and overrides that reproduce it), the drivers that run them, and the validation
document: for every figure the thesis value, the bench value, the difference and the
command that reproduced it; for figures that cannot be reproduced, or are not run
yet, the reason. `cubesat-bench validate --out out/validation --doc docs/validation.md`
(`make validate`) runs them all; `--only NAME` runs the cases whose name starts with
NAME. The regression tests (tests/regression/test_seed*) assert the same figures on
short slices or single rows.

Two drivers: `run` is an ordinary `run_scenario` (the scenario file as any user runs
it); `open_loop_burn` steps the plant with the scenario's planned burn held on, for
seed thesis 000's open-loop Phase I, which the flight software cannot fly in the
orbit fidelity yet (it has no retrograde pointing there).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
CLI = "cubesat-bench"
# how the validation cases are run from a shell; "cubesat-bench validate" once the
# subcommand (add_parser below) is registered in bench/cli/main.py
VALIDATE_CMD = "cubesat-bench validate"


# ------------------------------------------------------------------------------ figures

@dataclass(frozen=True)
class Figure:
    """One thesis number and how the bench's is read from a run's metrics."""

    label: str                 # what it is, where in the thesis
    metric: str                # key of summary.json "metrics" (unit in the name)
    thesis: float              # in the metric's unit
    tol_rel: float | None = None
    tol_abs: float | None = None
    scale: float = 1.0         # shown value = metric * scale (e.g. kg -> g)
    unit: str = ""             # unit of the shown value
    bound: bool = False        # the thesis gives a bound: within when |bench| <= thesis

    def tolerance_text(self) -> str:
        if self.bound:
            return f"≤ {self.thesis * self.scale:g} {self.unit} in magnitude".replace("  ", " ")
        if self.tol_rel is not None:
            return f"±{self.tol_rel * 100:g} %"
        if self.tol_abs is not None:
            return f"±{self.tol_abs * self.scale:g} {self.unit}".rstrip()
        return "—"

    def within(self, value: float) -> bool | None:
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


# ------------------------------------------------------------------------------ metrics

def fall_time_s(summary: dict) -> float:
    """Seed thesis 002's "orbit time" of a run from its summary (bench.outputs.metrics.fall_time_s)."""
    from bench.outputs.metrics import fall_time_s as from_end
    return from_end(summary.get("end_reason", ""), float(summary["sim_time_s"]))


def seed000_phase2_energy_m2ps2() -> float:
    """Specific energy (J2-J6, seed thesis 000 Eq. 4) of the Phase II start, the B5.3
    elements of scenarios/seed000_phase2.toml: where Phase I ends."""
    from bench.run.build import initial_state
    from bench.scenario import load_scenario
    from plant.environment.gravity import specific_energy_zonal
    r, v = initial_state(load_scenario(REPO / "scenarios" / "seed000_phase2.toml"))
    return float(specific_energy_zonal(r, v))


def steady_figures(out_dir: Path, t_from_s: float) -> dict:
    """Energy error E - E_t (truth against the flight software's target, J2-J6, seed
    thesis 000 Eq. 4) and EKF errors from `t_from_s` on: the steady-state figures of a
    Phase II slice (the thesis's EKF "steady state is reached after approximately half
    an orbital period")."""
    import pandas as pd

    from plant.environment.gravity import specific_energy_zonal
    out_dir = Path(out_dir)
    cfg = json.loads((out_dir / "fsw_config.json").read_text())
    e_t = float(specific_energy_zonal(np.asarray(cfg["target_r_eci_m"]), np.asarray(cfg["target_v_eci_mps"])))
    truth = pd.read_parquet(out_dir / "truth.parquet")
    k = truth["t_s"].to_numpy() >= t_from_s
    de = truth["energy_m2ps2"].to_numpy()[k] - e_t
    out = {"energy_error_mean_steady_m2ps2": float(np.mean(de)),
           "energy_error_rms_steady_m2ps2": float(np.sqrt(np.mean(de * de)))}
    fsw = pd.read_parquet(out_dir / "fsw.parquet")
    j = truth.merge(fsw, on="tick", suffixes=("", "_fsw"))
    j = j[j["t_s"] >= t_from_s]
    xyz = ("x", "y", "z")
    dr = j[[f"r_est_eci_m_{a}" for a in xyz]].to_numpy() - j[[f"r_eci_m_{a}" for a in xyz]].to_numpy()
    dv = j[[f"v_est_eci_mps_{a}" for a in xyz]].to_numpy() - j[[f"v_eci_mps_{a}" for a in xyz]].to_numpy()
    out["ekf_pos_rms_steady_m"] = float(np.sqrt(np.mean(np.sum(dr * dr, axis=1))))
    out["ekf_vel_rms_steady_mps"] = float(np.sqrt(np.mean(np.sum(dv * dv, axis=1))))
    return out


def mission_figures(out_dir: Path) -> dict:
    """Seed thesis 000 §5.2.2's end-of-mission figures from a whole Phase II run's truth:
    the nodal rate (least-squares slope of the unwrapped RAAN of h = r × v, °/day;
    thesis "more than 5.5 degrees per day", the J2 secular rate −5.48 °/day) and the
    change of perigee and apogee: the lowest and highest altitude (the run's altitude
    model) over the first and over the last orbit, the "apogee–perigee band" the
    thesis plots (Fig. 11; thesis: perigee +6 km, apogee −3 km). Also from the
    osculating two-body elements, a(1 ∓ e) − R_E averaged over the same orbits
    (`*_elements_km`), which J3's circulation of the eccentricity vector moves alike."""
    import pandas as pd

    from plant.constants import GM_EARTH_M3PS2 as MU_EARTH_M3PS2, R_EQ_WGS84_M as R_EARTH_EQ_M
    truth = pd.read_parquet(Path(out_dir) / "truth.parquet")
    t = truth["t_s"].to_numpy()
    r = truth[[f"r_eci_m_{a}" for a in "xyz"]].to_numpy()
    v = truth[[f"v_eci_mps_{a}" for a in "xyz"]].to_numpy()
    alt = truth["altitude_m"].to_numpy()
    h = np.cross(r, v)
    raan = np.unwrap(np.arctan2(h[:, 0], -h[:, 1]))
    slope = np.polyfit(t / 86400.0, np.degrees(raan), 1)[0]
    rn = np.linalg.norm(r, axis=1)
    a = 1.0 / (2.0 / rn - np.sum(v * v, axis=1) / MU_EARTH_M3PS2)
    e = np.linalg.norm(np.cross(v, h) / MU_EARTH_M3PS2 - r / rn[:, None], axis=1)
    period = 2.0 * np.pi * np.sqrt(np.mean(a[:100]) ** 3 / MU_EARTH_M3PS2)
    first, last = t <= t[0] + period, t >= t[-1] - period
    hp, ha = a * (1 - e) - R_EARTH_EQ_M, a * (1 + e) - R_EARTH_EQ_M
    return {"nodal_rate_degpd": float(slope),
            "perigee_change_km": float((alt[last].min() - alt[first].min()) / 1e3),
            "apogee_change_km": float((alt[last].max() - alt[first].max()) / 1e3),
            "perigee_final_km": float(alt[last].min() / 1e3), "apogee_final_km": float(alt[last].max() / 1e3),
            "perigee_change_elements_km": float((hp[last].mean() - hp[first].mean()) / 1e3),
            "apogee_change_elements_km": float((ha[last].mean() - ha[first].mean()) / 1e3)}


def raan_thrust_figures(out_dir: Path) -> dict:
    """Seed thesis 001's thrust-determination figures of a finished run (Eq. 6.1 of the
    thesis, seed extract 001 §5.3), as the run's summary.json reports them: computed by
    `bench.outputs.metrics.seed001_thrust_figures` against the thrust the plant applied, its
    actual direction (misalignment included) from the spacecraft spec."""
    metrics = json.loads((Path(out_dir) / "summary.json").read_text()).get("metrics", {})
    return {k: v for k, v in metrics.items() if k.startswith("thrust_") and k != "thrust_on_fraction"}


# ------------------------------------------------------------------------------ drivers

def run_open_loop_burn(scn, out_dir: Path, stop_energy_m2ps2: float | None = None,
                       energy_check_every: int = 10) -> dict:
    """Step the plant with the scenario's first planned burn held on (open loop; with
    no planned burn, the first thruster at T_max for the run) and write
    truth.parquet and summary.json like a run.

    Ends at the burn's end, on reentry (run.stop_on_reentry_altitude_km), when the
    propellant is used up, or when the orbit's specific energy (J2-J6) has come down
    to `stop_energy_m2ps2` (checked every `energy_check_every` ticks). Metrics:
    duration_days, delta_v_mps (the sum of thrust/mass over the ticks, as the runner
    books it), propellant_used_kg, altitude_final_km, energy_final_m2ps2."""
    import pandas as pd

    from bench.run.build import build_plant
    from plant import forces
    from plant.environment.gravity import specific_energy_zonal

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plant = build_plant(scn)
    dt = plant.dt_s
    n_ticks = int(round(scn.run.duration_s / dt))
    if scn.fsw.burns:
        burn = scn.fsw.burns[0]
        level = burn.thrust_N
        on_from = int(round(burn.start_s / dt))
        on_to = on_from + int(round(burn.duration_s / dt))
    else:   # no planned burn: the first thruster at T_max over the whole run
        level = plant.spec.thrusters[0].thrust_max_N
        on_from, on_to = 0, n_ticks
    every = max(1, int(round(scn.run.tick_hz / scn.output.truth_rate_hz)))
    stop_alt = scn.run.stop_on_reentry_altitude_km
    prop0 = plant.propellant_kg()
    rows = []
    delta_v = 0.0
    end_reason = "completed"
    t_wall0 = time.perf_counter()

    def record():
        r, v = plant.com_state()
        rows.append({"t_s": plant.t_us * 1e-6, "altitude_m": plant.altitude_m, "r_eci_m_x": r[0],
                     "r_eci_m_y": r[1], "r_eci_m_z": r[2], "v_eci_mps_x": v[0], "v_eci_mps_y": v[1],
                     "v_eci_mps_z": v[2], "mass_kg": float(plant.P[forces.MASS]),
                     "propellant_kg": plant.propellant_kg(),
                     "energy_m2ps2": float(specific_energy_zonal(r, v))})

    for tick in range(n_ticks):
        if tick % every == 0:
            record()
        if tick == on_from:
            plant.command_thruster(0, True, level)
        elif tick == on_to:
            plant.command_thruster(0, False, 0.0)
        m_before = float(plant.P[forces.MASS])
        plant.step()
        delta_v += float(plant.thrusters.thrust_N.sum()) / m_before * dt
        if stop_alt is not None and plant.altitude_m < stop_alt * 1e3:
            end_reason = "reentry"
            break
        if scn.run.stop_on_propellant_exhausted and plant.propellant_kg() <= 0.0:
            end_reason = "propellant_exhausted"
            break
        if stop_energy_m2ps2 is not None and tick % energy_check_every == 0:
            r, v = plant.com_state()
            if specific_energy_zonal(r, v) <= stop_energy_m2ps2:
                end_reason = "target_energy"
                break
    record()
    wall = time.perf_counter() - t_wall0
    sim = plant.t_us * 1e-6
    pd.DataFrame(rows).to_parquet(out_dir / "truth.parquet")
    metrics = {"duration_days": sim / 86400.0, "delta_v_mps": delta_v,
               "propellant_used_kg": prop0 - plant.propellant_kg(),
               "altitude_final_km": plant.altitude_m / 1e3, "energy_final_m2ps2": rows[-1]["energy_m2ps2"]}
    summary = {"scenario": scn.run.name, "scenario_hash": scn.scenario_hash(), "seed": scn.run.seed,
               "mode": "open_loop_burn", "fidelity": scn.run.fidelity, "end_reason": end_reason,
               "sim_time_s": sim, "wall_time_s": wall, "ticks": int(plant.tick),
               "wall_per_tick_us": wall / max(plant.tick, 1) * 1e6, "metrics": metrics}
    if stop_energy_m2ps2 is not None:
        summary["stop_energy_m2ps2"] = stop_energy_m2ps2
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    return summary


# ------------------------------------------------------------------------------ cases

# Seed thesis 002 (Bickett 2019) Table 3.3: fall time 150 -> 50 km at fixed angle of attack.
_T33 = {0: 1603, 5: 1723, 10: 2132, 15: 2769, 20: 3321, 25: 3576, 30: 3549, 35: 3344, 40: 3056}
# Table 3.1: the step study, no lift (dt -> orbit time).
_T31 = {10.0: 1610.0, 5.0: 1605.0, 1.0: 1603.0, 0.5: 1603.0, 0.1: 1602.60, 0.01: 1602.42}

SEED002 = "scenarios/seed002_lift.toml"


def aoa_override(alpha_deg: float) -> str:
    """seed002_lift.toml's angle of attack: a nose-up pitch is -alpha about W."""
    return f"attitude.pointing_error_rsw_deg=[0.0, 0.0, {-float(alpha_deg) + 0.0:.1f}]"


def _seed002_cases() -> list[Case]:
    cases = []
    for a, t in _T33.items():
        cases.append(Case(f"seed002_t33_a{a:02d}", "002", SEED002,
                          (Figure(f"Table 3.3 run {a // 5 + 1}, α = {a}°: fall time 150 → 50 km", "fall_time_s",
                                  float(t), tol_rel=0.01, unit="s"),),
                          overrides=(aoa_override(a),)))
    for dt, t in _T31.items():
        hz = 1.0 / dt
        rate = min(hz, 1.0)
        cases.append(Case(f"seed002_t31_dt{dt:g}", "002", SEED002,
                          (Figure(f"Table 3.1, dt = {dt:g} s, no lift: fall time", "fall_time_s", t,
                                  tol_rel=0.01, unit="s"),),
                          overrides=(aoa_override(0), f"run.tick_hz={hz:g}", f"output.truth_rate_hz={rate:g}",
                                     f"output.fsw_rate_hz={rate:g}")))
    return cases


# Seed thesis 001 (Watson 2019). Tables 6.1 / 6.2: spin-up thrust error (%) by thruster offset (m).
_T61 = {0.00: -0.568652, 0.01: -0.164162, 0.02: -0.093138, 0.03: -0.043176, 0.04: -0.037717, 0.05: -0.027525,
        0.06: -0.020874, 0.07: -0.022429, 0.08: -0.013066, 0.09: -0.018514, 0.10: -0.009012}
_T62 = {0.00: -0.1821846, 0.01: -0.0878631, 0.02: -0.0276766, 0.03: -0.0281053, 0.04: -0.0118143,
        0.05: -0.0111088, 0.06: -0.0096565, 0.07: -0.0052913, 0.08: -0.0098424, 0.09: -0.0039118,
        0.10: -0.0092389}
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
                       f"error ({where})", "thrust_error_final_pct", bound, bound=True, unit="%"),
                Figure("same, largest error during the estimate", "thrust_error_peak_pct", bound, bound=True,
                       unit="%"),
            ), overrides=(alpha_override(a), *k_over)))
        for a in (0, 5, 10, 15):
            peak = {0: 55.66, 15: 57.62}.get(a)
            figs = [Figure(f"RAAN burn, electric 0.25 mN × 1500 s, u = 90°, α = {a}°, {know_label[know]}: peak "
                           f"error (§6.1.1.2: 55.66 % at α = 0°, 57.62 % at α = 15°)" if peak else
                           f"RAAN burn, electric, u = 90°, α = {a}°, {know_label[know]}: peak error (§6.1.1.2: "
                           "within 3 % of the α = 0° peak across α)", "thrust_error_peak_pct",
                           peak or 55.66, tol_abs=2.0 if peak else 3.0, unit="%"),
                    Figure("same, time of the peak after thrust-on (§6.1.1.2: 705 s; the peak is flat, "
                           "within 0.1 percentage points over 700-760 s)", "thrust_error_peak_time_s",
                           705.0, tol_abs=50.0, unit="s")]
            if know == "noisy" and a in (0, 15):
                figs += [Figure(f"same, largest step between 1 s estimates in the first 500 s (§6.1.3: within "
                                f"{6 if a == 0 else 10} %)", "thrust_error_step_max_early_pct",
                                6.0 if a == 0 else 10.0, bound=True, unit="%"),
                         Figure("same, in the last 500 s (§6.1.3: less than 2 %)", "thrust_error_step_max_late_pct",
                                2.0, bound=True, unit="%")]
            cases.append(Case(f"seed001_elec_u90_a{a:02d}_{know}", "001", SEED001_ELEC, tuple(figs),
                              overrides=(alpha_override(a), *k_over)))
        for a in (0, 15):
            cases.append(Case(f"seed001_elec_u180_a{a:02d}_{know}", "001", SEED001_ELEC, (
                Figure(f"RAAN burn, electric, centred on u = 180°, α = {a}°, {know_label[know]}: largest error "
                       "during the burn (Figs. 6.9-6.10: ±25 %)", "thrust_error_peak_pct", 25.0, bound=True,
                       unit="%"),
                Figure("same, over the first half of the burn", "thrust_error_absmax_first_half_pct", 25.0,
                       bound=True, unit="%"),
            ), overrides=(alpha_override(a), "fsw.burns.0.true_latitude_deg=180", "run.duration_s=3700", *k_over)))
    for mode, table, extra in (("chem", _T61, ()), ("elec", _T62, SEED001_ELEC_SPINUP)):
        name = {"chem": "Table 6.1, chemical 0.25 N × 5 s", "elec": "Table 6.2, electric 0.25 mN × 1500 s"}[mode]
        for off, pct in table.items():
            cases.append(Case(f"seed001_spinup_{mode}_o{round(off * 100):02d}", "001", SEED001_SPIN, (
                Figure(f"Spin-up, {name}, thruster offset {off:.2f} m: thrust error (±0.3 percentage points)",
                       "thrust_error_final_pct", pct, tol_abs=0.3, unit="%"),
            ), overrides=(f"actuators.thruster.position_m=[-0.1, 0.0, {off:.2f}]", *extra)))
    # beyond the thesis: the same thrust from the accelerometer and from an along-track
    # burn, against the bounds the thesis quotes from SERT II (§2: thrust within 1 % by
    # accelerometer, within 5 % from the orbit change), each with its 1σ budget
    for mode, scn in (("chem", SEED001_CHEM), ("elec", SEED001_ELEC)):
        for burn, b_over in (("raan", ()), ("along", SEED001_ALONG)):
            orbit_est = "raan_coast" if burn == "raan" else "along"
            how = ("RAAN change, coast-referenced (firmware_sim.thrust.gve)" if burn == "raan"
                   else "energy change of an along-track burn")
            figs = [Figure(f"Beyond the thesis, {mode} {burn} burn, flight-like GPS and IMU: thrust from the {how} "
                           "(SERT II: within 5 %)", f"thrust_error_final_{orbit_est}_pct", 5.0, bound=True, unit="%"),
                    Figure("same, its 1σ budget (GPS noise through the EKF)", f"thrust_sigma_final_{orbit_est}_pct",
                           5.0, bound=True, unit="%"),
                    Figure("same burn, thrust from the accelerometer (SERT II: within 1 %)",
                           "thrust_error_final_accel_pct", 1.0, bound=True, unit="%"),
                    Figure("same, its 1σ budget (noise, bias, drag model)", "thrust_sigma_final_accel_pct", 1.0,
                           bound=True, unit="%")]
            if burn == "raan":
                figs.insert(2, Figure("same burn, thrust from the RAAN change with the J2 term (Eq. 3.4), final",
                                      "thrust_error_final_raan_pct", 5.0, bound=True, unit="%"))
            cases.append(Case(f"seed001_beyond_{mode}_{burn}", "001", scn, tuple(figs),
                              overrides=(*SEED001_REAL_SENSORS, *b_over)))
    return cases


CASES: tuple[Case, ...] = tuple(_seed002_cases()) + tuple(_seed001_cases()) + (
    Case("seed000_phase1", "000", "scenarios/seed000_phase1.toml", (
        Figure("Phase I duration (§5.2.1), flown by the flight software", "duration_days", 25.21, tol_rel=0.03,
               unit="d"),
        Figure("Phase I ΔV (§5.2.1), flown by the flight software", "delta_v_mps", 96.25, tol_rel=0.03,
               unit="m/s"),
        Figure("Phase I propellant (§5.2.1), flown by the flight software", "propellant_used_kg", 0.07780,
               tol_rel=0.03, scale=1e3, unit="g"),
    )),
    Case("seed000_phase1_open_loop", "000", "scenarios/seed000_phase1.toml", (
        Figure("Phase I duration (§5.2.1), open loop on the plant", "duration_days", 25.21, tol_rel=0.03, unit="d"),
        Figure("Phase I ΔV (§5.2.1), open loop on the plant", "delta_v_mps", 96.25, tol_rel=0.03, unit="m/s"),
        Figure("Phase I propellant (§5.2.1), open loop on the plant", "propellant_used_kg", 0.07780, tol_rel=0.03,
               scale=1e3, unit="g"),
    ), driver="open_loop_burn"),
    Case("seed000_phase2_orbit1", "000", "scenarios/seed000_phase2.toml", (
        Figure("Phase II ΔV, first orbit (thesis: mission mean 119.15 m/s / 935.42 orbits)", "delta_v_mps",
               119.15 / 935.42, tol_rel=0.03, unit="m/s"),
        Figure("Phase II energy error E − E_t mean, 2nd half of orbit 1 (thesis: whole mission)",
               "energy_error_mean_steady_m2ps2", -19.86, tol_abs=5.0, unit="m²/s²"),
        Figure("Phase II energy error RMS, 2nd half of orbit 1 (thesis: whole mission)",
               "energy_error_rms_steady_m2ps2", 25.98, tol_abs=5.0, unit="m²/s²"),
        Figure("Phase II EKF position error RMS, 2nd half of orbit 1 (thesis: steady state)",
               "ekf_pos_rms_steady_m", 1.19, tol_rel=0.25, unit="m"),
        Figure("Phase II EKF velocity error RMS, 2nd half of orbit 1 (thesis: steady state)",
               "ekf_vel_rms_steady_mps", 0.0039, tol_rel=0.25, scale=100.0, unit="cm/s"),
    ), overrides=("run.duration_s=5400.0", "output.truth_rate_hz=1.0", "output.fsw_rate_hz=1.0"),
         steady_from_s=2700.0),
    Case("seed000_phase2", "000", "scenarios/seed000_phase2.toml", (
        Figure("Phase II duration, until the propellant is gone (§5.2.2)", "duration_days", 57.83, tol_rel=0.03,
               unit="d"),
        Figure("Phase II ΔV (§5.2.2)", "delta_v_mps", 119.15, tol_rel=0.03, unit="m/s"),
        Figure("Phase II energy error E − E_t of the actual state, mean (§5.3, Fig. 16)",
               "energy_error_mean_steady_m2ps2", -19.86, tol_abs=5.0, unit="m²/s²"),
        Figure("Phase II energy error E − E_t of the actual state, RMS (§5.3)",
               "energy_error_rms_steady_m2ps2", 25.98, tol_abs=5.0, unit="m²/s²"),
        Figure("Phase II EKF position error RMS, steady state (§5.3)", "ekf_pos_rms_steady_m", 1.19, tol_rel=0.25,
               unit="m"),
        Figure("Phase II EKF velocity error RMS, steady state (§5.3)", "ekf_vel_rms_steady_mps", 0.0039,
               tol_rel=0.25, scale=100.0, unit="cm/s"),
        Figure("Phase II nodal rate (§5.2.2: \"more than 5.5 °/day\"; J2 secular −5.48)", "nodal_rate_degpd",
               -5.48, tol_rel=0.02, unit="°/day"),
        Figure("Phase II perigee change at the end (§5.2.2)", "perigee_change_km", 6.0, tol_abs=2.0, unit="km"),
        Figure("Phase II apogee change at the end (§5.2.2)", "apogee_change_km", -3.0, tol_abs=2.0, unit="km"),
    ), steady_from_s=2700.0, mission=True),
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
    return Figure(label, metric, math.nan, scale=scale, unit=unit)


def attitude_loop_cost(m_6dof: dict, m_orbit: dict, prefix: str = "attitude_cost_") -> dict:
    """`<prefix><figure>` = the 6dof run's figure minus its orbit-fidelity twin's (or,
    with another prefix, minus any other run's)."""
    return {f"{prefix}{k}": float(m_6dof[k]) - float(m_orbit[k]) for k in ATTITUDE_COST
            if k in m_6dof and k in m_orbit}


def _add_attitude_cost(by_name: dict) -> None:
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
    ), overrides=("run.duration_s=86400.0",)),
    Case("seed000_6dof_orbit_twin", "000", SEED000_6DOF, (
        _beyond(f"{_S000}, same file on the orbit fidelity (attitude held by an external unit): energy error "
                "E − E_t mean", "energy_error_mean_m2ps2", unit="m²/s²"),
        _beyond("same: energy error RMS", "energy_error_rms_m2ps2", unit="m²/s²"),
        _beyond("same: propellant used", "propellant_used_kg", scale=1e3, unit="g"),
        _beyond("same: ΔV", "delta_v_mps", unit="m/s"),
    ), overrides=SEED000_ORBIT_TWIN),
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
    )),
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

# Figures with no case yet: (seed, figure, thesis value, reason).
PENDING: tuple[tuple[str, str, str, str], ...] = (
    ("001", "The attitude loop's own α: the electric mode's steady offset (Fig. 6.7) and the α growth during "
     "the chemical burn (Fig. 6.3); the STK cross-checks (App. B)", "4.715°; ΔΩ −1.136° / −8.394°",
     "not run as figures: the RAAN rows above hold α constant (the orbit fidelity), and the drift comes from "
     "the thesis's PD loop, whose gains are not given (seed extract 001 §8 item 4). The 6-DOF fidelity flies "
     "it closed loop: `cubesat-bench run scenarios/seed001_raan_chemical.toml --set run.fidelity=6dof` "
     "(the 4.1e-3 N m bias torque of the centre-of-mass offset beats the 1e-3 N m wheels: α grows to about "
     "15° in 5 s, F_h,true = 0.247 N, Eq. 3.4 ends at +0.65 %). The STK 10 N case needs STK's fuel "
     "settings (extract §8 item 16)."),
    ("002", "Table 3.5 (controlled angle of attack, 3555 s)", "3555 s",
     "not yet run: the thesis's altitude-hold α loop is not in the bundled flight software; "
     "seed extract 002 §7.2 shows the printed gain and limits do not give 3555 s anyway."),
    ("002", "Table 3.6 (thrust-matching impulse)", "7.85e-13 / 1.44e-14 kN·s",
     "not reproducible: seed extract 002 §7.1 item 11 finds the documented model needs about 12 orders "
     "of magnitude more impulse; not a validation target."),
)


# ------------------------------------------------------------------------------ running

def run_case(case: Case, out_root: Path) -> CaseResult:
    from bench.run.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario

    res = CaseResult(case)
    out = Path(out_root) / case.name
    try:
        scn = load_scenario(REPO / case.scenario, list(case.overrides))
        if case.driver == "run":
            summary = run_scenario(scn, RunOptions(out_dir=out, quiet=True, report=False))
            if summary.get("end_reason") == "reentry":
                summary.setdefault("metrics", {})["fall_time_s"] = fall_time_s(summary)
            if case.steady_from_s is not None:
                summary.setdefault("metrics", {}).update(steady_figures(out, case.steady_from_s))
            if case.raan_burn:
                summary.setdefault("metrics", {}).update(raan_thrust_figures(out))
            if case.mission:
                summary.setdefault("metrics", {}).update(mission_figures(out))
            (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
        elif case.driver == "open_loop_burn":
            summary = run_open_loop_burn(scn, out, stop_energy_m2ps2=seed000_phase2_energy_m2ps2())
        else:
            raise ValueError(f"unknown driver {case.driver!r}")
    except Exception as err:  # noqa: BLE001 - a failed case is reported, the others still run
        res.error = repr(err)
        return res
    res.metrics = dict(summary.get("metrics", {}))
    res.end_reason = summary.get("end_reason", "")
    res.sim_time_s = float(summary.get("sim_time_s", math.nan))
    res.wall_time_s = float(summary.get("wall_time_s", math.nan))
    return res


def _fmt(x: float, digits: int = 6) -> str:
    if not math.isfinite(x):
        return "—"
    return f"{x:.{digits}g}" if abs(x) < 1e6 else f"{x:.0f}"


def write_doc(results: list[CaseResult], doc: Path, out_root: str, notes: dict | None = None) -> None:
    """docs/validation.md from the results (every number from the listed command)."""
    notes = notes or {}
    lines = ["# Validation against the seed theses", "",
             f"Written by `make validate` (`{VALIDATE_CMD} --out out/validation --doc "
             "docs/validation.md`, module `bench/validation/validate.py`). Every bench value below comes from "
             "the command on its row, run on this checkout; each run's files are in its "
             "`--out` folder. The tolerances are those of the reproduction issue; "
             "tests/regression/ asserts them on single rows and short slices.", ""]
    by_seed: dict[str, list[CaseResult]] = {}
    for r in results:
        by_seed.setdefault(r.case.seed, []).append(r)
    titles = {"000": "Seed 000 — Martínez Baquero 2015, orbital life extension at 210 km",
              "001": "Seed 001 — Watson 2019, attitude errors and micropropulsion thrust determination",
              "002": "Seed 002 — Bickett 2019, lifting surfaces in VLEO"}
    for seed in sorted(set(by_seed) | {p[0] for p in PENDING}):
        lines += [f"## {titles.get(seed, 'Seed ' + seed)}", ""]
        rs = by_seed.get(seed, [])
        if rs:
            lines += ["| figure | thesis | bench | difference | tolerance | within | wall (s) | command |",
                      "|---|---|---|---|---|---|---|---|"]
            for r in rs:
                for f in r.case.figures:
                    v = float(r.metrics.get(f.metric, math.nan))
                    ok = f.within(v)
                    if r.error:
                        bench, diff, mark = f"failed: {r.error}", "—", "no"
                    else:
                        bench = f"{_fmt(v * f.scale)} {f.unit}".strip()
                        d = v - f.thesis
                        d = 0.0 if abs(d) < 1e-9 * max(1.0, abs(f.thesis)) else d
                        rel = d / abs(f.thesis) * 100 if f.thesis else math.nan
                        diff = "—" if f.bound or not math.isfinite(f.thesis) else \
                            f"{d * f.scale:+.4g} {f.unit} ({rel:+.2f} %)".replace("  ", " ")
                        mark = {True: "yes", False: "**no**", None: "—"}[ok]
                    thesis = f"{_fmt(f.thesis * f.scale)} {f.unit}" if math.isfinite(f.thesis) else BEYOND
                    lines.append(f"| {f.label} | {thesis} | {bench} | {diff} | "
                                 f"{f.tolerance_text()} | {mark} | {r.wall_time_s:.1f} | "
                                 f"`{r.case.command(out_root)}` |")
            lines.append("")
        for text in notes.get(seed, ()):
            lines += [text, ""]
        pend = [p for p in PENDING if p[0] == seed]
        if pend:
            lines += ["Not yet reproduced:", ""]
            for _, what, value, why in pend:
                lines.append(f"- **{what}** (thesis: {value}) — {why.format(**notes.get('_fmt', {}))}")
            lines.append("")
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text("\n".join(lines))


SEED_NOTES = {
    "001": [
        "How the bench flies it: `scenarios/seed001_raan_chemical.toml` (10 Hz) and "
        "`scenarios/seed001_raan_electric.toml` (1 Hz, the thesis's step) on the orbit fidelity with "
        "`spacecraft/seed001_apex.toml` (5.0 kg, the thesis's centre of mass and inertia, thruster along body "
        "+x, which the velocity-aligned attitude puts on the orbit normal: the thesis's A_ideal), the thesis's "
        "world (J2 only about the GCRF pole, static exponential atmosphere, SRP, cylindrical shadow), ideal "
        "1 Hz GPS. The bundled flight software plans the burn on its orbit EKF (J2 only too, "
        "`fsw.gains.ekf.zonal_degree = 2`), fires when its estimated thrust axis is within 2° of ĥ, and "
        "estimates the thrust each second from the RAAN change with the J2 correction (Eq. 3.4, current "
        "osculating r, h, i). The error is against the orbit-normal component of the thrust the plant "
        "applied (`bench.outputs.metrics.seed001_thrust_figures`, in every run's summary: `thrust_error_final_pct`, "
        "`thrust_error_peak_pct`, `thrust_error_peak_time_s`), from 1 s after thrust-on.",
        "The pointing error α (the angle between where the flight software believes the thrust points and "
        "where it points, about r̂) is a thruster misalignment unknown to the flight software, "
        "`actuators.thruster.misalignment_deg = α` (thrust in LVLH F [0, sin α, cos α], Eq. 5.9); its burn "
        "gate opens and the thrust leaves α off ĥ. The EKF's burn process noise "
        "(`fsw.gains.ekf.burn_q_frac = 2`) lets it follow the perfect GPS through a burn whose direction it "
        "does not know. Attitude knowledge: noise-free magnetometer and Sun sensors stand for the thesis's "
        "true attitude and noise-free QUEST (the thesis found them \"nearly identical\"; the flight software "
        "has no truth channel), the seed001_noisy / seed001 parameter sets for its noisy QUEST. The bench "
        "applies the thrust along the true attitude, so knowledge enters only through the burn gate and the "
        "EKF's thrust model and the noisy rows equal the noise-free ones to 0.001 %; the thesis propagated "
        "its orbit with the estimated attitude (extract §8 item 13), the likely source of its ±3 %.",
        "Electric mode at θ = 90°: reproduced within 1.1 percentage points for every α (54.6–56.8 % against "
        "55.66–57.62 %, rising with α as in the thesis); the peak is flat (within 0.1 point over 700–760 s) "
        "and the bench centres the burn exactly on 90° (the thesis's start state, θ_i = 44.0°, is 2.5° late), "
        "so its time is 727–750 s against 705 s, as the extract's independent integration (734 s).",
        "Chemical mode, not reproduced: Eq. 3.4 ends at +0.29 to +0.40 % for every α and knowledge against the "
        "thesis's 0.14 %. Eq. 3.4 on the plant's true states gives +0.32 %, independent of α, and seed "
        "extract 001 §9's independent Gauss-VOP integration +0.318 %: the thesis's own formula in its own "
        "world does not reach 0.14 %. Suspects (extract §8): the thesis's attitude drift during the burn "
        "(item 4), its orbit propagated along the estimated attitude (item 13), an unstated mass. The peak "
        "rows are the first estimates (1–1.5 s after thrust-on, the RAAN change still tiny). The bench's "
        "coast-referenced estimate (`firmware_sim.thrust.raan_thrust_coast_referenced`, J2 drift from a "
        "coasting copy of the onboard model) meets the thesis's bound: +0.02 % (tests/regression/"
        "test_seed001_raan.py).",
        "Electric mode at θ = 180°, not reproduced: the Eq. 3.4 denominator cos θ_i − cos θ_f vanishes at the "
        "end of a burn centred on the node (extract §8 item 14), and the estimate diverges there; the error "
        "stays within ±25 % only for the first 540 s (−39.5 % half-way). The thesis's ±25 % must come from a "
        "shorter window or a different handling.",
        "Spin-up (Tables 6.1/6.2) on `scenarios/seed001_spinup.toml`: 6-DOF (MuJoCo) with the thesis's full "
        "inertia and centre of mass, the thruster on the −x panel offset along +z, gravity-gradient, drag and "
        "SRP torques. The flight software fires with its thrust axis on ĥ and its wheels keeping the body "
        "turning about the torque axis only (`firmware_sim.manoeuvre.spinup_hold_torque`), so Eq. 3.9 on "
        "the momentum about that axis, â·(J ω + h_w), holds; the lever includes the centre-of-mass offset. "
        "From 0.05 m the chemical spin-up passes the gyro's range (±0.328 rad/s, DBC GYRO i16 × 1e-5) "
        "within the burn; the estimate then uses the unsaturated part. Offset 0 is not reproduced: the "
        "bench's −0.06 % (chemical) matches the extract's idealised rigid body (−0.071 %, §9), not the "
        "table's −0.57 %, which needs the thesis's unstated controller and disturbances (extract §9). "
        "In the electric mode the bench's error grows where the lever passes through the centre of mass "
        "(0.01–0.04 m: ℓ = |z − z_CM| down to 3.7 mm, where the drag, SRP and gravity-gradient torques count), "
        "while the thesis's errors fall steadily with the offset: its ℓ seems to grow with the offset from "
        "the start (offset + |z_CM|, the thruster on the far side of the centre of mass), which the extract "
        "lists as ambiguous (§5.4): with the thruster at z = −0.02 m (ℓ = 36.6 mm) the electric spin-up "
        "gives −0.13 %, within 0.3 points of the 0.02 m row.",
        "Beyond the thesis (rows `seed001_beyond_*`): the same burns with a flight-like GPS (dual-frequency "
        "class, 1.5 m) and IMU (ADIS16505 class), and the thrust from the accelerometer and from an "
        "along-track burn's energy change, each with the 1σ budget its estimator propagates from the "
        "data-sheet errors. Chemical mode: the accelerometer gives the thrust within about 0.1 % (its "
        "bias sets the error; the budget's 0.02 % misses the turn-on bias), the coast-referenced RAAN "
        "burn within 0.1 % (1σ 1.5 %), the along-track burn within 6 % (1σ 9 %). Electric mode: the "
        "coast-referenced RAAN burn gives −2.5 % (1σ 2.6 %); the accelerometer's bias (about 1e-5 m/s² "
        "against a 5e-5 m/s² signal) and, for the along-track burn, the drag the onboard model misses (about "
        "4 % of the thrust at 409 km: the flight software's drag area and density are seed 000's) give −8 to "
        "−16 %. So: characterise a chemical thruster with the accelerometer, an electric one with a RAAN "
        "burn centred on θ = 90° and the coast-referenced estimate; an along-track burn only where the drag "
        "is known to a small fraction of the thrust.",
    ],
    "002": [
        "How the bench flies it: `scenarios/seed002_lift.toml` on the orbit fidelity with "
        "`spacecraft/seed002_wing.toml` (1 kg, a 72-facet specular prism about the pitch axis giving the "
        "thesis's constant body drag C_D0 A = 0.8 × 0.0288 m², and a 0.0648 m² two-sided specular wing), "
        "the seed-002 atmosphere on spherical altitude, J2 about GCRF z, no co-rotating atmosphere, "
        "hyperthermal plate coefficients, dt = 1 s; the angle of attack is the pitch pointing error "
        "`attitude.pointing_error_rsw_deg = [0, 0, -α]`. The fall time is the run's `sim_time_s` when it "
        "ends on reentry below 50 km (summary.json `end_reason = \"reentry\"`; `metrics.fall_time_s`, "
        "added by validate), a whole number of steps as the thesis counts it.",
        "Where a row is outside 1 %: the bench applies the wing's force along the plate normal, so lift is "
        "normal to the velocity; the thesis applies lift along the local vertical (seed extract 002 §2.7, "
        "§7.1 item 8). When the orbit steepens in the last minutes of the fall the two differ, and the "
        "bench's times are longer, more so at high α. With the thesis's radial lift and the same models, "
        "`pytest tests/regression/test_seed002_fall_time.py` reproduces every row of Table 3.3 within 5 s "
        "and the dt = 10, 5, 0.5 s rows of Table 3.1 exactly, and with lift normal to the velocity the same "
        "independent integration agrees with the bench within 5 s at α = 0, 10 and 25° "
        "(`pytest tests/regression/test_seed002_bench.py`): the models are the thesis's, the lift direction "
        "is not.",
    ],
    "000": [
        "Phase I is flown by the bundled flight software (`scenarios/seed000_phase1.toml`, direct/orbit mode, "
        "1 s ticks, SGR-05U GPS at 1 Hz and the orbit EKF): the energy controller of Eq. 10 with the thruster "
        "against the velocity (`fsw.gains.energy.direction = -1`, a 180° pointing error about the orbit normal "
        "held by the external attitude unit) lowers the energy towards that of the Phase II start (the B5.3 "
        "elements, `[fsw.target]`); far above it the law saturates at T_max = 0.175 mN, the thesis's full "
        "thrust, and the run ends when the orbit's J2–J6 energy is down to the target "
        "(`run.stop_on_target_energy`). Models: the shipped seed-000 density table on spherical altitude, "
        "C_d S = 0.022 m², J2–J6 about the GCRF pole, from 414 km circular at 51.64°. The case "
        "seed000_phase1_open_loop flies the same deorbit open loop on the plant "
        "(`bench.validation.validate.run_open_loop_burn`, thruster held at T_max), an independent check of the loop.",
        "Phase II: `scenarios/seed000_phase2.toml` in direct/orbit mode, 10 Hz, SGR-05U GPS at 1 Hz, the orbit "
        "EKF and the energy controller, until the propellant is gone; its quiet ticks run as compiled express "
        "ticks (`bench.run.express`, bit-identical to the Python path and to a shortened hil run, "
        "tests/integration/test_express.py), about 13 minutes for the mission. The steady figures are over the "
        "whole mission after the first half orbit (`bench.validation.validate.steady_figures(out, 2700.0)`); perigee and "
        "apogee are the lowest and highest altitude over the first and the last orbit (the thesis's "
        "apogee–perigee band; from the osculating elements averaged over an orbit the changes are +5.1 / "
        "−5.1 km, `perigee_change_elements_km` in the case's metrics). The density model and the gain are part "
        "of the result: the shipped 1-D table calibrated to the thesis's drag range, and C = 6e5 on ΔE/|E_t| "
        "(the printed C = 40 cannot hold the orbit, seed extract 000 §5); on the first orbit "
        "`--set fsw.gains.energy.c=8.0e5` gives −12.9 / 16.7 m²/s² (mean / RMS) and `c=5.2e5` −23.6 / 26.0: "
        "the mean scales as 1/C.",
        "The EKF's position error was 2.09 m on the first orbit (against 1.19 m) while the onboard Earth "
        "orientation was IAU 1976 precession with four nutation terms: that model is off the plant's "
        "IAU 2006/2000A by 0.03–0.06″, 1–2 m at orbit radius, a bias every GPS fix carried into the filter. "
        "The onboard frames now use IAU 2006/2000A through ERFA (as flight code on the SOFA library does, "
        "firmware_sim/onboard/frames.py), and the error is 0.98 m on the first orbit and 0.95 m over the "
        "mission.",
    ],
}

BEYOND_NOTES = {
    "000": [
        "Beyond the thesis (cases seed000_6dof_*): one day of the Phase II "
        "mission, `scenarios/seed000_phase2_6dof.toml`, in the `6dof` fidelity with the real attitude "
        "loop: the flight software points the thruster along its EKF velocity with the wheels, dumps their "
        "momentum with the magnetorquers and thrusts only within 10° of its target; the plant turns the "
        "body under the aerodynamic, gravity-gradient, magnetorquer and thrust torques. "
        "`spacecraft/seed000_3u.toml` alone is not weathercock-stable (its single specular plate pushes "
        "along the body axis at any incidence: neutral), so the scenario adds four small diffuse tabs "
        "behind the centre of mass (its header gives their stiffness). The twin is the same file on the "
        "orbit fidelity with the attitude given (velocity-aligned, the flight software's roll, held by an "
        "external unit as in `scenarios/seed000_phase2.toml`). \"What the "
        "attitude loop costs\" is the 6dof figure minus the twin's (`bench.validation.validate.attitude_loop_cost`); "
        "both fly the same Eq. 10 law on the same EKF with the same tabs, so the loop costs only through "
        "its pointing error. Against the thesis's model (the first day of `scenarios/seed000_phase2.toml`: "
        "attitude held by an external unit, no tabs) the difference is mostly the tabs' drag; `pytest tests/regression/test_seed000_6dof.py` checks 40 min (energy error "
        "within 1.5× the quasi-steady error of Eq. 10 at the perigee drag peak, pointing inside the 10° "
        "limit) and, marked slow, the cost over 2 h.",
    ],
    "002": [
        "Beyond the thesis (cases seed002_6dof_*): `scenarios/seed002_lift_6dof.toml` flies the wing on a "
        "rigid body (`spacecraft/seed002_wing_6dof.toml`: 1 kg, a 24 × 12 × 36 cm box, the 0.0648 m² of "
        "wing as two rear panels 9 cm behind the centre of mass) with Sentman's diffuse model on every "
        "face (accommodation 0.93, 300 K wall), NRLMSIS 2.1 (F10.7 = 150, Ap = 15), the co-rotating "
        "atmosphere and every aerodynamic torque, from the Table 3.2 orbit. No attitude controller: the "
        "body starts at α = 25° at rest in the orbit frame and is then free. The held-attitude twins "
        "(`bench.validation.validate.seed002_held_attitude`) fly the same models on the orbit fidelity at α = 0° and "
        "25°, as the thesis assumes its attitude \"always as commanded\". The rear panels make α = 0 a "
        "stable trim: the free body swings about it (no tumbling), its amplitude shrinking as the air "
        "thickens; a diffuse wing's lift-to-drag ratio is far below the specular cot α, so incidence "
        "costs more drag than its lift gives back and the fall is shortest when α is held at 25°. "
        "`pytest tests/regression/test_seed002_6dof.py` checks the held α = 0 fall against an independent "
        "point mass (Sentman's closed form, pymsis), the free swing's period against the closed-form wing "
        "moment, and the trim.",
    ],
}


def _load_previous(out_root: Path) -> tuple[dict[str, CaseResult], dict]:
    """Results of an earlier `validate` in the same folder (validation.json), by case name."""
    path = Path(out_root) / "validation.json"
    if not path.exists():
        return {}, {}
    data = json.loads(path.read_text())
    by_name = {c.name: c for c in CASES}
    prev = {}
    for d in data.get("cases", []):
        case = by_name.get(d["case"])
        if case is not None:
            prev[case.name] = CaseResult(case, d.get("metrics", {}), d.get("end_reason", ""),
                                         float(d.get("sim_time_s", math.nan)),
                                         float(d.get("wall_time_s", math.nan)), d.get("error", ""))
    return prev, data.get("phase2_cost", {})


def validate(out_root: Path, doc: Path | None, only: str | None = None, quiet: bool = False,
             doc_only: bool = False) -> list[CaseResult]:
    """Run the cases (all, or those starting with `only`), keep the results of earlier
    runs in the same folder for the others, write validation.json and the document.
    `doc_only`: run nothing, rebuild the document from validation.json."""
    out_root = Path(out_root)
    prev, cost = _load_previous(out_root)
    cases = [] if doc_only else [c for c in CASES if only is None or c.name.startswith(only)]
    for c in cases:
        t0 = time.perf_counter()
        r = run_case(c, out_root)
        prev[c.name] = r
        if not quiet:
            figs = ", ".join(f"{f.metric} = {r.metrics.get(f.metric, math.nan):.6g}" for f in c.figures)
            print(f"{c.name}: {r.end_reason or r.error} ({time.perf_counter() - t0:.1f} s): {figs}", flush=True)
    _add_attitude_cost(prev)
    results = [prev[c.name] for c in CASES if c.name in prev]
    out_root.mkdir(parents=True, exist_ok=True)
    (out_root / "validation.json").write_text(json.dumps({"phase2_cost": cost, "cases": [
        {"case": r.case.name, "command": r.case.command(str(out_root)), "end_reason": r.end_reason,
         "error": r.error, "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s, "metrics": r.metrics,
         "figures": [{"label": f.label, "metric": f.metric, "thesis": f.thesis,
                      "bench": r.metrics.get(f.metric, math.nan),
                      "within": f.within(float(r.metrics.get(f.metric, math.nan)))} for f in r.case.figures]}
        for r in results]}, indent=1, default=float))
    if doc is not None:
        notes = {seed: [*SEED_NOTES.get(seed, ()), *BEYOND_NOTES.get(seed, ())]
                 for seed in {*SEED_NOTES, *BEYOND_NOTES}}
        notes["_fmt"] = cost
        write_doc(results, Path(doc), str(out_root), notes)
    return results


# ------------------------------------------------------------------------------ CLI

def add_parser(sub) -> argparse.ArgumentParser:
    """`cubesat-bench validate`: run the seed reproductions and write the validation document."""
    p = sub.add_parser("validate", help="run the seed-thesis reproductions and write docs/validation.md")
    p.add_argument("--out", default="out/validation", help="folder for the runs (one sub-folder per case)")
    p.add_argument("--doc", default=None, help="write the validation document here (e.g. docs/validation.md)")
    p.add_argument("--only", default=None, metavar="NAME", help="only the cases whose name starts with NAME")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--doc-only", action="store_true",
                   help="run nothing: rebuild the document from the folder's validation.json")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cli)
    return p


def _cli(args) -> int:
    if args.list:
        for c in CASES:
            print(f"{c.name:24s} {c.command(args.out)}")
        return 0
    results = validate(Path(args.out), Path(args.doc) if args.doc else None, args.only, args.quiet,
                       doc_only=args.doc_only)
    bad = [r.case.name for r in results if r.error]
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="cubesat-bench")
    sub = ap.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = ap.parse_args(["validate", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
