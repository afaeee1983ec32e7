"""docs/validation.md from the results: the tables, and the notes written beside each seed's rows."""

from __future__ import annotations

import math
import re
from pathlib import Path


from bench.validation.cases import (BEYOND, BEYOND_KIND, CALIBRATED, CASES, CROSS_CHECK, PENDING, REPRODUCED,
                                    SENSITIVITY, VALIDATE_CMD, CaseResult)

# a number in a note: {case/metric:format} or {case/metric*scale:format}, from that case's run
_REF = re.compile(r"\{([A-Za-z0-9_.]+)/([A-Za-z0-9_]+)(?:\*([0-9.eE+-]+))?(?::([^{}]*))?\}")


NOT_RUN = "not run"


def fill_numbers(text: str, by_name: dict[str, CaseResult]) -> str:
    """A note with every {case/metric[*scale][:fmt]} replaced by that run's value (or
    "(not run)"): the notes quote no number typed by hand."""
    def one(m: re.Match) -> str:
        r = by_name.get(m.group(1))
        values = {} if r is None or r.error else {**r.metrics, "wall_time_s": r.wall_time_s,
                                                   "sim_time_s": r.sim_time_s}
        if m.group(2) not in values:
            return f"(not run: {m.group(1)})"
        v = float(values[m.group(2)]) * float(m.group(3) or 1.0)
        return format(v, m.group(4) or ".4g").replace("-", "−")
    return _REF.sub(one, text)


def _fmt(x: float, digits: int = 6) -> str:
    if not math.isfinite(x):
        return "—"
    return f"{x:.{digits}g}" if abs(x) < 1e6 else f"{x:.0f}"


def _counts(results: list[CaseResult], kind: str) -> tuple[int, int]:
    rows = [f.within(float(r.metrics.get(f.metric, math.nan))) if not r.error else False
            for r in results for f in r.case.figures if f.kind == kind]
    return sum(1 for w in rows if w), len(rows)


def headline(results: list[CaseResult]) -> list[str]:
    """The counts a reader sees first: reproduced rows only; the others apart."""
    by_seed: dict[str, list[CaseResult]] = {}
    for r in results:
        by_seed.setdefault(r.case.seed, []).append(r)
    ok, n = _counts(results, REPRODUCED)
    per = ", ".join(f"seed {s}: {_counts(rs, REPRODUCED)[0]} of {_counts(rs, REPRODUCED)[1]}"
                    for s, rs in sorted(by_seed.items()))
    c_ok, c_n = _counts(results, CALIBRATED)
    x_ok, x_n = _counts(results, CROSS_CHECK)
    run = {r.case.name for r in results}
    missing = [c for c in CASES if c.name not in run]
    not_run = (f" **{len(missing)} cases ({sum(len(c.figures) for c in missing)} rows) have not been run on "
               "this checkout yet** and are listed as such below: `make validate` runs them "
               f"({', '.join(c.name for c in missing)})." if missing else "")
    return [f"**Reproduced figures within their tolerance: {ok} of {n}** ({per}). A reproduced row takes the "
            "thesis's inputs and gives the thesis's figure with no bench parameter fitted to that figure. "
            f"Not counted: {c_n} calibrated rows ({c_ok} within), where a parameter was fitted to the figure "
            f"(each names it); {x_n} cross-checks ({x_ok} within), the same physics flown another way; "
            "sensitivity and beyond-the-thesis rows, which have no thesis value." + not_run, ""]


def write_doc(results: list[CaseResult], doc: Path, out_root: str, notes: dict | None = None,
              current_source_hash: str | None = None) -> None:
    """docs/validation.md from the results (every number from the listed command)."""
    notes = notes or {}
    by_name = {r.case.name: r for r in results}
    lines = ["# Validation against the seed theses", "",
             f"Written by `make validate` (`{VALIDATE_CMD} --out out/validation --doc "
             "docs/validation.md`, module `bench/validation/validate.py`). Every bench value below, in the "
             "tables and in the notes, comes from the command on its row; each run's files are in its `--out` "
             "folder, and the column *run on* gives the commit and the source hash it ran on. `make validate` "
             "reruns a case when its source hash (plant, sensors, protocols, flight software, runner, scenario "
             "loader, metrics, measures, spacecraft files), what it runs (scenario, overrides, driver) or its "
             "scenario hash differs from the checkout's, and reuses it otherwise; a row marked "
             "*stale* was run on other code than this checkout's. The data of this page is docs/validation.json; "
             "tests/regression/test_seed_rows.py asserts every row's bench value against it (whole cases when "
             "slow, each long case's fast slice in `make test`).", "",
             "Kinds: **reproduced** (thesis inputs in, thesis figure out, nothing fitted to it), **calibrated** "
             "(a bench parameter was fitted to this figure: the note under the table names it and the figure), "
             "**cross-check** (the same physics as another row, flown another way), **sensitivity** (one "
             "parameter moved, no thesis value), **beyond** (not in the thesis). Each tolerance gives its "
             "reason under the table.", ""]
    lines += headline(results)
    by_seed: dict[str, list[CaseResult]] = {}
    for c in CASES:    # in the cases' order; a case with no result yet gets an empty one, shown as not run
        by_seed.setdefault(c.seed, []).append(by_name.get(c.name) or CaseResult(c, error=NOT_RUN))
    titles = {"000": "Seed 000 — Martínez Baquero 2015, orbital life extension at 210 km",
              "001": "Seed 001 — Watson 2019, attitude errors and micropropulsion thrust determination",
              "002": "Seed 002 — Bickett 2019, lifting surfaces in VLEO"}
    for seed in sorted(set(by_seed) | {p[0] for p in PENDING}):
        lines += [f"## {titles.get(seed, 'Seed ' + seed)}", ""]
        rs = by_seed.get(seed, [])
        reasons: dict[str, str] = {}
        cals: dict[str, str] = {}
        if rs:
            lines += ["| figure | kind | thesis | bench | difference | tolerance | within | run on | wall (s) | "
                      "command |", "|---|---|---|---|---|---|---|---|---|---|"]
            for r in rs:
                stale = bool(current_source_hash) and bool(r.source_hash) and r.source_hash != current_source_hash
                run_on = (f"{r.commit[:12]}{'+mod' if r.commit.endswith('+modified') else ''} "
                          f"src {r.source_hash[:8]}" if r.commit else "unknown") + (" **stale**" if stale else "")
                for f in r.case.figures:
                    v = float(r.metrics.get(f.metric, math.nan))
                    ok = f.within(v)
                    kind = f.kind
                    if f.kind == CALIBRATED:
                        key = cals.setdefault(f.calibration, f"c{len(cals) + 1}")
                        kind = f"calibrated ({key})"
                    tol = f.tolerance_text()
                    if f.tol_reason:
                        tol += f" ({reasons.setdefault(f.tol_reason, f't{len(reasons) + 1}')})"
                    if r.error == NOT_RUN:
                        bench, diff, mark = "not run on this checkout yet", "—", "—"
                    elif r.error:
                        bench, diff, mark = f"failed: {r.error}", "—", "no"
                    elif f.undefined:
                        bench, diff, mark = f.undefined, "—", "**no**"
                    else:
                        bench = f"{_fmt(v * f.scale)} {f.unit}".strip()
                        d = v - f.thesis
                        d = 0.0 if abs(d) < 1e-9 * max(1.0, abs(f.thesis)) else d
                        rel = d / abs(f.thesis) * 100 if f.thesis else math.nan
                        diff = "—" if f.bound or not math.isfinite(f.thesis) else \
                            f"{d * f.scale:+.4g} {f.unit} ({rel:+.2f} %)".replace("  ", " ")
                        mark = {True: "yes", False: "**no**", None: "—"}[ok]
                    # a beyond row's bound is the bench's own (its tolerance column says it), no thesis value
                    thesis = f"{_fmt(f.thesis * f.scale)} {f.unit}" if math.isfinite(f.thesis) and \
                        f.kind != BEYOND_KIND else ("—" if f.kind == SENSITIVITY else BEYOND)
                    lines.append(f"| {f.label} | {kind} | {thesis} | {bench} | {diff} | {tol} | {mark} | "
                                 f"{run_on} | {_fmt(r.wall_time_s, 4)} | `{r.case.command(out_root)}` |")
            lines.append("")
            if cals:
                lines += ["Calibrations (the parameter fitted, and the figure it was fitted to):", ""]
                lines += [f"- ({k}) {text}" for text, k in cals.items()] + [""]
            if reasons:
                lines += ["Tolerances:", ""]
                lines += [f"- ({k}) {text}" for text, k in reasons.items()] + [""]
        for text in notes.get(seed, ()):
            lines += [fill_numbers(text, by_name), ""]
        pend = [p for p in PENDING if p[0] == seed]
        if pend:
            lines += ["Not yet reproduced:", ""]
            for _, what, value, why in pend:
                lines.append(f"- **{what}** (thesis: {value}) — {fill_numbers(why, by_name)}")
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
        "EKF's thrust model and the noisy rows nearly equal the noise-free ones (final error at α = 0°: "
        "{seed001_chem_u90_a00_noisy/thrust_error_final_pct:.4f} % noisy, "
        "{seed001_chem_u90_a00_ideal/thrust_error_final_pct:.4f} % noise-free); the thesis propagated "
        "its orbit with the estimated attitude (extract §8 item 13), the likely source of its ±3 %.",
        "Electric mode at θ = 90°: the peak error is {seed001_elec_u90_a00_ideal/thrust_error_peak_pct:.2f} % "
        "at α = 0° and {seed001_elec_u90_a15_ideal/thrust_error_peak_pct:.2f} % at α = 15° against the "
        "thesis's 55.66 and 57.62 %, rising with α as in the thesis; the peak is flat (the thesis: within 0.1 "
        "point over 700–760 s) and the bench centres the burn exactly on 90° (the thesis's start state, "
        "θ_i = 44.0°, is 2.5° late), so its time is {seed001_elec_u90_a00_ideal/thrust_error_peak_time_s:.0f} s "
        "at α = 0° and {seed001_elec_u90_a15_ideal/thrust_error_peak_time_s:.0f} s at α = 15° against 705 s; "
        "the extract's independent integration gives 734 s.",
        "Chemical mode, not reproduced: Eq. 3.4 ends at "
        "{seed001_chem_u90_a00_ideal/thrust_error_final_pct:+.2f} % (α = 0°), "
        "{seed001_chem_u90_a05_ideal/thrust_error_final_pct:+.2f} % (5°), "
        "{seed001_chem_u90_a10_ideal/thrust_error_final_pct:+.2f} % (10°) and "
        "{seed001_chem_u90_a15_ideal/thrust_error_final_pct:+.2f} % (15°) against the thesis's 0.14 %, and "
        "seed extract 001 §9's independent Gauss-VOP integration gives +0.318 %: the thesis's own formula in "
        "its own world does not reach 0.14 %. Suspects (extract §8): the thesis's attitude drift during the burn "
        "(item 4), its orbit propagated along the estimated attitude (item 13), an unstated mass. The peak "
        "rows are the first estimates (the first seconds after thrust-on, the RAAN change still tiny). The "
        "bench's coast-referenced estimate (`firmware_sim.thrust.raan_thrust_coast_referenced`, J2 drift from "
        "a coasting copy of the onboard model) meets the thesis's bound in the same runs: "
        "{seed001_chem_u90_a00_ideal/thrust_error_final_raan_coast_pct:+.3f} % at α = 0° "
        "(`thrust_error_final_raan_coast_pct` in the case's metrics; tests/regression/test_seed001_raan.py).",
        "Electric mode at θ = 180°, not reproduced: the Eq. 3.4 denominator cos θ_i − cos θ_f vanishes at the "
        "end of a burn centred on the node (extract §8 item 14), so the estimate over the whole burn has no "
        "value (its rows say so instead of printing the diverging number); over the first half of the burn "
        "the largest error is {seed001_elec_u180_a00_ideal/thrust_error_absmax_first_half_pct:.1f} % "
        "(α = 0°), outside ±25 %. The thesis's ±25 % must come from a shorter window or a different handling.",
        "Spin-up (Tables 6.1/6.2) on `scenarios/seed001_spinup.toml`: 6-DOF (MuJoCo) with the thesis's full "
        "inertia and centre of mass, the thruster on the −x panel offset along +z, gravity-gradient, drag and "
        "SRP torques. The flight software fires with its thrust axis on ĥ and its wheels keeping the body "
        "turning about the torque axis only (`firmware_sim.manoeuvre.spinup_hold_torque`), so Eq. 3.9 on "
        "the momentum about that axis, â·(J ω + h_w), holds; the lever includes the centre-of-mass offset. "
        "From 0.05 m the chemical spin-up passes the gyro's range (±0.328 rad/s, DBC GYRO i16 × 1e-5) "
        "within the burn; the estimate then uses the unsaturated part. Offset 0 is not reproduced: the "
        "bench's {seed001_spinup_chem_o00/thrust_error_final_pct:.3f} % (chemical) is near the extract's "
        "idealised rigid body (−0.071 %, §9), not the table's −0.57 %, which needs the thesis's unstated "
        "controller and disturbances (extract §9). The tables' values are small (0.004–0.57 %), so each row's "
        "band is half its value (the scatter of the tables' own neighbouring rows), and most rows fall outside "
        "it: the bench reproduces the size of these errors (hundredths to tenths of a percent), not the "
        "tables' digits. "
        "In the electric mode the bench's error grows where the lever passes through the centre of mass "
        "(0.01–0.04 m: ℓ = |z − z_CM| down to 3.7 mm, where the drag, SRP and gravity-gradient torques count), "
        "while the thesis's errors fall steadily with the offset: its ℓ seems to grow with the offset from "
        "the start (offset + |z_CM|, the thruster on the far side of the centre of mass), which the extract "
        "lists as ambiguous (§5.4): with the thruster at z = −0.02 m (ℓ = 36.6 mm) the electric spin-up "
        "gives {seed001_spinup_elec_om02/thrust_error_final_pct:.3f} % (case seed001_spinup_elec_om02) "
        "against the 0.02 m row's {seed001_spinup_elec_o02/thrust_error_final_pct:.3f} % and the thesis's "
        "−0.0277 %.",
        "Beyond the thesis (rows `seed001_beyond_*`): the same burns with a flight-like GPS (dual-frequency "
        "class, 1.5 m) and IMU (ADIS16505 class), and the thrust from the accelerometer and from an "
        "along-track burn's energy change, each with the 1σ budget its estimator propagates from the "
        "data-sheet errors. Chemical mode: the accelerometer gives the thrust to "
        "{seed001_beyond_chem_raan/thrust_error_final_accel_pct:+.2f} % (its bias sets the error; the "
        "budget's 1σ {seed001_beyond_chem_raan/thrust_sigma_final_accel_pct:.2f} % misses the turn-on bias), "
        "the coast-referenced RAAN burn to {seed001_beyond_chem_raan/thrust_error_final_raan_coast_pct:+.2f} % "
        "(1σ {seed001_beyond_chem_raan/thrust_sigma_final_raan_coast_pct:.1f} %), the along-track burn to "
        "{seed001_beyond_chem_along/thrust_error_final_along_pct:+.2f} % (1σ "
        "{seed001_beyond_chem_along/thrust_sigma_final_along_pct:.1f} %). Electric mode: the coast-referenced "
        "RAAN burn gives {seed001_beyond_elec_raan/thrust_error_final_raan_coast_pct:+.2f} % (1σ "
        "{seed001_beyond_elec_raan/thrust_sigma_final_raan_coast_pct:.1f} %); the accelerometer's bias and, "
        "for the along-track burn, the drag the onboard model misses (the flight software's drag area and "
        "density are seed 000's) give {seed001_beyond_elec_raan/thrust_error_final_accel_pct:+.1f} % "
        "(accelerometer) and {seed001_beyond_elec_along/thrust_error_final_along_pct:+.1f} % (along-track). "
        "So: characterise a chemical thruster with the accelerometer, an electric one with a RAAN "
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
        "Where a row is outside its band: the bench applies the wing's force along the plate normal, so lift is "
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
        "thrust. The flight software decides when the deorbit is done from its own estimate: when its EKF's "
        "J2–J6 energy is down to the target's (`fsw.end_on_target_energy`, checked every 10 s) it reports "
        "it and steps to sun_point, which stops the thrust, and the run ends on that report "
        "(end reason `fsw_target_reached`, run.duration_s supervising). Models: the shipped seed-000 density table on spherical altitude, "
        "C_d S = 0.022 m², J2–J6 about the GCRF pole, from 414 km circular at 51.64°. The case "
        "seed000_phase1_open_loop flies the same deorbit open loop on the plant "
        "(`bench.validation.measures.run_open_loop_burn`, thruster held at T_max), an independent check of the loop.",
        "Phase II: `scenarios/seed000_phase2.toml` in direct/orbit mode, 10 Hz, SGR-05U GPS at 1 Hz, the orbit "
        "EKF and the energy controller, until the propellant is gone; its quiet ticks run as compiled express "
        "ticks (`bench.run.express`, bit-identical to the Python path and to a shortened hil run, "
        "tests/integration/test_express.py): the mission took {seed000_phase2/wall_time_s*0.016666666666666666:.1f} "
        "minutes of wall time in this run. The steady figures are over the "
        "whole mission after the first half orbit (`bench.validation.measures.steady_figures(out, 2700.0)`); perigee and "
        "apogee are the lowest and highest altitude over the first and the last orbit (the thesis's "
        "apogee–perigee band); from the osculating elements averaged over an orbit the changes are "
        "{seed000_phase2/perigee_change_elements_km:+.1f} / {seed000_phase2/apogee_change_elements_km:+.1f} km "
        "(the rows below them): the apogee agrees with the thesis's −3 km under one definition at most, so "
        "the thesis's figure does not pin it. The density model and the gain are calibrations, and the rows "
        "they touch say so: the shipped 1-D table fitted to the thesis's drag range, and C = 6e5 on ΔE/|E_t| "
        "(the printed C = 40 cannot hold the orbit, seed extract 000 §5) fitted on the first orbit to the "
        "thesis's energy-error mean; the sensitivity rows show C = 8e5 giving "
        "{seed000_phase2_orbit1_c8e5/energy_error_mean_steady_m2ps2:.1f} / "
        "{seed000_phase2_orbit1_c8e5/energy_error_rms_steady_m2ps2:.1f} m²/s² (mean / RMS) and C = 5.2e5 "
        "{seed000_phase2_orbit1_c5.2e5/energy_error_mean_steady_m2ps2:.1f} / "
        "{seed000_phase2_orbit1_c5.2e5/energy_error_rms_steady_m2ps2:.1f}: the mean scales about as 1/C. The "
        "flight software's orbit model shares the truth's J2–J6, the density table's two points and C_d S, so "
        "the EKF rows test the filter, not a model mismatch; its process noise was fitted to the thesis's "
        "steady errors.",
        "The onboard Earth orientation is IAU 2006/2000A through ERFA (as flight code on the SOFA library "
        "does, firmware_sim/onboard/frames.py), the plant's own model: an IAU 1976 precession with four "
        "nutation terms is off it by 0.03–0.06″, 1–2 m at orbit radius, a bias every GPS fix would carry "
        "into the filter. The EKF's position error is {seed000_phase2_orbit1/ekf_pos_rms_steady_m:.2f} m on "
        "the first orbit and {seed000_phase2/ekf_pos_rms_steady_m:.2f} m over the mission (thesis 1.19 m).",
        "Phase I: the flown duration, ΔV and propellant rows are a cross-check, not a separate result: the "
        "law sits at T_max until the last tens of m²/s², so it is the open-loop deorbit's physics again "
        "({seed000_phase1/duration_days:.3f} d flown against {seed000_phase1_open_loop/duration_days:.3f} d "
        "open loop). What the flown case adds is its end: the flight software declared the target reached "
        "after {seed000_phase1/fsw_end_time_days:.3f} d with its estimate at "
        "{seed000_phase1/end_energy_error_est_m2ps2:+.1f} m²/s² from the target and a 1σ of "
        "{seed000_phase1/end_energy_sigma_m2ps2:.1f} m²/s² (`bench.validation.measures.phase_end_figures`); "
        "the truth was then {seed000_phase1/end_energy_error_truth_m2ps2:+.1f} m²/s² from it, "
        "{seed000_phase1/end_energy_error_truth_sigmas:+.2f}σ.",
        "Orbit filters (case seed000_orbit_filters, `bench.validation.measures.run_orbit_filter_comparison`): "
        "the EKF and the unscented filter (firmware_sim/orbit/ukf.py: filterpy's UnscentedKalmanFilter with "
        "Van der Merwe's sigma points, the EKF's model, Q_d and R) on the same SGR-05U fixes of one "
        "open-loop orbit from the Phase II start. Over the second half the position error RMS is "
        "{seed000_orbit_filters/ekf_pos_rms_m:.3f} m (EKF) and {seed000_orbit_filters/ukf_pos_rms_m:.3f} m "
        "(UKF), mean NEES {seed000_orbit_filters/ekf_nees_mean:.2f} and "
        "{seed000_orbit_filters/ukf_nees_mean:.2f} (6 for a consistent filter: both are conservative with "
        "the process noise fitted for the thrusting mission), at "
        "{seed000_orbit_filters/ekf_wall_per_step_us:.0f} and {seed000_orbit_filters/ukf_wall_per_step_us:.0f} "
        "µs a step. At GPS-sized covariances the orbit model is linear over the sigma points' spread, so the "
        "UKF buys nothing here; tests/unit/test_filterpy_reference.py checks the EKF and the MEKF step by "
        "step against filterpy's ExtendedKalmanFilter.",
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
        "attitude loop costs\" is the 6dof figure minus the twin's (`bench.validation.cases.attitude_loop_cost`); "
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
        "(`bench.validation.cases.seed002_held_attitude`) fly the same models on the orbit fidelity at α = 0° and "
        "25°, as the thesis assumes its attitude \"always as commanded\". The rear panels make α = 0 a "
        "stable trim: the free body swings about it (no tumbling), its amplitude shrinking as the air "
        "thickens; a diffuse wing's lift-to-drag ratio is far below the specular cot α, so incidence "
        "costs more drag than its lift gives back and the fall is shortest when α is held at 25°. "
        "`pytest tests/regression/test_seed002_6dof.py` checks the held α = 0 fall against an independent "
        "point mass (Sentman's closed form, pymsis), the free swing's period against the closed-form wing "
        "moment, and the trim.",
    ],
}


