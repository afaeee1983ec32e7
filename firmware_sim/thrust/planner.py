"""Burn planning for the thrust-characterisation manoeuvres (seed thesis 001
§3, §7): a burn of given thrust level, duration and direction, centred on an
argument of latitude θ_c = ω + ν.  Owns the start time of the next such burn,
from the current osculating state, with the angular rate θ̇ = h/r² (Gauss,
seed thesis 001 Eq. 2.6 without perturbations; exact for the circular orbit,
the planning error for e = 0.005 is ≲ 2e of the burn arc).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_sim.orbit.elements import rv_to_elements


@dataclass(frozen=True)
class BurnPlan:
    """``thrust_N`` level, ``duration_s``, ``theta_c_rad`` centre argument of
    latitude, ``direction`` frame axis: "+h", "-h" (orbit normal), "+T", "-T"."""
    thrust_N: float
    duration_s: float
    theta_c_rad: float
    direction: str = "+h"


def next_burn_start(plan: BurnPlan, t_now_s: float, r_eci_m, v_eci_mps) -> float:
    """Start time [s] of the next burn whose middle falls on θ_c."""
    el = rv_to_elements(r_eci_m, v_eci_mps)
    theta_dot = el.h_m2ps / el.r_m ** 2
    half_arc = 0.5 * plan.duration_s * theta_dot
    to_go = (plan.theta_c_rad - half_arc - el.u_rad) % (2.0 * np.pi)
    return t_now_s + to_go / theta_dot


def burn_active(plan: BurnPlan, t_s: float, t_start_s: float) -> bool:
    """True while the burn started at ``t_start_s`` is on."""
    return t_start_s <= t_s < t_start_s + plan.duration_s


def burn_direction_eci(plan: BurnPlan, r_eci_m, v_eci_mps) -> np.ndarray:
    """Unit thrust direction in ECI for the plan's frame axis: ±ĥ (orbit normal,
    LVLH, seed 001 Eq. 2.8) or ±T̂ (NTW along-track, seed 000 §2.1)."""
    r = np.asarray(r_eci_m, float)
    v = np.asarray(v_eci_mps, float)
    axes = {"h": np.cross(r, v), "T": v}
    sign = {"+": 1.0, "-": -1.0}
    if len(plan.direction) != 2 or plan.direction[0] not in sign or plan.direction[1] not in axes:
        raise ValueError(f"unknown burn direction {plan.direction!r}")
    u = axes[plan.direction[1]]
    return sign[plan.direction[0]] * u / np.linalg.norm(u)
