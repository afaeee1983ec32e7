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

REPO = Path(__file__).resolve().parents[1]
CLI = "cubesat-bench"
# how the validation cases are run from a shell; "cubesat-bench validate" once the
# subcommand (add_parser below) is registered in bench/cli.py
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

    def command(self, out_root: str = "out/validation") -> str:
        if self.driver == "run" and self.steady_from_s is None and not self.raan_burn:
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
    """Seed thesis 002's "orbit time": the sim time at which the run ended on reentry
    below run.stop_on_reentry_altitude_km (a whole number of steps, as the thesis
    counts it); NaN when the run ended otherwise."""
    return float(summary["sim_time_s"]) if summary.get("end_reason") == "reentry" else math.nan


def seed000_phase2_energy_m2ps2() -> float:
    """Specific energy (J2-J6, seed thesis 000 Eq. 4) of the Phase II start, the B5.3
    elements of scenarios/seed000_phase2.toml: where Phase I ends."""
    from bench.build import initial_state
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


def raan_thrust_figures(out_dir: Path) -> dict:
    """Seed thesis 001's error metric for a RAAN burn (Eq. 6.1 of the thesis, seed
    extract 001 §5.3): percent error of the flight software's thrust estimate from the
    RAAN change (Eq. 3.4), against the true thrust's orbit-normal component
    F_h,true = mean over the burn of |F| (R_ib b_thruster) . h_hat, from the truth log.
    Errors are taken from 1 s after thrust-on (the thesis omits t = 0)."""
    import pandas as pd
    out_dir = Path(out_dir)
    truth = pd.read_parquet(out_dir / "truth.parquet")
    fsw = pd.read_parquet(out_dir / "fsw.parquet")
    cfg = json.loads((out_dir / "fsw_config.json").read_text())
    axis = np.asarray(cfg["thruster_axis_body"], float)
    on = truth["thrust_N_0"].to_numpy() > 0.0
    if not on.any():
        return {}
    q = truth.loc[on, ["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    r = truth.loc[on, ["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy()
    v = truth.loc[on, ["v_eci_mps_x", "v_eci_mps_y", "v_eci_mps_z"]].to_numpy()
    w, x, y, z = q.T
    # R(q) @ axis for Hamilton scalar-first q (body -> GCRF)
    rot = np.stack([
        (1 - 2 * (y * y + z * z)) * axis[0] + 2 * (x * y - w * z) * axis[1] + 2 * (x * z + w * y) * axis[2],
        2 * (x * y + w * z) * axis[0] + (1 - 2 * (x * x + z * z)) * axis[1] + 2 * (y * z - w * x) * axis[2],
        2 * (x * z - w * y) * axis[0] + 2 * (y * z + w * x) * axis[1] + (1 - 2 * (x * x + y * y)) * axis[2]], axis=1)
    h = np.cross(r, v)
    h /= np.linalg.norm(h, axis=1)[:, None]
    f_h_true = float(np.mean(truth.loc[on, "thrust_N_0"].to_numpy() * np.einsum("ij,ij->i", rot, h)))
    t_on = float(truth.loc[on, "t_s"].iloc[0])
    est = fsw.loc[fsw["thrust_est_raan_N"].notna() & (fsw["t_s"] >= t_on + 1.0), ["t_s", "thrust_est_raan_N"]]
    if est.empty:
        return {"thrust_h_true_N": f_h_true}
    err = (est["thrust_est_raan_N"].to_numpy() - f_h_true) / f_h_true * 100.0
    k = int(np.argmax(np.abs(err)))
    return {"thrust_h_true_N": f_h_true, "thrust_est_final_N": float(est["thrust_est_raan_N"].iloc[-1]),
            "thrust_error_final_pct": float(err[-1]), "thrust_error_peak_pct": float(err[k]),
            "thrust_error_peak_time_s": float(est["t_s"].iloc[k] - t_on)}


# ------------------------------------------------------------------------------ drivers

def run_open_loop_burn(scn, out_dir: Path, stop_energy_m2ps2: float | None = None,
                       energy_check_every: int = 10) -> dict:
    """Step the plant with the scenario's first planned burn held on (open loop) and
    write truth.parquet and summary.json like a run.

    Ends at the burn's end, on reentry (run.stop_on_reentry_altitude_km), when the
    propellant is used up, or when the orbit's specific energy (J2-J6) has come down
    to `stop_energy_m2ps2` (checked every `energy_check_every` ticks). Metrics:
    duration_days, delta_v_mps (the sum of thrust/mass over the ticks, as the runner
    books it), propellant_used_kg, altitude_final_km, energy_final_m2ps2."""
    import pandas as pd

    from bench.build import build_plant
    from plant import forces
    from plant.environment.gravity import specific_energy_zonal

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    burn = scn.fsw.burns[0]
    plant = build_plant(scn)
    dt = plant.dt_s
    n_ticks = int(round(scn.run.duration_s / dt))
    on_from = int(round(burn.start_s / dt))
    on_to = on_from + int(round(burn.duration_s / dt))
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
            plant.command_thruster(0, True, burn.thrust_N)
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


CASES: tuple[Case, ...] = tuple(_seed002_cases()) + (
    Case("seed000_phase1", "000", "scenarios/seed000_phase1.toml", (
        Figure("Phase I duration (§5.2.1)", "duration_days", 25.21, tol_rel=0.03, unit="d"),
        Figure("Phase I ΔV (§5.2.1)", "delta_v_mps", 96.25, tol_rel=0.03, unit="m/s"),
        Figure("Phase I propellant (§5.2.1)", "propellant_used_kg", 0.07780, tol_rel=0.03, scale=1e3, unit="g"),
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
    ), overrides=("run.duration_s=5400.0",), steady_from_s=2700.0),
    Case("seed001_raan_chemical_a0", "001", "scenarios/seed001_raan_chemical.toml", (
        Figure("RAAN burn, chemical 0.25 N × 5 s at u = 90°, α = 0°, final thrust error (§6.1.1.1: "
               "within 0.14 % for all α, true attitude)", "thrust_error_final_pct", 0.14, bound=True, unit="%"),
        Figure("same, largest error during the estimate", "thrust_error_peak_pct", 0.14, bound=True, unit="%"),
    ), raan_burn=True),
)

# Figures with no case yet: (seed, figure, thesis value, reason).
PENDING: tuple[tuple[str, str, str, str], ...] = (
    ("000", "Phase II over the whole mission: duration, ΔV, energy error mean/RMS, EKF RMS, nodal rate, "
     "perigee/apogee change",
     "57.83 d, 119.15 m/s, −19.86 / 25.98 m²/s², 1.19 m / 0.39 cm/s, −5.48 °/day, +6 / −3 km",
     "not yet run: scenarios/seed000_phase2.toml is ready, but the direct/orbit path costs about "
     "{phase2_us_per_tick} µs per 10 Hz tick with the flight software, i.e. about {phase2_hours} h of wall "
     "time for the 57.83-day mission; a compiled long-mission path is planned. The first orbit is "
     "above (case seed000_phase2_orbit1); tests/regression/test_seed000_phase2.py checks slices."),
    ("001", "RAAN manoeuvres at α = 5–15°, the electric mode (0.25 mN / 1500 s: peak 55.66 % at 705 s, "
     "θ = 90°; ±25 % at θ = 180°), noisy QUEST, spin-up Tables 6.1/6.2",
     "see seed extract 001 §6", "not yet run: the bundled flight software starts a burn only with its "
     "thrust axis within 2° of the burn direction, and in the orbit fidelity the attitude is given, not "
     "commanded, so α > 2° leaves the burn unfired; the electric case and the spin-up need the same and "
     "longer runs (scenarios not written yet)."),
    ("002", "Table 3.5 (controlled angle of attack, 3555 s)", "3555 s",
     "not yet run: the thesis's altitude-hold α loop is not in the bundled flight software; "
     "seed extract 002 §7.2 shows the printed gain and limits do not give 3555 s anyway."),
    ("002", "Table 3.6 (thrust-matching impulse)", "7.85e-13 / 1.44e-14 kN·s",
     "not reproducible: seed extract 002 §7.1 item 11 finds the documented model needs about 12 orders "
     "of magnitude more impulse; not a validation target."),
)


# ------------------------------------------------------------------------------ running

def run_case(case: Case, out_root: Path) -> CaseResult:
    from bench.runner import RunOptions, run_scenario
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
             "docs/validation.md`, module `bench/validate.py`). Every bench value below comes from "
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
                        diff = "—" if f.bound else f"{d * f.scale:+.4g} {f.unit} ({rel:+.2f} %)".replace("  ", " ")
                        mark = {True: "yes", False: "**no**", None: "—"}[ok]
                    lines.append(f"| {f.label} | {_fmt(f.thesis * f.scale)} {f.unit} | {bench} | {diff} | "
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
        "How the bench flies it: `scenarios/seed001_raan_chemical.toml` on the orbit fidelity with "
        "`spacecraft/seed001_apex.toml` (5.0 kg, the thesis's centre of mass and inertia, thruster along "
        "body +x, which the velocity-aligned attitude puts along the orbit normal), J2 only, ideal 1 Hz GPS. "
        "The flight software plans the burn on its orbit EKF, fires when its estimated thrust axis is within "
        "2° of ĥ, and estimates the thrust from the RAAN change with the J2 correction (thesis Eq. 3.4) each "
        "second; the error is against the orbit-normal component of the thrust the plant applied "
        "(`bench.validate.raan_thrust_figures`), from 1 s after thrust-on.",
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
        "Phase I runs open loop on the plant (`bench.validate.run_open_loop_burn`): the thruster held at "
        "0.175 mN with a 180° pointing error about the orbit normal (retrograde), from 414 km circular at "
        "51.64°, until the orbit's J2–J6 energy equals that of the Phase II start (the B5.3 elements), "
        "with the shipped seed-000 density table on spherical altitude and C_d S = 0.022 m². The bundled "
        "flight software cannot yet fly a retrograde burn in the orbit fidelity.",
        "Phase II slices: `scenarios/seed000_phase2.toml` in direct/orbit mode, 10 Hz, SGR-05U GPS at 1 Hz, "
        "the orbit EKF and the energy controller; the steady figures are over the second half of the first "
        "orbit (`bench.validate.steady_figures(out, 2700.0)` on the run's files), the thesis's over the "
        "whole mission (energy) or at its end (EKF), so these rows are indicative. The controller gain is "
        "part of the result: with `cubesat-bench run scenarios/seed000_phase2.toml --duration 5400 --set "
        "fsw.gains.energy.c=8.0e5` the second-half energy error is −12.93 / 16.66 m²/s² (mean / RMS), with "
        "`--set fsw.gains.energy.c=5.2e5` −23.61 / 26.03; the mean scales as 1/C, and the scenario's "
        "C = 6e5 gives the rows above (seed extract 000 §9 found about 8e5 with its own filter).",
        "EKF position RMS outside 25 %: 2.09 m against the thesis's 1.19 m. It does not follow the filter's "
        "process noise: `--set fsw.gains.energy.c=5.2e5` gives 2.090 m and 0.385 cm/s, adding `--set "
        "fsw.gains.ekf.q_sqrt=1.0e-4` gives 2.091 m and 0.299 cm/s. The cause is not found yet (a bias "
        "between the flight software's onboard models and the plant is the first suspect).",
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
    results = [prev[c.name] for c in CASES if c.name in prev]
    if doc is not None and (not cost or (only is None and not doc_only)):
        cost = _phase2_cost(out_root)
    out_root.mkdir(parents=True, exist_ok=True)
    (out_root / "validation.json").write_text(json.dumps({"phase2_cost": cost, "cases": [
        {"case": r.case.name, "command": r.case.command(str(out_root)), "end_reason": r.end_reason,
         "error": r.error, "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s, "metrics": r.metrics,
         "figures": [{"label": f.label, "metric": f.metric, "thesis": f.thesis,
                      "bench": r.metrics.get(f.metric, math.nan),
                      "within": f.within(float(r.metrics.get(f.metric, math.nan)))} for f in r.case.figures]}
        for r in results]}, indent=1, default=float))
    if doc is not None:
        notes = dict(SEED_NOTES)
        notes["_fmt"] = cost
        write_doc(results, Path(doc), str(out_root), notes)
    return results


def _phase2_cost(out_root: Path) -> dict:
    """Wall cost per tick of the Phase II scenario on the direct/orbit path, from a
    60 s slice (600 ticks) run here, and what that means for the 57.83-day mission."""
    from bench.runner import RunOptions, run_scenario
    from bench.scenario import load_scenario
    scn = load_scenario(REPO / "scenarios" / "seed000_phase2.toml")
    s = run_scenario(scn, RunOptions(out_dir=Path(out_root) / "seed000_phase2_cost", duration_s=60.0,
                                     quiet=True, report=False))
    us = s["wall_time_s"] / max(s["ticks"], 1) * 1e6
    return {"phase2_us_per_tick": f"{us:.0f}", "phase2_hours": f"{us * 1e-6 * 57.83 * 864000 / 3600:.0f}"}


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
