"""The modes stage: sensor health, the mode sequence and the burn plan.

Owns the mode and everything that decides it. The stale mask (FSW_HEALTH) flags a
fitted sensor without a valid sample for sensor_timeout_s and any device whose input
was refused lately; the cycle is degraded with a missing attitude sensor, no orbit
after 10 s, a stale device or a recent fault. The sequence steps detumble → sun-point
→ nominal (each condition held for hold_s), falls to safe when an attitude sensor
goes silent or FDIR holds it safe (a lasting isolation, wheels that no longer span
three axes) and comes back when that is over (unless safe was commanded). Burns
(planned in the configuration or commanded from the ground) are planned one slew
lead ahead, fly in the manoeuvre mode, are aborted when the thruster axis is not on
the burn direction in time, and end after the thrust-estimation window. A phase that
ends on its target (cfg.end_on_target_energy) is declared done here, from the orbit
estimate's energy against the target, after the cycle's commands (`end_check`): the
event says when, by how much and with what 1σ, and the next mode of the sequence
stops the thrust from the following cycle on.
"""

from __future__ import annotations

import math

from firmware_sim import manoeuvre as mnv
from firmware_sim import mathutil as mu
from firmware_sim.config import MODE_ID, MODES, BurnConfig
from firmware_sim.orbit.energy import energy_sigma_m2ps2, target_reached
from firmware_sim.orbit.models import specific_energy

# FSW_HEALTH.stale_sensor_mask bit of each driver (protocols/cubesat.dbc)
STALE_BIT = {"gps": 0, "mag": 1, "css": 2, "fss": 3, "gyro": 4, "accel": 5, "tach": 6}


class Modes:
    """The mode logic of one flight computer and the burn it plans or flies."""

    def __init__(self, cfg, ledger):
        self.ledger = ledger
        self.model = None   # the model block in force, set by the cycle
        # "manoeuvre" is entered for burns, not stepped into
        self.sequence = [m for m in cfg.mode_sequence if m != "manoeuvre"] or ["nominal"]
        self.seq_index = 0
        self.mode = MODE_ID[self.sequence[0]]
        self.mode_since_s = 0.0
        self.cond_since: float | None = None
        self.safe_commanded = False
        self.degraded = False
        self.stale_mask = 0
        # manoeuvres
        self.burn_queue: list[BurnConfig] = list(cfg.burns)
        self.burn_index = 0
        self.burn: mnv.BurnRun | None = None
        self.last_burn: mnv.BurnRun | None = None
        self.mode_before_burn: str | None = None
        # the phase's end on its target (end_check): when it was declared, the estimate's
        # E − E_t and its 1σ then
        self.target_reached_t_s: float | None = None
        self.target_energy_error_m2ps2 = math.nan
        self.target_energy_sigma_m2ps2 = math.nan
        self._end_check_period = None

    @property
    def name(self) -> str:
        return MODES[self.mode]

    def enter(self, mode: str, t_s: float, why: str) -> None:
        self.mode = MODE_ID[mode]
        self.mode_since_s = t_s
        self.cond_since = None
        self.ledger.event(t_s, f"mode {mode}: {why}")

    def go_safe(self, t_s: float, why: str) -> None:
        """A lasting failure: the burn aborted, safe mode (if not already safe)."""
        if MODES[self.mode] != "safe":
            self.abort_burn(t_s, why)
            self.enter("safe", t_s, why)

    def _held(self, cond: bool, t_s: float) -> bool:
        """True once `cond` has held for hold_s without a break."""
        if not cond:
            self.cond_since = None
            return False
        if self.cond_since is None:
            self.cond_since = t_s
        return t_s - self.cond_since >= self.model.cfg.hold_s

    def _advance(self, t_s: float, why: str) -> None:
        if self.seq_index + 1 < len(self.sequence):
            self.seq_index += 1
            self.enter(self.sequence[self.seq_index], t_s, why)

    # ------------------------------------------------------------------ the stage

    def sensor_health(self, t_s: float, drivers) -> None:
        """Stale mask: a fitted sensor without a valid sample for sensor_timeout_s, or
        any device whose frames were refused within sensor_timeout_s."""
        cfg = self.model.cfg
        mask = 0
        for key in cfg.sensors_fitted:
            if key in STALE_BIT and drivers.silent(key, t_s):
                mask |= 1 << STALE_BIT[key]
        for key, t_rej in drivers.last_rejected_t.items():
            if key in STALE_BIT and t_s - t_rej < cfg.sensor_timeout_s:
                mask |= 1 << STALE_BIT[key]
        for key in drivers.isolated:   # isolated by FDIR: not to be used, as if stale
            if key in STALE_BIT:
                mask |= 1 << STALE_BIT[key]
        self.stale_mask = mask

    def step(self, t_s: float, drivers, ekf, att, att_error_rad: float, troubled: bool,
             fdir_hold: str | None = None) -> None:
        """The mode logic of one cycle. Inputs: the samples, the orbit and attitude
        estimates (None before they exist), the last pointing error, whether a
        stage failed or input was refused lately, and why FDIR holds the spacecraft
        safe (None: it does not)."""
        c = self.model.cfg
        name = MODES[self.mode]
        gyro = drivers.fresh("gyro", t_s, max_age_s=1.0)
        mag = drivers.fresh("mag", t_s, max_age_s=1.0)
        self.degraded = ((c.adcs != "external" and (gyro is None or mag is None))
                         or (ekf is None and t_s > 10.0) or self.stale_mask != 0
                         or troubled)
        silent = ("gyro" in c.sensors_fitted and drivers.silent("gyro", t_s)) or \
            ("mag" in c.sensors_fitted and drivers.silent("mag", t_s))
        if name != "safe" and silent:
            self.abort_burn(t_s, "attitude sensor timeout")
            self.enter("safe", t_s, "attitude sensor timeout")
            return
        if name != "safe" and fdir_hold is not None:
            self.go_safe(t_s, f"FDIR: {fdir_hold}")
            return
        if name == "safe":
            if not self.safe_commanded and fdir_hold is None and gyro is not None and mag is not None and self._held(True, t_s):
                self.enter(self.sequence[self.seq_index], t_s, "sensors back")
            return
        if name == "detumble":
            rate = mu.norm3(gyro.value) if gyro is not None else math.inf
            if self._held(rate < c.detumble_exit_rate_radps, t_s):
                self._advance(t_s, f"rate {math.degrees(rate):.2f} deg/s")
            return
        if name == "sun_point" and self.burn is None:
            ok = att is not None and att_error_rad < c.sun_point_ok_rad
            if self._held(ok, t_s) and ekf is not None:
                self._advance(t_s, "Sun acquired")
        self._burn_logic(t_s, ekf, drivers.tick_us)

    def end_check(self, t_s: float, ekf, energy_spec) -> bool:
        """After a cycle in nominal flight: at the first cycle of each end-check period,
        whether the orbit estimate's energy has reached the energy law's target; if so
        the phase is declared done (event, the next mode of the sequence). Runs on the
        cycle's final state, so a path that composes the cycle's kernels (the bench's
        express ticks) calls it after the same cycle with the same result. Returns True
        on the cycle it declares."""
        c = self.model.cfg
        if (not c.end_on_target_energy or self.target_reached_t_s is not None or ekf is None
                or energy_spec is None or MODES[self.mode] != "nominal"):
            return False
        period = int(round(t_s * 1e6)) // int(round(c.end_check_period_s * 1e6))
        if period == self._end_check_period:
            return False
        self._end_check_period = period
        e_t = energy_spec.target_energy_m2ps2
        e_est = specific_energy(ekf.x[:3], ekf.x[3:], self.model.force)
        if not target_reached(e_est, e_t, c.energy_direction):
            return False
        self.target_reached_t_s = t_s
        self.target_energy_error_m2ps2 = e_est - e_t
        self.target_energy_sigma_m2ps2 = energy_sigma_m2ps2(ekf.x, ekf.P)
        self.ledger.event(t_s, f"target reached: E-Et {self.target_energy_error_m2ps2:+.1f} "
                               f"s {self.target_energy_sigma_m2ps2:.1f} m2/s2")
        self._advance(t_s, "orbit target energy reached")
        return True

    # ------------------------------------------------------------------ manoeuvres

    def _burn_logic(self, t_s: float, ekf, tick_us: int) -> None:
        """Plan the next burn, enter the manoeuvre mode one slew lead ahead, leave it after."""
        c = self.model.cfg
        if self.burn is None and self.burn_index < len(self.burn_queue) and ekf is not None:
            b = self.burn_queue[self.burn_index]
            if t_s >= max(b.not_before_s, -math.inf if b.start_s is None else b.start_s) - c.burn_lead_s:
                self.plan_burn(b, t_s, f"burn {self.burn_index}", ekf, tick_us)
                self.burn_index += 1
        run = self.burn
        if run is None:
            return
        name = MODES[self.mode]
        if name != "manoeuvre" and run.t_on_s is None and t_s >= run.start_s - c.burn_lead_s:
            self.mode_before_burn = name
            self.enter("manoeuvre", t_s, f"{run.label} in {run.start_s - t_s:.0f} s")
        elif run.t_on_s is None and t_s > run.start_s + c.burn_lead_s:
            self.abort_burn(t_s, "thruster axis not on the burn direction")
        elif name == "manoeuvre" and run.fired:
            self.enter(self.mode_before_burn or self.sequence[self.seq_index], t_s, f"{run.label} done")
        if run.fired and t_s >= run.t_off_s + c.thrust_est_window_s:
            self._finish_burn(t_s)

    def plan_burn(self, b: BurnConfig, t_s: float, label: str, ekf, tick_us: int) -> None:
        dt = tick_us * 1e-6
        start = mnv.burn_start_s(b, t_s, ekf.x[:3], ekf.x[3:], self.model.cfg.burn_lead_s)
        self.burn = mnv.BurnRun(b, label, start, max(1, int(round(b.duration_s / dt))))
        self.ledger.counters["burns"] += 1
        self.ledger.event(t_s, f"{label}: {b.direction} {b.thrust_N:.4g} N {b.duration_s:g} s at t={start:.1f}")

    def abort_burn(self, t_s: float, why: str) -> None:
        if self.burn is None:
            return
        if self.burn.t_on_s is None or self.burn.firing:
            self.ledger.counters["burns_aborted"] += 1
            self.ledger.event(t_s, f"{self.burn.label} aborted: {why}")
            self.burn.n_ticks = self.burn.ticks_fired
        self._finish_burn(t_s)

    def _finish_burn(self, t_s: float) -> None:
        run = self.burn
        run.finished = True
        self.ledger.event(t_s, mnv.summary_text(run))
        self.last_burn, self.burn = run, None
        if MODES[self.mode] == "manoeuvre":   # an aborted burn: back to where it came from
            self.enter(self.mode_before_burn or self.sequence[self.seq_index], t_s, f"{run.label} ended")

    # ------------------------------------------------------------------ ground commands

    def command_mode(self, mode: str, t_s: float) -> None:
        if mode == "manoeuvre":
            self.ledger.counters["commands_rejected"] += 1
            self.ledger.event(t_s, "manoeuvre mode is entered by a burn command")
            return
        self.abort_burn(t_s, "mode commanded")
        self.safe_commanded = mode == "safe"
        if mode in self.sequence:
            self.seq_index = self.sequence.index(mode)
        self.enter(mode, t_s, "ground command")

    def command_burn(self, b: BurnConfig, t_s: float, ekf, tick_us: int) -> None:
        if self.burn is not None or ekf is None or MODES[self.mode] in ("safe", "detumble"):
            self.ledger.counters["commands_rejected"] += 1
            self.ledger.event(t_s, "burn command rejected: busy, no orbit or not pointing")
            return
        self.plan_burn(b, t_s, f"ground burn {self.ledger.counters['burns']}", ekf, tick_us)
