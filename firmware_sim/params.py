"""The flight software's MAVLink parameters and command fields: names, ranges, reasons.

Owns the documented mapping parameter id (at most 16 characters, the PARAM_* id
limit) ↔ configuration field for every float gain and limit of `FswConfig`, its
order (the PARAM_VALUE index), the range [min, max] each value must lie in before it
is applied, with the physical reason for each bound, and the ranges of the fields of
the ground commands (the burn of `MAV_CMD_USER_1`). docs/interface.md lists them. A
range is fixed when the flight software starts, from the configuration it started
with (so a series of sets cannot walk a bound away), and always contains the
configured value. A PARAM_SET in range is queued into the running flight software
(`FlightSoftware.queue("param", field, value)`) and takes effect at the start of the
next cycle, with every derived constant rebuilt; NaN, ±inf and values out of range
are refused before anything is queued.
"""

from __future__ import annotations

import dataclasses
import math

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
    ("MODE_END_CHK_S", "end_check_period_s"),
    ("MAG_SYS", "mag_sys_nT"),
    ("CSS_SYS", "css_sys_rad"),
    ("ATT_CORR_S", "att_sys_corr_s"),
)
FIELD_OF = dict(PARAMS)
PARAM_OF = {f: p for p, f in PARAMS}

DAY_S = 86400.0
# A control gain may be retuned by up to this factor of the configured one: beyond,
# any error saturates the actuator (bang-bang control) and no tuning needs that.
GAIN_FACTOR = 1.0e3
# A data-sheet noise figure wrong by more than this factor is a typo, not a retune;
# and a sigma of zero claims a perfect sensor, which makes a filter's covariance singular.
SIGMA_FACTOR = 1.0e3
# The thrust limit may be raised to this multiple of the configured thruster's maximum
# (an under-rated part), not further: the valve cannot give more.
THRUST_FACTOR = 3.0
# The flight team knows the vehicle's mass to better than this factor; outside it the
# orbit EKF's drag and the Δv book-keeping would be wrong by more than what they serve.
MASS_FACTOR = 2.0
# Hardware limits (wheel inertia, torque and speed, magnetorquer dipole, the sun
# sensors' full scale, the drag area) may be corrected by this factor of the
# configured part: a larger correction is a different part, configured at start.
PART_FACTOR = 10.0


def _around(factor: float, lo_floor: float = 0.0):
    """[nominal / factor, nominal * factor], for a strictly positive quantity."""
    return lambda nom: (max(nom / factor, lo_floor), nom * factor)


def _gain(floor: float):
    """[0, GAIN_FACTOR * nominal]: a gain is >= 0, a negative one drives away from the
    target (B-dot with k < 0 pumps the rate up); ``floor`` keeps a zero nominal tunable."""
    return lambda nom: (0.0, max(GAIN_FACTOR * nom, floor))


def _angle():
    """(0, pi] rad: a threshold on an angle; 0 would never be met."""
    return lambda nom: (1e-6, math.pi)


def _duration(lo_s: float = 0.0, hi_s: float = DAY_S):
    """[lo, hi] s; longer than a day blocks the mode logic or a burn for a whole mission day."""
    return lambda nom: (lo_s, hi_s)


# parameter -> nominal value -> (min, max); each entry says why
_RANGE = {
    "ATT_KP": _gain(1.0),
    "ATT_KD": _gain(1.0),
    # > 0: a zero rate limit freezes every slew; 0.5 rad/s (29 deg/s) is beyond what a
    # CubeSat's wheel momentum can give its body
    "ATT_SLEW_MAX": lambda nom: (1e-5, 0.5),
    "BDOT_GAIN": _gain(1.0e9),
    "DUMP_GAIN": _gain(1.0),
    "ENERGY_GAIN": _gain(1.0e9),
    # [0, THRUST_FACTOR * max]; also <= THR_MAX (checked against the current value)
    "THR_MIN": lambda nom: (0.0, nom),   # replaced in ranges(): needs the thruster's max
    # > 0 (a zero limit is no thruster) and <= THRUST_FACTOR * the configured maximum
    "THR_MAX": lambda nom: (1e-9, THRUST_FACTOR * nom),
    # > 0: propellant use divides by it; cold gas ~60 s, gridded ion engines < 1e4 s
    "THR_ISP": lambda nom: (10.0, 1.0e4),
    # process noise >= 0 (zero trusts the force model exactly); the floor keeps it tunable
    "EKF_Q_SQRT": _gain(1.0),
    # > 0 or detumble never ends; above 0.5 rad/s "detumbled" means nothing
    "MODE_DETUMB_RATE": lambda nom: (1e-6, 0.5),
    "MODE_SUN_OK": _angle(),
    "MODE_HOLD_S": _duration(),
    "MODE_POINT_OK": _angle(),
    # > 0, else every sensor is stale at once; an hour without data is a failure, not a gap
    "SENS_TIMEOUT": _duration(1e-3, 3600.0),
    "BURN_LEAD_S": _duration(),
    "BURN_POINT_OK": _angle(),
    "BURN_EST_WIN": _duration(),
    # a fraction of the commanded acceleration as EKF process noise: >= 0, at most 10x it
    "BURN_Q_FRAC": lambda nom: (0.0, 10.0),
    "VEH_MASS": _around(MASS_FACTOR),
    # >= 0 (no negative drag); a drag area PART_FACTOR times the configured one is another vehicle
    "VEH_DRAG_AREA": lambda nom: (0.0, max(PART_FACTOR * nom, 1.0)),
    # free-molecular flow gives 2 to 4; 0..10 leaves room for a fitted value
    "VEH_DRAG_CD": lambda nom: (0.0, 10.0),
    # > 0: wheel speeds are momentum / inertia
    "RW_INERTIA": _around(PART_FACTOR),
    "RW_MAX_TORQUE": _around(PART_FACTOR),
    "RW_MAX_SPEED": _around(PART_FACTOR),
    # >= 0 (0: magnetorquers off); more than PART_FACTOR times the part is another part
    "MTQ_MAX_DIPOLE": lambda nom: (0.0, max(PART_FACTOR * nom, 1e-3)),
    "MAG_SIGMA": _around(SIGMA_FACTOR),
    "GYR_ARW": _around(SIGMA_FACTOR),
    "GYR_RRW": _around(SIGMA_FACTOR),
    # > 0: sun-sensor counts are divided by it
    "CSS_FULL_SCALE": _around(PART_FACTOR),
    "CSS_SIGMA": _around(SIGMA_FACTOR),
    "FSS_SIGMA": _around(SIGMA_FACTOR),
    "GPS_SIGMA_R": _around(SIGMA_FACTOR),
    "GPS_SIGMA_V": _around(SIGMA_FACTOR),
    "ACC_SIGMA": _around(SIGMA_FACTOR),
    "ACC_BIAS_SIGMA": _around(SIGMA_FACTOR),
    # > 0, or every cycle checks; longer than a day ends a phase a day late
    "MODE_END_CHK_S": _duration(1e-3),
    # >= 0 (0: the error taken as white); the floors keep a zero nominal tunable
    "MAG_SYS": lambda nom: (0.0, max(SIGMA_FACTOR * nom, 1.0e4)),
    "CSS_SYS": lambda nom: (0.0, max(SIGMA_FACTOR * nom, 0.1)),
    # >= 0 s: 0 takes the correlated error as white; a day is beyond any error's memory in LEO
    "ATT_CORR_S": _duration(),
}


def float_fields() -> tuple[str, ...]:
    """Every float field of FswConfig (each must have a parameter)."""
    return tuple(f.name for f in dataclasses.fields(FswConfig) if f.type in ("float", float))


def values(cfg: FswConfig) -> list[tuple[str, float]]:
    """(parameter id, current value) in index order."""
    return [(p, float(getattr(cfg, f))) for p, f in PARAMS]


def ranges(cfg: FswConfig) -> dict[str, tuple[float, float]]:
    """Parameter id -> (min, max) for a flight software started with ``cfg``; each
    range is widened to contain the configured value, which is what the flight team
    wrote and runs with."""
    out = {}
    for name, field in PARAMS:
        nom = float(getattr(cfg, field))
        lo, hi = _RANGE[name](abs(nom) if math.isfinite(nom) else 0.0)
        if name == "THR_MIN":
            lo, hi = 0.0, THRUST_FACTOR * float(cfg.thrust_max_N)
        if math.isfinite(nom):
            lo, hi = min(lo, nom), max(hi, nom)
        out[name] = (lo, hi)
    return out


def consistency_refusal(name: str, value: float, cfg: FswConfig) -> str | None:
    """Why ``value`` may not be set given the other current parameters, or None: the
    thruster's minimum may not exceed its maximum."""
    if name == "THR_MIN" and value > cfg.thrust_max_N:
        return f"THR_MIN = {value:.4g} refused: above THR_MAX = {cfg.thrust_max_N:.4g}"
    if name == "THR_MAX" and value < cfg.thrust_min_N:
        return f"THR_MAX = {value:.4g} refused: below THR_MIN = {cfg.thrust_min_N:.4g}"
    return None


# ------------------------------------------------------------------ command fields

# Longest burn a ground command may ask for: a day of continuous thrust is more than
# any CubeSat propulsion's budget.
BURN_DURATION_MAX_S = DAY_S
# Latest start of a ground-commanded burn: a week ahead; beyond, the orbit the burn
# was planned on has changed past what a timed burn assumes.
BURN_DELAY_MAX_S = 7.0 * DAY_S


def burn_field_ranges(cfg: FswConfig) -> dict[str, tuple[float, float]]:
    """Burn command field -> (min, max) with the flight software's current thruster
    limit: thrust > 0 and at most THR_MAX; duration > 0 (one tick at least rounds
    it); delay >= 0 (0: one BURN_LEAD_S from now)."""
    return {"duration_s": (1e-3, BURN_DURATION_MAX_S),
            "thrust_N": (1e-12, float(cfg.thrust_max_N)),
            "delay_s": (0.0, BURN_DELAY_MAX_S)}
