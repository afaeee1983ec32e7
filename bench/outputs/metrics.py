"""Figures of merit of a run, from its records: what `summary.json` reports under `metrics`.

Every figure carries its unit in its name. Attitude and orbit-estimation errors are
flight-software estimates against the truth at the same instants (both logs share the
tick clock). The energy error is that of the actual (truth) state against the target
energy, in the plant's own J2-J6 model (seed thesis 000 Eq. 4), as the thesis reports.
The attitude loop's figures are the true attitude against the flight software's target
(pointing error), the thrust duty and the wheels' peak speed; a run with lifting
surfaces (environment.lift) also reports its angle of attack and sideslip in the
relative wind, and a run that ends on reentry its fall time (seed thesis 002).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from bench.outputs.figures import attitude_error_deg, compute_figures, rms
from plant.constants import OMEGA_EARTH_RADPS
from plant.environment.time import Epoch
from plant.plant import specific_energy_at


def _read(path: Path) -> pd.DataFrame | None:
    try:
        return pd.read_parquet(path)
    except Exception:  # noqa: BLE001 - a missing or unreadable file gives no figures
        return None


def fall_time_s(end_reason: str, sim_time_s: float) -> float:
    """Seed thesis 002's "orbit time": the sim time at which the run ended on reentry
    below run.stop_on_reentry_altitude_km (a whole number of steps, as the thesis
    counts it); NaN when the run ended otherwise."""
    return float(sim_time_s) if end_reason == "reentry" else math.nan


def _reentry_from_truth(truth: pd.DataFrame, scn) -> float:
    """The fall time read from the truth log alone (for a caller that does not pass the
    run's end): the run stopped before its duration, and one more logging interval at
    the last row's vertical speed takes the altitude below the stop altitude. Exact
    when the truth is logged every tick (the run stops at the end of the tick after
    the last row); otherwise NaN, since the stopping tick is not in the log."""
    stop_km = scn.run.stop_on_reentry_altitude_km
    every = max(1, int(round(scn.run.tick_hz / scn.output.truth_rate_hz)))
    if stop_km is None or every != 1 or len(truth) < 2:
        return math.nan
    dt = 1.0 / scn.run.tick_hz
    last = truth.iloc[-1]
    t_end = float(last["t_s"]) + dt
    if t_end >= scn.run.duration_s - 0.5 * dt:
        return math.nan
    r = np.array([last["r_eci_m_x"], last["r_eci_m_y"], last["r_eci_m_z"]])
    v = np.array([last["v_eci_mps_x"], last["v_eci_mps_y"], last["v_eci_mps_z"]])
    h_next = float(last["altitude_m"]) + float(r @ v) / float(np.linalg.norm(r)) * dt
    return t_end if h_next < stop_km * 1e3 else math.nan


def _quat_rotate(q: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    """Rows of v rotated by the rows of q (Hamilton, scalar first, body -> inertial);
    `inverse`: inertial -> body."""
    w, x, y, z = q.T
    R = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                  np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                  np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)
    return np.einsum("nji,nj->ni" if inverse else "nij,nj->ni", R, v)


def wind_angles_deg(truth: pd.DataFrame, corotating: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Angle of attack and sideslip (deg) of the body in the relative wind, from the
    truth log: with u the spacecraft's velocity relative to the atmosphere in body axes
    (v - w_E x r when the atmosphere co-rotates, w_E = 7.292115e-5 rad/s about GCRF z,
    the rate the plant's relative wind uses up to precession), alpha = atan2(-u_y, u_z)
    is the nose-up pitch of body +z above the wind about body x (seed thesis 002's
    angle of attack of a wing with normal +y, as scenarios/seed002_lift.toml sets it),
    beta = asin(u_x / |u|) the sideslip out of the body y-z plane."""
    q = truth[["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    r = truth[["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy()
    v = truth[["v_eci_mps_x", "v_eci_mps_y", "v_eci_mps_z"]].to_numpy()
    if corotating:
        v = v - np.cross(np.array([0.0, 0.0, OMEGA_EARTH_RADPS]), r)
    u = _quat_rotate(q, v, inverse=True)
    alpha = np.degrees(np.arctan2(-u[:, 1], u[:, 2]))
    beta = np.degrees(np.arcsin(np.clip(u[:, 0] / np.linalg.norm(u, axis=1), -1.0, 1.0)))
    return alpha, beta


def _body_figures(truth: pd.DataFrame, scn) -> dict:
    """What the body did, from the truth alone: the thrust duty and, for the lifting-surface runs (environment.lift), the angle of attack and
    sideslip in the relative wind (`wind_angles_deg`) and the peak body rate."""
    out: dict = {}
    if "thrust_N_0" in truth:
        out["thrust_on_fraction"] = float(np.mean(truth["thrust_N_0"].to_numpy() > 0.0))
    if scn.environment.lift:
        alpha, beta = wind_angles_deg(truth, scn.environment.corotating_atmosphere)
        out["aoa_mean_deg"] = float(np.mean(alpha))
        out["aoa_std_deg"] = float(np.std(alpha))
        out["aoa_abs_max_deg"] = float(np.max(np.abs(alpha)))
        out["aoa_final_deg"] = float(alpha[-1])
        out["sideslip_abs_max_deg"] = float(np.max(np.abs(beta)))
        w = truth[["w_body_radps_x", "w_body_radps_y", "w_body_radps_z"]].to_numpy()
        out["body_rate_max_degps"] = float(np.degrees(np.max(np.linalg.norm(w, axis=1))))
    return out


def run_metrics(out: Path, scn, cfg, delta_v_mps: float, propellant_used_kg: float,
                end_reason: str | None = None, sim_time_s: float | None = None) -> dict:
    """The figures of one run. `end_reason` and `sim_time_s` (the summary's) give the
    exact fall time of a run that ended on reentry; without them it is read from the
    truth log when that can be exact (`_reentry_from_truth`)."""
    truth = _read(out / "truth.parquet")
    fsw = _read(out / "fsw.parquet")
    m: dict = {"delta_v_mps": delta_v_mps, "propellant_used_kg": propellant_used_kg}
    if end_reason is not None and sim_time_s is not None:
        if end_reason == "reentry":
            m["fall_time_s"] = fall_time_s(end_reason, sim_time_s)
    elif truth is not None and not truth.empty:
        t_fall = _reentry_from_truth(truth, scn)
        if math.isfinite(t_fall):
            m["fall_time_s"] = t_fall
    if truth is None or truth.empty:
        return m
    t = truth["t_s"].to_numpy()
    m["duration_days"] = float(t[-1] / 86400.0)
    m["altitude_final_km"] = float(truth["altitude_m"].iloc[-1] / 1e3)
    e_t = None
    if cfg.target_r_eci_m is not None:
        from bench.run.build import environment_of      # the truth's own gravity model, as its energy column
        e_t = specific_energy_at(environment_of(scn), Epoch.from_iso(scn.epoch.utc),
                                 np.asarray(cfg.target_r_eci_m), np.asarray(cfg.target_v_eci_mps))
        m["energy_target_m2ps2"] = e_t
    # the figures read from the logs alone: the same function the report states them with
    m.update(compute_figures(truth, fsw, energy_target_m2ps2=e_t))
    m.update(_body_figures(truth, scn))
    if fsw is None or fsw.empty:
        return m
    j = truth.merge(fsw, on="tick", how="inner", suffixes=("", "_fsw"))
    if j.empty:
        return m
    q_true = j[["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    if "q_target_w" in j:
        q_t = j[["q_target_w", "q_target_x", "q_target_y", "q_target_z"]].to_numpy()
        ok = np.isfinite(q_t).all(axis=1)
        if ok.any():
            # the attitude loop's error: the true attitude against the flight software's
            # target at the same tick (its estimate's error included)
            err = attitude_error_deg(q_true[ok], q_t[ok])
            m["pointing_error_mean_deg"] = float(np.mean(err))
            m["pointing_error_rms_deg"] = rms(err)
            m["pointing_error_p99_deg"] = float(np.percentile(err, 99.0))
            m["pointing_error_max_deg"] = float(np.max(err))
    m.update(_seed001_figures(truth, fsw, scn, cfg))
    if "mode_name" in fsw:
        for name in ("sun_point", "nominal"):
            hit = fsw.loc[fsw["mode_name"] == name, "t_s"]
            if not hit.empty:
                m[f"time_to_{name}_s"] = float(hit.iloc[0])
    return m


# ---------------------------------------------------------------- seed thesis 001

# the flight software's thrust estimators (firmware_sim.manoeuvre.ESTIMATORS) and the
# one each burn kind is flown for: Eq. 3.4 for a RAAN burn, the energy change for an
# along-track burn, Eq. 3.9 for a spin-up
THRUST_ESTIMATORS = ("raan", "raan_coast", "along", "accel", "spinup")
PRIMARY_ESTIMATOR = {"raan": "raan", "along_track": "along", "spinup": "spinup"}


def seed001_thrust_figures(truth: pd.DataFrame, fsw: pd.DataFrame, burn, tick_s: float,
                           thrust_dir_body, believed_axis_body) -> dict:
    """Seed thesis 001's error metric for the first burn of a run (Eq. 6.1; seed
    extract 001 §5.3): percent error (F_est − F_true)/F_true·100 of each of the flight
    software's thrust estimates against the component of the thrust the plant applied
    that the estimator measures, averaged over the burn from the truth log:

    - `raan`, `raan_coast` (orbit-normal burns): F_h,true = F (R_ib d)·ĥ, ĥ = r×v/|r×v|,
      d the thruster's actual body direction (its misalignment included);
    - `along` (along-track burns): F (R_ib d)·v̂;
    - `accel`, `spinup`: F (d·f̂), f̂ the axis the flight software believes in;

    signed along the burn direction (−ĥ, −v̂ for antinormal and anti burns). Estimates
    count from 1 s after thrust-on (the thesis omits t = 0). Figures:
    `thrust_error_{final,peak}_pct` and `thrust_error_peak_time_s` (time after
    thrust-on) of the burn kind's own estimator (Eq. 3.4 for a RAAN burn), and for every
    estimator k that ran `thrust_error_final_<k>_pct` with its 1σ budget
    `thrust_sigma_final_<k>_pct` (the estimator's propagated input errors)."""
    if burn is None or "burn_ticks_fired" not in fsw or "thrust_N_0" not in truth:
        return {}
    fired = fsw["burn_ticks_fired"].to_numpy()
    on = np.nonzero(fired > 0)[0]
    if not on.size:
        return {}
    seg = fired[on[0]:]
    drop = np.nonzero(np.diff(seg) < 0)[0]   # a later burn restarts the count
    n_ticks = int(seg[:drop[0] + 1].max() if drop.size else seg.max())
    t_on = float(fsw["t_s"].iloc[on[0]]) - tick_s * (int(fired[on[0]]) - 1)
    t_off = t_on + n_ticks * tick_s
    t = truth["t_s"].to_numpy()
    f_n = truth["thrust_N_0"].to_numpy()
    k = (t > t_on - 1e-9) & (t <= t_off + 1e-9) & (f_n > 0.0)
    if not k.any():
        return {}
    q = truth.loc[k, ["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    r = truth.loc[k, ["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy()
    v = truth.loc[k, ["v_eci_mps_x", "v_eci_mps_y", "v_eci_mps_z"]].to_numpy()
    d = np.asarray(thrust_dir_body, float)
    f_eci = f_n[k][:, None] * _quat_rotate(q, np.tile(d, (len(q), 1)))
    h_hat = np.cross(r, v)
    h_hat /= np.linalg.norm(h_hat, axis=1)[:, None]
    v_hat = v / np.linalg.norm(v, axis=1)[:, None]
    sign = -1.0 if burn.direction in ("anti", "antinormal") else 1.0
    f_hat = np.asarray(believed_axis_body, float)
    f_hat = f_hat / np.linalg.norm(f_hat)
    f_h = sign * float(np.mean(np.einsum("ij,ij->i", f_eci, h_hat)))
    f_t = sign * float(np.mean(np.einsum("ij,ij->i", f_eci, v_hat)))
    f_axis = float(np.mean(f_n[k]) * (d @ f_hat))
    truth_of = {"raan": f_h, "raan_coast": f_h, "along": f_t, "accel": f_axis, "spinup": f_axis}
    out: dict = {"thrust_h_true_N": f_h, "thrust_t_true_N": f_t, "thrust_axis_true_N": f_axis}
    primary = PRIMARY_ESTIMATOR.get(burn.kind, "raan")
    after = fsw["t_s"].to_numpy() >= t_on + 1.0 - 1e-9
    for est in THRUST_ESTIMATORS:
        col = f"thrust_est_{est}_N"
        if col not in fsw:
            continue
        ok = after & np.isfinite(fsw[col].to_numpy())
        f_true = truth_of[est]
        if not ok.any() or f_true == 0.0 or (est == "spinup" and burn.kind != "spinup"):
            continue   # (the spin-up estimate means something only for a spin-up burn)
        f_est = fsw.loc[ok, col].to_numpy()
        err = (f_est - f_true) / f_true * 100.0
        out[f"thrust_error_final_{est}_pct"] = float(err[-1])
        sig = fsw.loc[ok, f"thrust_est_{est}_sigma_N"].to_numpy()
        out[f"thrust_sigma_final_{est}_pct"] = float(abs(sig[-1] / f_true) * 100.0)
        if est == primary:
            j = int(np.argmax(np.abs(err)))
            out["thrust_est_final_N"] = float(f_est[-1])
            out["thrust_error_final_pct"] = float(err[-1])
            out["thrust_error_peak_pct"] = float(err[j])
            out["thrust_error_peak_time_s"] = float(fsw.loc[ok, "t_s"].to_numpy()[j] - t_on)
            out.update(_burn_error_shape(fsw.loc[ok, "t_s"].to_numpy() - t_on, err, t_off - t_on))
    return out


def _burn_error_shape(t_rel_s: np.ndarray, err_pct: np.ndarray, burn_s: float) -> dict:
    """How the primary estimate's error moves during a burn of `burn_s` (t from
    thrust-on): the largest change between consecutive estimates (seed thesis 001
    §6.1.3 "varies within 6 % between time-steps") over the first and the last 500 s
    (the whole burn when shorter), and the largest |error| over the first half of the
    burn (§6.1.1.2's θ = 180° case, whose Eq. 3.4 denominator vanishes at the end)."""
    k = t_rel_s <= burn_s + 1e-9
    t, e = t_rel_s[k], err_pct[k]
    if e.size < 2:
        return {}
    keep = np.concatenate([[True], np.diff(e) != 0.0])   # one row per new estimate
    t, e = t[keep], e[keep]
    step = np.abs(np.diff(e))
    t_step = t[1:]
    early = t_step <= min(500.0, burn_s) + 1e-9
    late = t_step >= max(burn_s - 500.0, 0.0) - 1e-9
    out = {"thrust_error_absmax_first_half_pct": float(np.max(np.abs(e[t <= 0.5 * burn_s + 1e-9])))}
    if step.size:
        out["thrust_error_step_max_early_pct"] = float(np.max(step[early])) if early.any() else math.nan
        out["thrust_error_step_max_late_pct"] = float(np.max(step[late])) if late.any() else math.nan
    return out


def _seed001_figures(truth: pd.DataFrame, fsw: pd.DataFrame, scn, cfg) -> dict:
    """`seed001_thrust_figures` for a run's first planned burn, with the thruster's
    actual direction from the spacecraft spec (bench.run.build.spacecraft_of)."""
    if not cfg.burns:
        return {}
    from bench.run.build import spacecraft_of
    spec = spacecraft_of(scn)
    if not spec.thrusters:
        return {}
    return seed001_thrust_figures(truth, fsw, cfg.burns[0], 1.0 / scn.run.tick_hz,
                                  spec.thrusters[0].force_direction_body(), cfg.thruster_axis_body)
