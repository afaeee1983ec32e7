"""The figures a validation case reads from its run (steady-state, mission, thrust), and the drivers that are not a run.

`run_open_loop_burn` steps the plant with the scenario's planned burn held on, for
seed thesis 000's open-loop Phase I rows; `run_orbit_filter_comparison` runs the orbit
EKF and the UKF on the same GPS fixes of an open-loop orbit.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from bench.validation.cases import REPO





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


def phase_end_figures(out_dir: Path) -> dict:
    """A phase ended by the flight software (fsw.end_on_target_energy), checked against
    the truth: at the first logged cycle that reports the target reached, the truth's
    specific energy (the run's gravity, truth.parquet) minus the target's (J2-J6, seed
    thesis 000 Eq. 4, as steady_figures), the same for the flight software's estimate,
    and the EKF's 1σ of its energy then (fsw.parquet energy_sigma_m2ps2); the truth's
    error in units of that σ is what a consistent estimate keeps within ±3."""
    import pandas as pd

    from plant.environment.gravity import specific_energy_zonal
    out_dir = Path(out_dir)
    cfg = json.loads((out_dir / "fsw_config.json").read_text())
    e_t = float(specific_energy_zonal(np.asarray(cfg["target_r_eci_m"]), np.asarray(cfg["target_v_eci_mps"])))
    fsw = pd.read_parquet(out_dir / "fsw.parquet")
    done = fsw[fsw["target_reached"].astype(bool)]
    if done.empty:
        return {}
    row = done.iloc[0]
    truth = pd.read_parquet(out_dir / "truth.parquet", columns=["tick", "t_s", "energy_m2ps2"])
    at = truth[truth["tick"] == int(row["tick"])]
    if at.empty:
        return {}
    e_truth = float(at["energy_m2ps2"].iloc[0])
    sigma = float(row["energy_sigma_m2ps2"])
    err = e_truth - e_t
    return {"fsw_end_time_days": float(row["t_s"]) / 86400.0,
            "end_energy_error_truth_m2ps2": err,
            "end_energy_error_est_m2ps2": float(row["energy_error_m2ps2"]),
            "end_energy_sigma_m2ps2": sigma,
            "end_energy_error_truth_sigmas": err / sigma if sigma > 0 else float("nan")}


def attitude_consistency(out_dir: Path, t_from_s: float = 0.0, window_s: float = 100.0) -> dict:
    """The attitude filter's consistency against the truth in nominal flight from
    `t_from_s` on: the error δθ = rotvec(q̂* ⊗ q) in the body frame (the MEKF's error
    state) per axis against its 1σ (fsw.parquet att_sigma_rad, the diagonal of P):
    the fraction of samples inside ±3σ per axis (99.7 % for a consistent Gaussian
    error), the median |δθ|/σ (0.67), the NEES Σ(δθ_i/σ_i)² (diagonal form, mean 3)
    averaged over windows of `window_s`, and the fraction of windows whose mean lies in
    the two-sided 95 % χ² interval of 3 degrees of freedom (a window's samples are
    correlated, so the interval is that of one sample's worth, chi2(3)/3 per window
    mean: the loose test). Errors in degrees."""
    import pandas as pd
    from scipy.stats import chi2

    out_dir = Path(out_dir)
    truth = pd.read_parquet(out_dir / "truth.parquet", columns=["tick", "q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"])
    fsw = pd.read_parquet(out_dir / "fsw.parquet")
    j = truth.merge(fsw, on="tick")
    j = j[(j["mode_name"] == "nominal") & (j["t_s"] >= t_from_s) & j["q_est_w"].notna()]
    if j.empty:
        return {}
    q = j[["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    qe = j[["q_est_w", "q_est_x", "q_est_y", "q_est_z"]].to_numpy()
    # q̂* ⊗ q (Hamilton, scalar first)
    w1, v1 = qe[:, 0], -qe[:, 1:]
    w2, v2 = q[:, 0], q[:, 1:]
    w = w1 * w2 - np.einsum("ij,ij->i", v1, v2)
    v = w1[:, None] * v2 + w2[:, None] * v1 + np.cross(v1, v2)
    sgn = np.where(w < 0, -1.0, 1.0)
    w, v = w * sgn, v * sgn[:, None]
    nv = np.linalg.norm(v, axis=1)
    ang = 2.0 * np.arctan2(nv, w)
    err = v * np.where(nv > 0, ang / np.where(nv > 0, nv, 1.0), 2.0)[:, None]
    sig = j[["att_sigma_rad_x", "att_sigma_rad_y", "att_sigma_rad_z"]].to_numpy()
    z = err / sig
    nees = np.sum(z * z, axis=1)
    t = j["t_s"].to_numpy()
    k = np.floor((t - t[0]) / window_s).astype(int)
    means = np.array([nees[k == i].mean() for i in np.unique(k)])
    lo, hi = chi2.ppf([0.025, 0.975], 3) / 3.0 * 3.0
    out = {"att_samples": float(len(t)), "att_nees_mean": float(nees.mean()),
           "att_nees_window_in_95_frac": float(np.mean((means >= lo) & (means <= hi)))}
    for i, a in enumerate("xyz"):
        out[f"att_in_3sigma_frac_{a}"] = float(np.mean(np.abs(z[:, i]) <= 3.0))
        out[f"att_abs_over_sigma_median_{a}"] = float(np.median(np.abs(z[:, i])))
        out[f"att_error_rms_deg_{a}"] = float(np.degrees(np.sqrt(np.mean(err[:, i] ** 2))))
        out[f"att_sigma_median_deg_{a}"] = float(np.degrees(np.median(sig[:, i])))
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




def run_orbit_filter_comparison(scn, out_dir: Path, orbit_filters: tuple[str, ...] = ("ekf", "ukf")) -> dict:
    """The orbit EKF and the UKF (firmware_sim.orbit.ukf) on the same fixes, open loop.

    The plant flies the scenario's orbit with the thruster off for run.duration_s; the
    GPS device's own error model (sensors.gps.GpsReceiver from the scenario's GPS
    parameter set, its noise stream from the run seed) draws each fix at the GPS rate.
    Its white noise is isotropic, so it is drawn on the ECI state directly, sparing the
    frame round trip. Each filter starts on the first fix with the GPS σ as P₀, predicts
    with the flight software's onboard model (the scenario's zonal degree and drag) and
    updates on every fix. Metrics per filter, over the second half of the run (after
    the transient): position and velocity error RMS against the truth, the mean NEES
    (χ² with 6 dof: 6 for a consistent filter) and the mean NIS of the updates."""
    from bench.run.build import build_plant
    from firmware_sim.orbit.ekf import Q_SQRT_DEFAULT
    from firmware_sim.orbit.models import ForceModelSpec
    from firmware_sim.orbit.ukf import select_orbit_filter
    from sensors.errors import measure
    from sensors.gps import GpsReceiver
    from sensors.params import resolve_params

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plant = build_plant(scn)
    dt = plant.dt_s
    gps_cfg = scn.sensors.gps
    params = resolve_params("gps", gps_cfg.params, dict(gps_cfg.overrides or {}))
    rate_hz = float(gps_cfg.rate_hz or params.get("rate_hz", 1.0))
    rx = GpsReceiver.from_params("gps", params, int(round(dt * 1e6)), scn.run.seed)
    err = rx.err
    every = max(1, int(round(1.0 / (rate_hz * dt))))
    n_ticks = int(round(scn.run.duration_s / dt))
    g_ekf = dict(scn.fsw.gains.get("ekf", {}))
    force = ForceModelSpec(zonal_degree=int(g_ekf.get("zonal_degree", 6)))
    truth, fixes = [], []
    t_wall0 = time.perf_counter()
    for tick in range(n_ticks + 1):
        if tick % every == 0:
            r, v = plant.com_state()
            x = np.concatenate([r, v])
            truth.append((plant.t_us * 1e-6, x))
            fixes.append(measure(rx.spec.errors, err, x))
        if tick < n_ticks:
            plant.step()
    t_truth = time.perf_counter() - t_wall0
    metrics: dict = {}
    k0 = len(truth) // 2
    for name in orbit_filters:
        flt = select_orbit_filter(name)
        spec = flt.spec(force=force, q_sqrt_m_s1p5=float(g_ekf.get("q_sqrt", Q_SQRT_DEFAULT)))
        sr, sv = float(np.sqrt(spec.R[0, 0])), float(np.sqrt(spec.R[3, 3]))
        st = flt.initial(spec, truth[0][0], fixes[0][:3], fixes[0][3:], sr, sv)
        dr, dv, nees, nis = [], [], [], []
        t1 = time.perf_counter()
        for k in range(1, len(truth)):
            flt.predict(spec, st, truth[k][0] - truth[k - 1][0])
            upd = flt.update_gps(spec, st, fixes[k][:3], fixes[k][3:])
            if k >= k0:
                e = st.x - truth[k][1]
                dr.append(float(np.sum(e[:3] ** 2)))
                dv.append(float(np.sum(e[3:] ** 2)))
                nees.append(float(e @ np.linalg.solve(st.P, e)))
                nis.append(upd.nis)
        metrics[f"{name}_pos_rms_m"] = float(np.sqrt(np.mean(dr)))
        metrics[f"{name}_vel_rms_mps"] = float(np.sqrt(np.mean(dv)))
        metrics[f"{name}_nees_mean"] = float(np.mean(nees))
        metrics[f"{name}_nis_mean"] = float(np.mean(nis))
        metrics[f"{name}_wall_per_step_us"] = (time.perf_counter() - t1) / max(len(truth) - 1, 1) * 1e6
    if {"ekf", "ukf"} <= set(orbit_filters):
        metrics["ukf_minus_ekf_pos_rms_m"] = metrics["ukf_pos_rms_m"] - metrics["ekf_pos_rms_m"]
    wall = time.perf_counter() - t_wall0
    summary = {"scenario": scn.run.name, "scenario_hash": scn.scenario_hash(), "seed": scn.run.seed,
               "mode": "orbit_filter_comparison", "fidelity": scn.run.fidelity, "end_reason": "completed",
               "sim_time_s": plant.t_us * 1e-6, "wall_time_s": wall, "truth_wall_s": t_truth,
               "ticks": int(plant.tick), "metrics": metrics}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    return summary
