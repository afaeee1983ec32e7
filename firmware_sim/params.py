"""The flight software's MAVLink parameters: one name (at most 16 characters, the
PARAM_* id limit) for every float gain and limit of `FswConfig`.

Owns the documented mapping parameter id ↔ configuration field (docs/interface.md
lists it) and its order, which is the PARAM_VALUE index. A PARAM_SET is queued into
the running flight software (`FlightSoftware.queue("param", field, value)`) and takes
effect at the start of the next cycle, with every derived constant rebuilt.
"""

from __future__ import annotations

import dataclasses

from firmware_sim.config import FswConfig

# (parameter id, FswConfig field); the order is the PARAM_VALUE index
PARAMS: tuple[tuple[str, str], ...] = (
    ("ATT_KP", "kp_Nm"),
    ("ATT_KD", "kd_Nms"),
    ("ATT_SLEW_MAX", "slew_rate_max_radps"),
    ("BDOT_GAIN", "bdot_gain_Am2s_per_T"),
    ("DUMP_GAIN", "dump_gain_per_s"),
    ("ENERGY_GAIN", "energy_gain"),
    ("THR_MIN", "thrust_min_N"),
    ("THR_MAX", "thrust_max_N"),
    ("THR_ISP", "isp_s"),
    ("EKF_Q_SQRT", "ekf_q_sqrt_m_s1p5"),
    ("MODE_DETUMB_RATE", "detumble_exit_rate_radps"),
    ("MODE_SUN_OK", "sun_point_ok_rad"),
    ("MODE_HOLD_S", "hold_s"),
    ("MODE_POINT_OK", "pointing_ok_rad"),
    ("SENS_TIMEOUT", "sensor_timeout_s"),
    ("BURN_LEAD_S", "burn_lead_s"),
    ("BURN_POINT_OK", "burn_pointing_ok_rad"),
    ("BURN_EST_WIN", "thrust_est_window_s"),
    ("BURN_Q_FRAC", "burn_q_frac"),
    ("VEH_MASS", "mass_kg"),
    ("VEH_DRAG_AREA", "drag_area_m2"),
    ("VEH_DRAG_CD", "drag_cd"),
    ("RW_INERTIA", "wheel_rotor_inertia_kgm2"),
    ("RW_MAX_TORQUE", "wheel_max_torque_Nm"),
    ("RW_MAX_SPEED", "wheel_max_speed_radps"),
    ("MTQ_MAX_DIPOLE", "mtq_max_dipole_Am2"),
    ("MAG_SIGMA", "mag_sigma_nT"),
    ("GYR_ARW", "gyro_arw_rad_sqrts"),
    ("GYR_RRW", "gyro_rrw_rad_s1p5"),
    ("CSS_FULL_SCALE", "css_full_scale_counts"),
    ("CSS_SIGMA", "css_sigma_rad"),
    ("FSS_SIGMA", "fss_sigma_rad"),
    ("GPS_SIGMA_R", "gps_sigma_r_m"),
    ("GPS_SIGMA_V", "gps_sigma_v_mps"),
    ("ACC_SIGMA", "accel_sigma_mps2"),
    ("ACC_BIAS_SIGMA", "accel_bias_sigma_mps2"),
)
FIELD_OF = dict(PARAMS)
PARAM_OF = {f: p for p, f in PARAMS}


def float_fields() -> tuple[str, ...]:
    """Every float field of FswConfig (each must have a parameter)."""
    return tuple(f.name for f in dataclasses.fields(FswConfig) if f.type in ("float", float))


def values(cfg: FswConfig) -> list[tuple[str, float]]:
    """(parameter id, current value) in index order."""
    return [(p, float(getattr(cfg, f))) for p, f in PARAMS]
