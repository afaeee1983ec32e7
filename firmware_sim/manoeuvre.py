"""Manoeuvres of the flight software: the burn schedule, the manoeuvre mode's pointing and
thrust, and in-flight thrust determination (seed thesis 001 §3; extract-001 §5).

Owns one burn from plan to result. A `BurnConfig` (start time, or centring on an
argument of latitude θ_c after `not_before_s`) becomes a `BurnRun` when its start is
fixed; the flight software slews the thruster axis onto the burn direction (±T̂
along-track, ±ĥ orbit normal, seed 001 Eq. 2.8) `burn_lead_s` ahead, fires for exactly
round(duration / tick) ticks at a constant level, then returns to the previous mode.
During the burn and for `thrust_est_window_s` after it, the thrust is estimated four
ways: from the RAAN change of the orbit EKF state (seed 001 Eq. 3.4, and referenced to
a coasting copy of the onboard model started at thrust-on), from the energy change
(along-track burns), from the accelerometer, and from the spin-up about the torque axis
of an offset thruster (seed 001 Eq. 3.9 on the total angular momentum J ω + h_w about
the torque axis; during a `spinup` burn the wheels keep the rate on that axis, which
makes the momentum about it change by the thruster's torque alone). Everything here is
driven by the cycle's own estimates and times, never by a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from firmware_sim.config import BurnConfig
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.orbit.elements import rv_to_elements
from firmware_sim.orbit.models import P_CDA_M, ForceModelSpec, drag_accel
from firmware_sim.thrust import (BurnPlan, ThrustEstimate, accel_thrust, along_track_thrust,
                                 burn_direction_eci, next_burn_start, raan_thrust,
                                 raan_thrust_coast_referenced, spinup_thrust)

G0_MPS2 = 9.80665  # standard gravity, the definition of Isp (CGPM 1901)
DIRECTION_AXIS = {"along": "+T", "anti": "-T", "normal": "+h", "antinormal": "-h"}
DIRECTION_CODE = ("along", "anti", "normal", "antinormal")   # MAVLink command param order
KIND_CODE = ("along_track", "raan", "spinup")
ESTIMATORS = ("raan", "raan_coast", "along", "accel", "spinup")
LONG_BURN_S = 60.0   # burns longer than this sample their arc at 1 Hz instead of every tick


def plan_of(burn: BurnConfig, theta_c_rad: float = 0.0) -> BurnPlan:
    return BurnPlan(burn.thrust_N, burn.duration_s, theta_c_rad, DIRECTION_AXIS[burn.direction])


def burn_start_s(burn: BurnConfig, t_s: float, r_eci_m, v_eci_mps, lead_s: float) -> float:
    """Start time of a burn planned at `t_s`: its `start_s`, or the next pass whose middle
    falls on the argument of latitude θ_c (firmware_sim.thrust.planner), no earlier than
    `not_before_s` nor than one slew lead from now."""
    earliest = max(burn.not_before_s, t_s + lead_s)
    if burn.start_s is not None:
        return max(burn.start_s, burn.not_before_s)
    plan = plan_of(burn, math.radians(burn.true_latitude_deg))
    start = next_burn_start(plan, t_s, r_eci_m, v_eci_mps)
    el = rv_to_elements(r_eci_m, v_eci_mps)
    period_s = 2.0 * math.pi * el.r_m ** 2 / el.h_m2ps   # θ̇ = h/r² (seed 001 Eq. 2.6, unperturbed)
    for _ in range(64):   # bounded: at most 64 revolutions ahead
        if start >= earliest:
            break
        start += period_s
    return start


def burn_direction(burn: BurnConfig, r_eci_m, v_eci_mps) -> np.ndarray:
    """Unit burn direction in ECI now (±T̂ or ±ĥ of the estimated orbit)."""
    return burn_direction_eci(plan_of(burn), r_eci_m, v_eci_mps)


@dataclass
class BurnRun:
    """Mutable state of one burn, from its fixed start to its final estimates."""

    burn: BurnConfig
    label: str                      # "burn 0", "ground burn 1"
    start_s: float                  # planned start (thrust on from the first pointed tick at or after it)
    n_ticks: int                    # ticks the thruster is on
    ticks_fired: int = 0
    t_on_s: float | None = None
    t_off_s: float | None = None
    mass_on_kg: float = math.nan
    x_on: np.ndarray | None = None              # orbit EKF state at thrust-on
    coast: orbit_ekf.OrbitEkfState | None = None  # onboard model without thrust, from x_on
    coast_t_s: list = field(default_factory=list)   # coast samples over the burn (each tick)
    coast_el: list = field(default_factory=list)
    burn_t_s: list = field(default_factory=list)    # EKF states over the burn (each tick)
    burn_x: list = field(default_factory=list)
    raan_coast_off: float = math.nan            # Ω of the coasting copy at thrust-off
    accel_body: list = field(default_factory=list)
    last_accel_t_s: float = -math.inf
    h_axis_on: float = math.nan                 # â·(Jω + h_w) at thrust-on
    h_axis_last: float = math.nan               # â·(Jω + h_w) at the last valid gyro sample of the burn
    t_h_last_s: float = math.nan                # and its cycle time (a saturated gyro ends the record early)
    estimates: dict = field(default_factory=dict)  # estimator -> ThrustEstimate
    finished: bool = False

    @property
    def firing(self) -> bool:
        return self.t_on_s is not None and self.ticks_fired < self.n_ticks

    @property
    def fired(self) -> bool:
        return self.n_ticks > 0 and self.ticks_fired >= self.n_ticks

    def sign(self) -> float:
        """+1 when the burn direction is the positive axis of its estimator."""
        return -1.0 if self.burn.direction in ("anti", "antinormal") else 1.0


def start_coast(run: BurnRun, ekf_state: orbit_ekf.OrbitEkfState, t_s: float, mass_kg: float) -> None:
    """Thrust-on: remember the EKF state and start the coasting reference from it."""
    run.t_on_s = t_s
    run.mass_on_kg = mass_kg
    run.x_on = ekf_state.x.copy()
    run.coast = orbit_ekf.OrbitEkfState(t_s, ekf_state.x.copy(), np.zeros((6, 6)))
    _sample_burn(run, t_s, ekf_state.x)


def _sample_burn(run: BurnRun, t_s: float, x_ekf: np.ndarray) -> None:
    run.coast_t_s.append(t_s)
    run.coast_el.append(rv_to_elements(run.coast.x[:3], run.coast.x[3:]))
    run.burn_t_s.append(t_s)
    run.burn_x.append(x_ekf.copy())


def step_coast(run: BurnRun, spec: orbit_ekf.OrbitEkfSpec, ekf_state: orbit_ekf.OrbitEkfState,
               dt_s: float, t_s: float, mass_kg: float) -> None:
    """Advance the coasting reference one tick with the onboard model, thrust off
    (its covariance is not used); sample it while the thrust of the last tick was on."""
    if run.coast is None:
        return
    orbit_ekf.predict(spec, run.coast, dt_s, 0.0, mass_kg)
    if run.t_off_s is None or t_s <= run.t_off_s + 1e-9:
        at_off = run.t_off_s is not None
        # every tick for short burns; at 1 Hz for long ones (bounded work per cycle: the
        # estimators integrate over all samples), always at cut-off
        step = dt_s if run.burn.duration_s <= LONG_BURN_S else 1.0
        k = (t_s - run.t_on_s) / step
        if at_off or abs(k - round(k)) < 1e-6:
            _sample_burn(run, t_s, ekf_state.x)
        if at_off:
            run.raan_coast_off = run.coast_el[-1].raan_rad


def _raan_sigma(x: np.ndarray, P: np.ndarray) -> float:
    """1σ of Ω from the EKF covariance, σ² = J P Jᵀ with J = ∂Ω/∂x by central differences."""
    J = np.zeros(6)
    for i in range(6):
        h = 1e-3 if i < 3 else 1e-6
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        dp = rv_to_elements(xp[:3], xp[3:]).raan_rad - rv_to_elements(xm[:3], xm[3:]).raan_rad
        J[i] = math.remainder(dp, 2.0 * math.pi) / (2.0 * h)
    return float(math.sqrt(max(J @ P @ J, 0.0)))


def orbit_estimates(run: BurnRun, ekf_state: orbit_ekf.OrbitEkfState, t_s: float, force: ForceModelSpec,
                    truth_N: float | None) -> None:
    """Orbit-change estimates after a GPS update at `t_s` (seed 001 estimates every 1 s)."""
    if run.x_on is None or t_s <= run.t_on_s:
        return
    x, P = ekf_state.x, ekf_state.P
    sd = np.sqrt(np.maximum(np.diag(P), 0.0))
    el_now = rv_to_elements(x[:3], x[3:])
    mass = run.mass_on_kg
    s = run.sign()
    truth = None if truth_N is None else s * truth_N
    if run.burn.direction in ("normal", "antinormal"):
        sig_raan = _raan_sigma(x, P)
        el_on = rv_to_elements(run.x_on[:3], run.x_on[3:])
        during = run.t_off_s is None or t_s <= run.t_off_s + 1e-9
        if during:
            # Eq. 3.4 holds while the thrust is on (it integrates dΩ/dt up to θ_f)
            run.estimates["raan"] = _signed(raan_thrust(el_on, el_now, mass, sigma_raan_rad=sig_raan,
                                                        truth_N=truth), s)
        if len(run.coast_t_s) >= 2:
            el_ref = el_now
            if not during:
                # after cut-off the natural drift since thrust-off is the coast's: remove it
                drift = run.coast.x  # current coast state
                el_c = rv_to_elements(drift[:3], drift[3:])
                el_ref = el_now._replace(raan_rad=el_now.raan_rad - (el_c.raan_rad - run.raan_coast_off))
            run.estimates["raan_coast"] = _signed(raan_thrust_coast_referenced(
                run.coast_t_s, run.coast_el, el_ref, mass, sigma_raan_rad=sig_raan, truth_N=truth), s)
    elif run.burn.direction in ("along", "anti") and len(run.burn_t_s) >= 2:
        t = list(run.burn_t_s)
        xs = list(run.burn_x)
        if run.t_off_s is not None and t_s > run.t_off_s + 1e-9:
            # after cut-off the energy is the coast's (drag aside): the current, better
            # converged estimate stands in for the state at thrust-off
            xs[-1] = x.copy()
        else:
            t.append(t_s)
            xs.append(x.copy())
        arr = np.array(xs)
        run.estimates["along"] = _signed(along_track_thrust(
            np.array(t), arr[:, :3], arr[:, 3:], mass, force=force,
            sigma_r_m=float(np.mean(sd[:3])), sigma_v_mps=float(np.mean(sd[3:])), truth_N=truth), s)


def accel_estimate(run: BurnRun, thrust_axis_body, mass_kg: float, a_drag_body, sigma_a: float,
                   sigma_bias: float, truth_N: float | None) -> None:
    if not run.accel_body:
        return
    run.estimates["accel"] = accel_thrust(np.array(run.accel_body), thrust_axis_body, mass_kg,
                                          a_drag_body_mps2=a_drag_body, sigma_a_mps2=sigma_a,
                                          sigma_bias_mps2=sigma_bias, truth_N=truth_N)


def torque_axis(thruster_position_body_m, com_body_m, thrust_axis_body) -> tuple[np.ndarray, float]:
    """Unit torque axis â and lever ℓ = |(r_thr − r_cm) × f̂| (seed 001 §3.2)."""
    f = np.asarray(thrust_axis_body, float)
    f = f / np.linalg.norm(f)
    m = np.cross(np.asarray(thruster_position_body_m, float) - np.asarray(com_body_m, float), f)
    lever = float(np.linalg.norm(m))
    return (m / lever if lever > 0 else np.zeros(3)), lever


def spinup_hold_torque(w_body_radps, h_wheels_body_Nms, inertia_kgm2, axis_body, kd_Nms) -> np.ndarray:
    """Body torque [N m] the wheels apply during a spin-up burn: with P = I − â âᵀ,
    u = P (ω × (J ω + h_w) − k_d ω). It cancels the gyroscopic torque across the torque
    axis â and damps the rate across it, and has no component along â, so ω stays on
    â. Then â is fixed in inertial space and, in body axes, d/dt(â·H) = â·τ − â·(ω × H)
    = â·τ (Euler's equation, Markley & Crassidis 2014 eq. 3.147, with ω ∥ â): the
    momentum about â changes by the thruster's torque ℓF alone, which Eq. 3.9 needs."""
    a = np.asarray(axis_body, float)
    w = np.asarray(w_body_radps, float)
    h = np.asarray(inertia_kgm2, float) @ w + np.asarray(h_wheels_body_Nms, float)
    u = np.cross(w, h) - kd_Nms * w
    return u - a * float(a @ u)


def spinup_estimate(run: BurnRun, h_axis_off: float, t_off_s: float, inertia_axis: float, lever_m: float,
                    sigma_w: float, truth_N: float | None) -> None:
    """Seed 001 Eq. 3.9 on the momentum about â: F = I_a (ω_f − ω_i)/(ℓ Δt), with the
    equivalent rates ω = â·(J ω + h_w)/I_a."""
    if not math.isfinite(run.h_axis_on) or lever_m < 1e-3:
        return
    run.estimates["spinup"] = spinup_thrust(run.h_axis_on / inertia_axis, h_axis_off / inertia_axis,
                                            run.t_on_s, t_off_s, inertia_axis, lever_m,
                                            sigma_w_radps=sigma_w, truth_N=truth_N)


def drag_body(force: ForceModelSpec, x_eci: np.ndarray, c_ib: np.ndarray, mass_kg: float) -> np.ndarray:
    """Onboard drag acceleration in body axes (the accelerometer senses it too)."""
    p = force.packed.copy()
    p[P_CDA_M] = force.cd_area_m2 / mass_kg
    return c_ib.T @ drag_accel(x_eci[:3], x_eci[3:], p)


def _signed(est: ThrustEstimate, s: float) -> ThrustEstimate:
    """Estimators return the component along the positive axis; report the thrust."""
    return ThrustEstimate(s * est.thrust_N, est.sigma_N,
                          None if est.error_N is None else s * est.error_N, est.error_pct)


def best_estimate(run: BurnRun) -> ThrustEstimate | None:
    """The estimate the ground sees first: coast-referenced RAAN, energy, accelerometer, spin-up."""
    for k in ("raan_coast", "along", "raan", "accel", "spinup"):
        if k in run.estimates:
            return run.estimates[k]
    return None


def summary_text(run: BurnRun) -> str:
    est = best_estimate(run)
    if est is None:
        return f"{run.label}: no thrust estimate"
    return f"{run.label}: F={est.thrust_N * 1e3:.4g} mN +-{est.sigma_N * 1e3:.2g}"
