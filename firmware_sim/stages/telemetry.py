"""The telemetry row of a cycle, read from the stage states.

One flat row of plain Python values per cycle (the columns of `fsw.parquet`): mode
and health, the estimates and their sigmas, the target and pointing error, the burn
in progress (or the last) with its thrust estimates, propellant and mass, refusals
and faults, FDIR's isolations and failed wheels, and the commands. Vectors become one float column per component, NaN
where there is no value yet.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_sim import manoeuvre as mnv
from firmware_sim.config import MODES
from firmware_sim.orbit.energy import energy_sigma_m2ps2

# telemetry column names: vector name -> its component columns
COLUMNS = {name: tuple(f"{name}_{a}" for a in axes) for name, axes in (
    ("q_quest", "wxyz"), ("q_est", "wxyz"), ("q_target", "wxyz"), ("att_sigma_rad", "xyz"),
    ("gyro_bias_radps", "xyz"), ("r_est_eci_m", "xyz"), ("v_est_eci_mps", "xyz"), ("pos_sigma_m", "xyz"),
    ("vel_sigma_mps", "xyz"), ("mtq_dipole_cmd_Am2", "xyz"))}
ESTIMATE_KEYS = {k: (f"thrust_est_{k}_N", f"thrust_est_{k}_sigma_N", f"thrust_est_{k}_error_N")
                 for k in mnv.ESTIMATORS}


def _put(tm: dict, name: str, v) -> None:
    """The components of vector `name` as float columns (NaN when there is none)."""
    keys = COLUMNS[name]
    if v is None:
        for k in keys:
            tm[k] = math.nan
    else:
        for k, x in zip(keys, v.tolist()):
            tm[k] = float(x)


def record(t_s: float, ledger, estimation, modes, control, fdir=None) -> dict:
    """The row of the cycle at `t_s` from the states the stages left."""
    nan = math.nan
    counters = ledger.counters
    tm = {"t_s": t_s, "mode": modes.mode, "mode_name": MODES[modes.mode], "degraded": modes.degraded,
          "quest_loss": estimation.quest_loss, "energy_error_m2ps2": control.energy_error,
          "thrust_cmd_N": control.thrust_cmd_N if control.thrust_on else 0.0,
          "att_error_target_deg": math.degrees(control.att_error_rad)}
    _put(tm, "q_quest", estimation.q_quest)
    att = estimation.att
    _put(tm, "q_est", att.q_ib if att is not None else None)
    _put(tm, "att_sigma_rad", np.sqrt(np.diag(att.P)[:3]) if att is not None else None)
    _put(tm, "gyro_bias_radps", att.bias_radps if att is not None else None)
    ekf = estimation.ekf
    if ekf is not None:
        _put(tm, "r_est_eci_m", ekf.x[:3])
        _put(tm, "v_est_eci_mps", ekf.x[3:])
        sd = np.sqrt(np.diag(ekf.P))
        _put(tm, "pos_sigma_m", sd[:3])
        _put(tm, "vel_sigma_mps", sd[3:])
        tm["energy_sigma_m2ps2"] = energy_sigma_m2ps2(ekf.x, ekf.P)
    else:
        for k in ("r_est_eci_m", "v_est_eci_mps", "pos_sigma_m", "vel_sigma_mps"):
            _put(tm, k, None)
        tm["energy_sigma_m2ps2"] = nan
    _put(tm, "q_target", control.q_target)
    # manoeuvres: the burn in progress (or the last one) and its thrust estimates
    run = modes.burn if modes.burn is not None else modes.last_burn
    tm["target_reached"] = modes.target_reached_t_s is not None   # the phase declared done (Modes.end_check)
    tm["burn_active"] = modes.burn is not None
    tm["burn_ticks_fired"] = run.ticks_fired if run is not None else 0
    tm["thrust_axis_error_deg"] = math.degrees(control.thrust_axis_error_rad)
    for k, (k_n, k_sigma, k_error) in ESTIMATE_KEYS.items():
        est = run.estimates.get(k) if run is not None else None
        if est is None:
            tm[k_n] = tm[k_sigma] = tm[k_error] = nan
        else:
            tm[k_n] = est.thrust_N
            tm[k_sigma] = est.sigma_N
            tm[k_error] = est.error_N if est.error_N is not None else nan
    tm["propellant_used_kg"] = control.propellant_used_kg
    tm["mass_est_kg"] = control.mass_kg()
    tm["stale_sensor_mask"] = modes.stale_mask
    tm["frames_rejected"] = counters["frames_rejected"]
    tm["fsw_faults"] = counters["estimator_faults"] + counters["software_errors"]
    # FDIR: what is isolated (FSW_HEALTH stale bits), the wheels failed, its safe hold
    tm["fdir_isolated_mask"] = fdir.isolated_mask() if fdir is not None else 0
    tm["fdir_failed_wheel_mask"] = fdir.failed_wheel_mask() if fdir is not None else 0
    tm["fdir_safe_hold"] = fdir is not None and fdir.safe_hold is not None
    tm["fdir_detections"] = fdir.detections if fdir is not None else 0
    tm["fdir_gate_refused"] = counters["fdir_gate_refused"]
    tm["fdir_momentum_residual_Nms"] = fdir.momentum_residual_Nms if fdir is not None else math.nan
    tm["fdir_css_sum"] = fdir.css_sum if fdir is not None else math.nan
    tm["fdir_fss_css_angle_rad"] = fdir.fss_css_angle_rad if fdir is not None else math.nan
    last = estimation.last_gps_update
    tm["gps_nis"] = last.nis if last is not None else nan
    _put(tm, "mtq_dipole_cmd_Am2", control.dipole_cmd)
    for k, x in enumerate(control.wheel_torque_cmd.tolist()):
        tm[f"wheel_torque_cmd_Nm_{k}"] = float(x)
    return tm
