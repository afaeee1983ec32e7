"""The control stage: wheel torques, magnetorquer dipoles and the thrust level.

Owns the actuator outputs and the controllers' memory. Detumble and safe run B-dot
on the magnetorquers; sun-point and nominal point with the wheels (PD with slew-rate
limit, firmware_sim.attitude.control) onto the Sun or the velocity-aligned target and
dump wheel momentum through the magnetorquers; nominal flight runs the energy
controller of seed thesis 000 §3.1 at 10 Hz (held in between whatever the tick rate)
and gates the thrust on the pointing; the manoeuvre mode puts the thruster axis on
the burn direction and fires for the burn's ticks (a spin-up burn holds the spin on
the torque axis with the wheels). The stage also books the propellant its thrust
commands used (the flight software's mass estimate). The guarded part is "outputs":
a controller that cannot produce finite commands leaves zeros.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from firmware_sim import manoeuvre as mnv
from firmware_sim import mathutil as mu
from firmware_sim.attitude import control
from firmware_sim.orbit.energy import EnergyControllerSpec, energy_thrust, target_energy
from firmware_sim.orbit.models import specific_energy

THRUST_HOLD_US = 100_000  # thrust level recomputed at 10 Hz, held in between (seed 000 §3.1)


class Control:
    """The controllers of one flight computer and the commands they left. The energy
    target is the configured target orbit's energy, else (None here) the estimated
    orbit's energy when nominal flight first runs."""

    def __init__(self, model, ledger):
        self.ledger = ledger
        self.model = model
        self.energy_spec: EnergyControllerSpec | None = None
        self.propellant_used_kg = 0.0
        self.thrust_axis_error_rad = math.nan
        self.thrust_eci_N = np.zeros(3)  # burn thrust vector commanded last cycle (EKF input)
        self.next_thrust_us = 0
        self.b_prev_body_T = None
        self.wheel_torque_cmd = np.zeros(model.n_wheels)
        self.dipole_cmd = np.zeros(3)
        self.thrust_cmd_N = 0.0
        self.thrust_on = False
        self.energy_wants_thrust = True
        self.q_target = None
        self.att_error_rad = math.nan
        self.energy_error = math.nan
        self.w_body_radps = np.zeros(3)
        self.wheel_speed_radps = np.zeros(model.n_wheels)
        cfg = model.cfg
        if cfg.target_r_eci_m is not None:
            self.set_energy_target(target_energy(np.asarray(cfg.target_r_eci_m), np.asarray(cfg.target_v_eci_mps),
                                                 model.force))

    # ------------------------------------------------------------------ the guarded part

    def snapshot(self, part: str):
        return None

    def finite(self, part: str) -> bool:
        w, d = self.wheel_torque_cmd, self.dipole_cmd
        return math.isfinite(w @ w + d @ d + self.thrust_cmd_N)

    def restore(self, part: str, before) -> None:
        self.zero_outputs()

    def zero_outputs(self) -> None:
        self.wheel_torque_cmd = np.zeros(self.model.n_wheels)
        self.dipole_cmd = np.zeros(3)
        self.thrust_cmd_N = 0.0
        self.thrust_on = False
        self.thrust_eci_N = np.zeros(3)

    # ------------------------------------------------------------------ propellant, energy target

    def mass_kg(self) -> float:
        """Current wet mass: the configured mass less the propellant the thrust commands used."""
        return self.model.cfg.mass_kg - self.propellant_used_kg

    def book_propellant(self, dt: float) -> None:
        """The propellant the last command used over its tick (dm = F dt / (Isp g0))."""
        if self.thrust_on:
            self.propellant_used_kg += self.thrust_cmd_N * dt / (self.model.cfg.isp_s * mnv.G0_MPS2)

    def set_energy_target(self, e_t: float) -> None:
        c = self.model.cfg
        self.energy_spec = EnergyControllerSpec(target_energy_m2ps2=e_t, gain=c.energy_gain,
                                                gain_form=c.energy_gain_form, t_min_N=c.thrust_min_N,
                                                t_max_N=c.thrust_max_N, force=self.model.force,
                                                direction=float(c.energy_direction))

    # ------------------------------------------------------------------ the stage

    def step(self, t_s: float, t_us: int, mode: str, drivers, estimation, burn, tick_us: int) -> tuple:
        """One cycle's commands in `mode`. Inputs: the samples, the estimates, the burn
        in progress (the mode stage's) and the tick. Returns the body rate and wheel
        momenta the controllers used (None, None without an attitude estimate)."""
        model = self.model
        c = model.cfg
        ekf, att = estimation.ekf, estimation.att
        name = mode
        self.wheel_torque_cmd = np.zeros(model.n_wheels)
        self.dipole_cmd = np.zeros(3)
        thrust_was = self.thrust_cmd_N
        self.thrust_on = False
        self.thrust_eci_N = np.zeros(3)
        mag = drivers.fresh("mag", t_s, max_age_s=1.0)
        b_body = mag.value if mag is not None else None
        w = h_w = None
        if att is not None:
            gyro = drivers.fresh("gyro", t_s, max_age_s=1.0)
            w = (gyro.value - att.bias_radps) if gyro is not None else np.zeros(3)
            tach = drivers.fresh("tach", t_s, max_age_s=1.0)
            h_w = (tach.value if tach is not None else np.zeros(model.n_wheels)) * c.wheel_rotor_inertia_kgm2
        if name in ("detumble", "safe"):
            if b_body is not None and self.b_prev_body_T is not None:
                self.dipole_cmd = control.bdot_dipole(self.b_prev_body_T, b_body, tick_us * 1e-6,
                                                      c.bdot_gain_Am2s_per_T, c.mtq_max_dipole_Am2)
        elif name == "manoeuvre":
            hold = self._burn_control(t_s, w, h_w, burn, estimation, tick_us)
            if b_body is not None and h_w is not None and not hold:
                self.dipole_cmd = control.momentum_dump_dipole(b_body, model.wheel_axes.T @ h_w,
                                                               c.dump_gain_per_s, c.mtq_max_dipole_Am2)
        else:
            target = None
            if att is not None:
                if name == "sun_point":
                    s_ref, _ = estimation.references(t_s, drivers)
                    if s_ref is not None:
                        target = control.target_sun(s_ref, c.sun_axis_body, att.q_ib)
                    elif self.q_target is not None:
                        target = control.target_inertial(self.q_target)
                elif name == "nominal" and ekf is not None:
                    target = control.target_velocity(ekf.x[:3], ekf.x[3:], model.thrust_axis_cfg, +1.0,
                                                     model.secondary_axis)
                if target is not None:
                    cmd = control.wheel_control(model.ctrl_spec, att.q_ib, w, h_w, target)
                    self.wheel_torque_cmd = cmd.wheel_torque_Nm
                    self.att_error_rad = cmd.att_error_rad
                    self.q_target = target.q_ib
                    if b_body is not None:
                        h_body = model.wheel_axes.T @ h_w
                        self.dipole_cmd = control.momentum_dump_dipole(b_body, h_body, c.dump_gain_per_s,
                                                                       c.mtq_max_dipole_Am2)
            self.thrust_cmd_N = thrust_was
            if name == "nominal" and ekf is not None:
                if self.energy_spec is None:
                    self.set_energy_target(specific_energy(ekf.x[:3], ekf.x[3:], model.force))
                if t_us >= self.next_thrust_us:
                    # 10 Hz thrust level, held in between whatever the tick rate
                    self.next_thrust_us = t_us - t_us % THRUST_HOLD_US + THRUST_HOLD_US
                    e = energy_thrust(self.energy_spec, ekf.x[:3], ekf.x[3:])
                    self.energy_error = e.e_minus_et_m2ps2
                    self.thrust_cmd_N = e.thrust_t_N
                    self.energy_wants_thrust = not (c.energy_off_when_surplus
                                                    and e.thrust_unclamped_N < c.thrust_min_N)
                # with an external attitude unit the pointing is its business (no gate)
                pointing_ok = c.adcs == "external" or self.att_error_rad < c.pointing_ok_rad
                self.thrust_on = bool(pointing_ok) and self.energy_wants_thrust
        if b_body is not None:
            self.b_prev_body_T = b_body
        return w, h_w

    def keep_rates(self, w_body, h_w) -> None:
        """Keep the body rate and wheel momenta a successful step used (telemetry);
        the cycle calls it after the guarded step, so a failed step leaves the last."""
        if w_body is not None:
            self.w_body_radps = w_body
            self.wheel_speed_radps = h_w / self.model.cfg.wheel_rotor_inertia_kgm2

    def _burn_control(self, t_s: float, w_body, h_w, run, estimation, tick_us: int) -> bool:
        """Manoeuvre mode: thruster axis onto the burn direction; thrust on for n ticks.
        Returns True during a spin-up burn's firing (the wheels keep the spin on the
        torque axis; no momentum dumping)."""
        model = self.model
        c = model.cfg
        ekf, att = estimation.ekf, estimation.att
        if run is None or ekf is None or att is None:
            return False
        r, v = ekf.x[:3], ekf.x[3:]
        d = mnv.burn_direction(run.burn, r, v)
        # roll about the thrust axis left free: the smallest rotation that puts the axis on
        # the burn direction (the shortest slew); ±T̂ turns at the orbit rate, ±ĥ is fixed
        tgt = control.target_sun(d, model.thrust_axis, att.q_ib)
        w_t = mu.cross3(r, v) / (r @ r) if run.burn.direction in ("along", "anti") else np.zeros(3)
        target = control.Target(tgt.q_ib, w_t)
        q_t = tgt.q_ib
        c_ib = mu.quat_to_dcm(att.q_ib)
        self.thrust_axis_error_rad = math.acos(min(1.0, max(-1.0, float((c_ib @ model.thrust_axis) @ d))))
        hold = False
        if run.firing or (run.t_on_s is None and t_s >= run.start_s - 1e-9
                          and self.thrust_axis_error_rad < c.burn_pointing_ok_rad):
            if run.t_on_s is None:
                mnv.start_coast(run, ekf, t_s, self.mass_kg())
                if model.lever_m > 1e-3:
                    run.h_axis_on = model.h_axis(w_body, h_w)
                qb = max(c.ekf_q_sqrt_m_s1p5, c.burn_q_frac * run.burn.thrust_N / self.mass_kg()
                         * math.sqrt(run.burn.duration_s))
                estimation.ekf_spec_burn = dataclasses.replace(model.ekf_spec, q_sqrt_m_s1p5=qb)
                self.ledger.event(t_s, f"{run.label}: thrust on")
            self.thrust_on = True
            self.thrust_cmd_N = min(max(run.burn.thrust_N, c.thrust_min_N), c.thrust_max_N)
            self.thrust_eci_N = self.thrust_cmd_N * (c_ib @ model.thrust_axis)
            run.ticks_fired += 1
            if run.fired:
                run.t_off_s = t_s + tick_us * 1e-6
            hold = run.burn.kind == "spinup"
        if hold:
            # spin-up: the wheels keep the body turning about the torque axis only
            # (manoeuvre.spinup_hold_torque), so the momentum about it changes by the
            # thruster's torque alone (seed 001 Eq. 3.9)
            u = mnv.spinup_hold_torque(w_body, model.wheel_axes.T @ h_w, model.inertia, model.torque_axis, c.kd_Nms)
            tau_w = -(model.ctrl_spec.wheel_pinv @ u)
            peak = float(np.max(np.abs(tau_w)))
            if peak > c.wheel_max_torque_Nm:
                tau_w = tau_w * (c.wheel_max_torque_Nm / peak)
            self.wheel_torque_cmd = tau_w
        else:
            cmd = control.wheel_control(model.ctrl_spec, att.q_ib, w_body, h_w, target)
            self.wheel_torque_cmd = cmd.wheel_torque_Nm
            self.att_error_rad = cmd.att_error_rad
        self.q_target = q_t
        return hold
