"""The figures of merit of a run, computed once: the arithmetic and the figures read from its logs.

This module owns every named figure that is computed from `truth.parquet` and
`fsw.parquet` alone (osculating perigee and apogee, attitude-error statistics, orbit
errors against the filter's own sigma, thrust and impulse, wheel speeds, umbra time),
and the small public functions that compute them (`osculating_perigee_apogee`,
`attitude_error_deg`, `rms`, ...), so that the summary (`bench.outputs.metrics`), the
report (`bench.outputs.report`), tests and campaign scripts state the same number for
the same name. Figures that need the scenario or the flight-software configuration
(the energy error against the target, seed thesis 001's thrust error, fall time) are
`bench.outputs.metrics`'.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

# WGS-84 Earth gravitational parameter (NIMA TR8350.2, Table 3.1); the value the run
# loop's energy columns are specified with.
MU_EARTH_M3PS2 = 3.986004418e14
# WGS-84 equatorial radius (NIMA TR8350.2): perigee/apogee altitudes are radii minus this.
R_EARTH_EQ_M = 6378137.0


# --------------------------------------------------------------------------- arithmetic

def osculating_perigee_apogee(r_eci_m: np.ndarray, v_eci_mps: np.ndarray,
                              mu_m3ps2: float = MU_EARTH_M3PS2) -> tuple[np.ndarray, np.ndarray]:
    """Osculating perigee and apogee radii (m) of ECI states, shape (N, 3) or (3,).

    From the two-body conic r = p / (1 + e cos ν) with p = h²/μ, h = r × v and the
    eccentricity vector e = (v × h)/μ − r/|r| (Bate, Mueller & White 1971, ch. 1):
    r_p = p/(1 + e), r_a = p/(1 − e); an unbound state (e >= 1) has r_a = inf.
    """
    r = np.asarray(r_eci_m, dtype=float)
    v = np.asarray(v_eci_mps, dtype=float)
    h = np.cross(r, v)
    e = np.linalg.norm(np.cross(v, h) / mu_m3ps2 - r / np.linalg.norm(r, axis=-1, keepdims=True), axis=-1)
    p = np.sum(h * h, axis=-1) / mu_m3ps2
    r_p = p / (1.0 + e)
    with np.errstate(divide="ignore"):
        r_a = np.where(e < 1.0, p / np.where(e < 1.0, 1.0 - e, 1.0), np.inf)
    return r_p, r_a


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p ⊗ q of scalar-first quaternions, shape (..., 4)."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, dtype=float), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=-1)


def quat_error(q_true: np.ndarray, q_est: np.ndarray) -> np.ndarray:
    """δq = q_true* ⊗ q_est, normalised, sign chosen with δq_w >= 0 (the shorter rotation)."""
    qt = np.asarray(q_true, dtype=float)
    qe = np.asarray(q_est, dtype=float)
    qt = qt / np.linalg.norm(qt, axis=-1, keepdims=True)
    qe = qe / np.linalg.norm(qe, axis=-1, keepdims=True)
    conj = qt * np.array([1.0, -1.0, -1.0, -1.0])
    dq = quat_multiply(conj, qe)
    return dq * np.where(dq[..., :1] < 0, -1.0, 1.0)


def attitude_error_deg(q_true: np.ndarray, q_est: np.ndarray) -> np.ndarray:
    """Attitude error angle 2 acos(|δq_w|) in degrees, δq = q_true* ⊗ q_est.

    Evaluated as 2 atan2(|δq_vec|, |δq_w|), the same angle without acos's loss of
    precision near zero error.
    """
    dq = quat_error(q_true, q_est)
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(dq[..., 1:], axis=-1), np.abs(dq[..., 0])))


def attitude_error_axes_rad(q_true: np.ndarray, q_est: np.ndarray) -> np.ndarray:
    """Per-axis error in the body frame, 2 δq_vec (small-angle rotation vector, rad).

    The same parameterisation as a multiplicative EKF's attitude error, δϑ = 2 δq_vec
    (Markley & Crassidis 2014, ch. 6), so it compares with the filter's 1σ.
    """
    return 2.0 * quat_error(q_true, q_est)[..., 1:]


def specific_energy_kepler(r_eci_m: np.ndarray, v_eci_mps: np.ndarray,
                           mu_m3ps2: float = MU_EARTH_M3PS2) -> np.ndarray:
    """Two-body specific energy v²/2 − μ/r (vis-viva; Bate, Mueller & White 1971, ch. 1), m²/s²."""
    r = np.asarray(r_eci_m, dtype=float)
    v = np.asarray(v_eci_mps, dtype=float)
    return 0.5 * np.sum(v * v, axis=-1) - mu_m3ps2 / np.linalg.norm(r, axis=-1)


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


# --------------------------------------------------------------------------- column access

def vec_columns(df: pd.DataFrame | None, prefix: str, axes: tuple[str, ...] = ("x", "y", "z")) -> np.ndarray | None:
    """Columns prefix_x, prefix_y, ... as an (N, k) array, or None if any is missing."""
    if df is None:
        return None
    names = [f"{prefix}_{a}" for a in axes]
    if not all(n in df.columns for n in names):
        return None
    return df[names].to_numpy(dtype=float)


def quat_columns(df: pd.DataFrame | None, prefix: str) -> np.ndarray | None:
    return vec_columns(df, prefix, ("w", "x", "y", "z"))


def indexed_columns(df: pd.DataFrame | None, prefix: str) -> list[str]:
    """Columns prefix_0 .. prefix_n in numeric order."""
    if df is None:
        return []
    found = []
    for name in df.columns:
        tail = name[len(prefix) + 1:] if name.startswith(prefix + "_") else ""
        if tail.isdigit():
            found.append((int(tail), name))
    return [name for _, name in sorted(found)]


def merge_on_time(fsw: pd.DataFrame, truth: pd.DataFrame) -> pd.DataFrame:
    """fsw rows joined with the truth row at the same sim time (pandas merge_asof on t_s).

    Exact instants first (both logs are written on plant ticks); if the two logs share
    no instants, the nearest truth row within half a truth sample interval.
    """
    # merge_asof needs one key dtype: a log written with integer seconds still joins
    left = fsw.assign(t_s=fsw["t_s"].astype("float64")).sort_values("t_s").reset_index(drop=True)
    right = truth.drop(columns=[c for c in ("tick",) if c in truth.columns and c in fsw.columns])
    right = right.assign(t_s=right["t_s"].astype("float64")).sort_values("t_s").reset_index(drop=True)
    merged = pd.merge_asof(left, right, on="t_s", direction="nearest", tolerance=1e-6,
                           suffixes=("", "_truth"))
    probe = right.columns.drop("t_s")
    matched = merged[probe[0]].notna() if len(probe) else pd.Series(False, index=merged.index)
    if matched.sum() < 2 and len(right) > 1:
        half = 0.5 * float(np.median(np.diff(right["t_s"].to_numpy())))
        merged = pd.merge_asof(left, right, on="t_s", direction="nearest", tolerance=half,
                               suffixes=("", "_truth"))
        matched = merged[probe[0]].notna()
    return merged[matched.to_numpy()].reset_index(drop=True)


# --------------------------------------------------------------------------- figures of merit

def compute_figures(truth: pd.DataFrame | None, fsw: pd.DataFrame | None,
                    energy_target_m2ps2: float | None = None) -> dict[str, float]:
    """The figures read from the logs, from whatever columns exist (missing -> not stated).

    The energy error is the truth's `energy_m2ps2` against the target energy: a truth
    column `energy_target_m2ps2` where the log has one, else `energy_target_m2ps2`
    (the summary's, which `bench.outputs.metrics` takes from the flight-software
    configuration's target orbit)."""
    out: dict[str, float] = {}
    r, v = vec_columns(truth, "r_eci_m"), vec_columns(truth, "v_eci_mps")
    if r is not None and v is not None and len(r):
        r_p, r_a = osculating_perigee_apogee(r, v)
        out["perigee_altitude_min_km"] = float(np.nanmin(r_p) - R_EARTH_EQ_M) / 1e3
        out["apogee_altitude_max_km"] = float(np.nanmax(r_a) - R_EARTH_EQ_M) / 1e3
        out["perigee_altitude_final_km"] = float(r_p[-1] - R_EARTH_EQ_M) / 1e3
        out["apogee_altitude_final_km"] = float(r_a[-1] - R_EARTH_EQ_M) / 1e3
    if truth is not None and "energy_m2ps2" in truth.columns and (
            "energy_target_m2ps2" in truth.columns or energy_target_m2ps2 is not None):
        target = truth["energy_target_m2ps2"] if "energy_target_m2ps2" in truth.columns else energy_target_m2ps2
        de = (truth["energy_m2ps2"] - target).to_numpy(dtype=float)
        out["energy_error_mean_m2ps2"] = float(np.nanmean(de))
        out["energy_error_rms_m2ps2"] = rms(de)
    if truth is not None and "mass_kg" in truth.columns and len(truth):
        out["mass_used_kg"] = float(truth["mass_kg"].iloc[0] - truth["mass_kg"].iloc[-1])
    thrust_cols = indexed_columns(truth, "thrust_N")
    if thrust_cols and "t_s" in truth.columns and len(truth) > 1:
        total = truth[thrust_cols].sum(axis=1).to_numpy(dtype=float)
        out["thrust_mean_mN"] = float(np.mean(total) * 1e3)
        out["total_impulse_Ns"] = float(np.trapezoid(total, truth["t_s"].to_numpy(dtype=float)))
    if truth is not None and "sun_fraction" in truth.columns and len(truth):
        out["umbra_time_frac"] = float(np.mean(truth["sun_fraction"].to_numpy(dtype=float) <= 0.0))
    wheel_cols = indexed_columns(truth, "wheel_speed_radps")
    if wheel_cols:
        out["wheel_speed_max_radps"] = float(np.nanmax(np.abs(truth[wheel_cols].to_numpy(dtype=float))))
    if fsw is not None and "energy_error_m2ps2" in fsw.columns:
        out["fsw_energy_error_rms_m2ps2"] = rms(fsw["energy_error_m2ps2"].to_numpy())
    if fsw is not None and "thrust_cmd_N" in fsw.columns:
        out["thrust_cmd_mean_mN"] = float(np.nanmean(fsw["thrust_cmd_N"].to_numpy(dtype=float)) * 1e3)
    if truth is None or fsw is None or "t_s" not in truth.columns or "t_s" not in fsw.columns:
        return out
    both = merge_on_time(fsw, truth)
    if not len(both):
        return out
    q_true = quat_columns(both, "q_ib")
    nominal = (both["mode_name"] == "nominal").to_numpy() if "mode_name" in both.columns else None
    for label, prefix in (("quest", "q_quest"), ("filter", "q_est")):
        q = quat_columns(both, prefix)
        if q_true is None or q is None:
            continue
        ok = np.all(np.isfinite(q), axis=1)
        err = attitude_error_deg(q_true[ok], q[ok])
        if not err.size:
            continue
        out[f"attitude_error_{label}_rms_deg"] = rms(err)
        out[f"attitude_error_{label}_max_deg"] = float(np.max(err))
        out[f"attitude_error_{label}_final_deg"] = float(err[-1])
        if nominal is not None and nominal[ok].any():
            out[f"attitude_error_{label}_rms_nominal_deg"] = rms(err[nominal[ok]])
    sigma = vec_columns(both, "att_sigma_rad")
    q_est = quat_columns(both, "q_est")
    if q_true is not None and q_est is not None and sigma is not None:
        axes = attitude_error_axes_rad(q_true, q_est)
        ok = np.all(np.isfinite(axes), axis=1) & np.all(np.isfinite(sigma), axis=1)
        if ok.any():
            out["attitude_within_3sigma_frac"] = float(np.mean(np.all(np.abs(axes[ok]) <= 3 * sigma[ok], axis=1)))
    for name, est, tru, sig, scale in (("pos", "r_est_eci_m", "r_eci_m", "pos_sigma_m", 1.0),
                                       ("vel", "v_est_eci_mps", "v_eci_mps", "vel_sigma_mps", 1.0)):
        e_est, e_true = vec_columns(both, est), vec_columns(both, tru)
        if e_est is None or e_true is None:
            continue
        err = e_est - e_true
        unit = "m" if name == "pos" else "mps"
        norm = np.linalg.norm(err, axis=1)
        out[f"{name}_error_rms_{unit}"] = rms(norm) * scale
        # after the filter's start-up: the second half of the samples that have an estimate
        k = np.nonzero(np.isfinite(norm))[0]
        if k.size >= 2:
            out[f"{name}_error_rms_second_half_{unit}"] = rms(norm[k[k.size // 2:]]) * scale
        s = vec_columns(both, sig)
        if s is not None:
            ok = np.all(np.isfinite(err), axis=1) & np.all(np.isfinite(s), axis=1)
            if ok.any():
                out[f"{name}_within_3sigma_frac"] = float(np.mean(np.all(np.abs(err[ok]) <= 3 * s[ok], axis=1)))
    return out
