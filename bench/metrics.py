"""Figures of merit of a run, from its records: what `summary.json` reports under `metrics`.

Every figure carries its unit in its name. Attitude and orbit-estimation errors are
flight-software estimates against the truth at the same instants (both logs share the
tick clock). The energy error is that of the actual (truth) state against the target
energy, in the plant's own J2-J6 model (seed thesis 000 Eq. 4), as the thesis reports.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from plant.environment.gravity import specific_energy_zonal


def _read(path: Path) -> pd.DataFrame | None:
    try:
        return pd.read_parquet(path)
    except Exception:  # noqa: BLE001 - a missing or unreadable file gives no figures
        return None


def _quat_angle_deg(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    d = np.abs(np.sum(q1 * q2, axis=1)).clip(0.0, 1.0)
    return np.degrees(2.0 * np.arccos(d))


def _rms(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def run_metrics(out: Path, scn, cfg, delta_v_mps: float, propellant_used_kg: float) -> dict:
    truth = _read(out / "truth.parquet")
    fsw = _read(out / "fsw.parquet")
    m: dict = {"delta_v_mps": delta_v_mps, "propellant_used_kg": propellant_used_kg}
    if truth is None or truth.empty:
        return m
    t = truth["t_s"].to_numpy()
    m["duration_days"] = float(t[-1] / 86400.0)
    m["altitude_final_km"] = float(truth["altitude_m"].iloc[-1] / 1e3)
    if cfg.target_r_eci_m is not None:
        e_t = float(specific_energy_zonal(np.asarray(cfg.target_r_eci_m), np.asarray(cfg.target_v_eci_mps)))
        de = truth["energy_m2ps2"].to_numpy() - e_t
        m["energy_error_mean_m2ps2"] = float(np.mean(de))
        m["energy_error_rms_m2ps2"] = _rms(de)
    if fsw is None or fsw.empty:
        return m
    j = truth.merge(fsw, on="tick", how="inner", suffixes=("", "_fsw"))
    if j.empty:
        return m
    q_true = j[["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    if "q_est_w" in j:
        q_est = j[["q_est_w", "q_est_x", "q_est_y", "q_est_z"]].to_numpy()
        ok = np.isfinite(q_est).all(axis=1)
        if ok.any():
            err = _quat_angle_deg(q_true[ok], q_est[ok])
            m["attitude_filter_error_rms_deg"] = _rms(err)
            m["attitude_filter_error_final_deg"] = float(err[-1])
    if "q_quest_w" in j:
        q_q = j[["q_quest_w", "q_quest_x", "q_quest_y", "q_quest_z"]].to_numpy()
        ok = np.isfinite(q_q).all(axis=1)
        if ok.any():
            m["quest_error_rms_deg"] = _rms(_quat_angle_deg(q_true[ok], q_q[ok]))
    if "r_est_eci_m_x" in j:
        r_t = j[["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy()
        v_t = j[["v_eci_mps_x", "v_eci_mps_y", "v_eci_mps_z"]].to_numpy()
        r_e = j[["r_est_eci_m_x", "r_est_eci_m_y", "r_est_eci_m_z"]].to_numpy()
        v_e = j[["v_est_eci_mps_x", "v_est_eci_mps_y", "v_est_eci_mps_z"]].to_numpy()
        ok = np.isfinite(r_e).all(axis=1)
        if ok.any():
            # steady state: the second half of the run
            k = np.nonzero(ok)[0]
            k = k[len(k) // 2:]
            m["ekf_pos_rms_m"] = _rms(np.linalg.norm(r_e[k] - r_t[k], axis=1))
            m["ekf_vel_rms_mps"] = _rms(np.linalg.norm(v_e[k] - v_t[k], axis=1))
    if "mode_name" in fsw:
        for name in ("sun_point", "nominal"):
            hit = fsw.loc[fsw["mode_name"] == name, "t_s"]
            if not hit.empty:
                m[f"time_to_{name}_s"] = float(hit.iloc[0])
    return m
