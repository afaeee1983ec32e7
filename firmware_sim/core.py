"""The flight software's cycle: decoded frames in, actuator commands out, every tick.

`FlightSoftware.cycle()` is the whole flight code of one 10 Hz cycle, independent of
how the frames arrived (a CAN bus in `hil` and `inprocess`, handed over directly in
`direct`). It composes the stages of firmware_sim.stages, each owning its state:
ground commands queued since the last cycle take effect; the drivers turn the raw
counts of each sensor message into timed, checked samples (`stages.drivers`); the
estimators run (orbit EKF, QUEST and the attitude filter, `stages.estimation`); FDIR
checks the samples and gates the estimators' measurements, isolating what is stale,
implausible or inconsistent and declaring failed wheels (`stages.fdir`); the mode
logic steps detumble → sun-point → nominal, flies the planned or commanded
burns in the manoeuvre mode and falls to safe when a sensor goes silent
(`stages.modes`); the controllers produce wheel torques, magnetorquer dipoles and
the thrust level (`stages.control`); the thrust determination of a burn books what
the cycle saw; the commands leave as raw signals for the DBC (`stages.commands`).
With `adcs = "external"` a separate attitude unit holds the commanded pointing: the
cycle runs the orbit EKF and the energy controller only (seed thesis 000's
assumption; the long-mission express ticks of bench.run.express reproduce that cycle
bit for bit). The telemetry row reads the stage states (`stages.telemetry`).

Bounded work per cycle, no I/O, no randomness, no clock: the same frames (and the
same commands at the same cycles) give the same commands, bit for bit, which is what
regression of flight code needs. The flight software never dies of its input: each
stage runs through the guard (`stages.guard`), which puts the state a failed stage
owns back as it was, counts the failure and, when it lasts, sends the spacecraft safe.

The attributes of the stage states a caller reads (`ekf`, `mode`, `thrust_cmd_N`,
`samples`, `counters`, …) are also reachable on `FlightSoftware` itself, by the same
names; the stages (`drivers`, `estimation`, `modes`, `control`) are the owners.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from firmware_sim import manoeuvre as mnv
from firmware_sim.attitude import control, mekf
from firmware_sim.attitude.quest import quest
from firmware_sim.config import BurnConfig, FswConfig
from firmware_sim.onboard import frames as onboard_frames
from firmware_sim.onboard import references as onboard_refs
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.orbit.energy import energy_thrust
from firmware_sim.orbit.models import specific_energy
from firmware_sim.stages import commands
from firmware_sim.stages import telemetry as fsw_telemetry
from firmware_sim.stages.control import THRUST_HOLD_US, Control
from firmware_sim.stages.drivers import SIGNALS_USED as _SIGNALS_USED
from firmware_sim.stages.drivers import Drivers, Sample
from firmware_sim.stages.estimation import TT_MINUS_UTC_S, Estimation, gps_fix_eci
from firmware_sim.stages.fdir import Fdir
from firmware_sim.stages.guard import FAULTS_TO_RESET, Guard, Ledger
from firmware_sim.stages.model import FswModel, secondary_axis
from firmware_sim.stages.modes import STALE_BIT, Modes
from protocols.can_codec import CanCodec, DecodedFrame

__all__ = ["FlightSoftware", "Sample", "STALE_BIT", "FAULTS_TO_RESET", "THRUST_HOLD_US", "TT_MINUS_UTC_S",
           "gps_fix_eci", "_SIGNALS_USED"]


class _Of:
    """An attribute of one stage's state, read (and, unless read-only, written)
    through FlightSoftware under the name callers know it by."""

    def __init__(self, stage: str, attr: str | None = None, *, read_only: bool = False):
        self.stage, self.attr, self.read_only = stage, attr, read_only

    def __set_name__(self, owner, name):
        self.attr = self.attr or name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return getattr(getattr(obj, self.stage), self.attr)

    def __set__(self, obj, value):
        if self.read_only:
            raise AttributeError(f"{self.attr} is derived from the configuration: set it with a PARAM_SET")
        setattr(getattr(obj, self.stage), self.attr, value)


class FlightSoftware:
    """One instance is one flight computer running: build once, `cycle()` every tick."""

    # the stage states, by the names callers read them under
    codec = _Of("drivers", read_only=True)
    assemblers = _Of("drivers", read_only=True)
    tick_us = _Of("drivers")
    epoch_jd_utc = _Of("drivers")
    samples = _Of("drivers")
    last_valid_t = _Of("drivers")
    rejected = _Of("drivers")
    last_rejected_t = _Of("drivers")
    ekf = _Of("estimation")
    att = _Of("estimation")
    last_gps_update = _Of("estimation")
    q_quest = _Of("estimation")
    quest_loss = _Of("estimation")
    quest_sigma_rad = _Of("estimation")
    reference_window_s = _Of("estimation")
    wmm = _Of("estimation", read_only=True)
    thrust_truth_N = _Of("estimation")
    ekf_spec_burn = _Of("estimation")
    mode = _Of("modes")
    mode_since_s = _Of("modes")
    sequence = _Of("modes")
    seq_index = _Of("modes")
    safe_commanded = _Of("modes")
    degraded = _Of("modes")
    stale_mask = _Of("modes")
    burn_queue = _Of("modes")
    burn_index = _Of("modes")
    burn = _Of("modes")
    last_burn = _Of("modes")
    mode_before_burn = _Of("modes")
    wheel_torque_cmd = _Of("control")
    dipole_cmd = _Of("control")
    thrust_cmd_N = _Of("control")
    thrust_on = _Of("control")
    q_target = _Of("control")
    att_error_rad = _Of("control")
    energy_error = _Of("control")
    energy_spec = _Of("control")
    w_body_radps = _Of("control")
    wheel_speed_radps = _Of("control")
    propellant_used_kg = _Of("control")
    thrust_axis_error_rad = _Of("control")
    b_prev_body_T = _Of("control")
    cfg = _Of("model", read_only=True)
    inertia = _Of("model", read_only=True)
    wheel_axes = _Of("model", read_only=True)
    n_wheels = _Of("model", read_only=True)
    force = _Of("model", read_only=True)
    ekf_spec = _Of("model", read_only=True)
    mekf_spec = _Of("model", read_only=True)
    ctrl_spec = _Of("model", read_only=True)
    thrust_axis = _Of("model", read_only=True)
    torque_axis = _Of("model", read_only=True)
    lever_m = _Of("model", read_only=True)
    counters = _Of("ledger", read_only=True)
    events = _Of("ledger", read_only=True)
    t_s = _Of("ledger")
    faults = _Of("guard", read_only=True)
    last_fault_t = _Of("guard")
    last_error = _Of("guard")

    def __init__(self, cfg: FswConfig, codec: CanCodec | None = None, *,
                 reference_window_s: float = onboard_refs.REFERENCE_WINDOW_S):
        self.ledger = Ledger()
        self.model = FswModel(cfg)
        self.modes = Modes(cfg, self.ledger)
        self.guard = Guard(self.ledger, self.modes.go_safe)
        self.drivers = Drivers(codec or CanCodec(), self.ledger, self.guard)
        self.estimation = Estimation(self.ledger, self.guard, reference_window_s)
        self.fdir = Fdir(self.ledger)
        self.drivers.isolated = self.fdir.isolated
        self.estimation.fdir = self.fdir
        self.control = Control(self.model, self.ledger)
        self._install(self.model)
        # ground commands and parameter sets, applied at the start of the next cycle
        self.pending: list[tuple] = []
        self._telemetry: dict = {}
        self._telemetry_cycle = 0

    def _configure(self, cfg: FswConfig) -> None:
        """Rebuild the model block from the configuration table (on PARAM_SET)."""
        self._install(FswModel(cfg, self.fdir.failed_wheels))

    def _install(self, model: FswModel) -> None:
        """Put `model` in force in every stage."""
        self.model = model
        for stage in (self.drivers, self.estimation, self.fdir, self.modes, self.control):
            stage.model = model
        self.estimation.ekf_spec_burn = model.ekf_spec
        if self.control.energy_spec is not None:
            self.control.set_energy_target(self.control.energy_spec.target_energy_m2ps2)

    # ------------------------------------------------------------------ what callers ask

    def mass_kg(self) -> float:
        """Current wet mass: the configured mass less the propellant the thrust commands used."""
        return self.control.mass_kg()

    def jd_utc(self, t_s: float) -> float:
        return self.drivers.jd_utc(t_s)

    def fresh(self, key: str, t_s: float, max_age_s: float | None = None) -> Sample | None:
        return self.drivers.fresh(key, t_s, max_age_s)

    def troubled(self, t_s: float) -> bool:
        """A guarded stage failed, or some input was refused (by the drivers or FDIR's
        gates) or FDIR isolated a sensor, within sensor_timeout_s (the cycle is
        degraded; a fast path that does not re-check input must not run)."""
        timeout = self.model.cfg.sensor_timeout_s
        return self.guard.troubled(t_s, timeout) or self.drivers.refused_lately(t_s, timeout) \
            or self.fdir.troubled(t_s, timeout)

    def slow_terms(self, t_s: float) -> onboard_refs.SlowTerms:
        """The onboard reference model's slow terms for the window holding `t_s`."""
        return self.estimation.slow_terms(t_s, self.drivers)

    _slow_terms = slow_terms

    def _references(self, t_s: float):
        return self.estimation.references(t_s, self.drivers)

    def _physical(self, name: str, raw) -> list[float]:
        return self.drivers.physical(name, raw)

    def _set_energy_target(self, e_t: float) -> None:
        self.control.set_energy_target(e_t)

    def health(self, missed_ticks: int = 0) -> tuple[str, dict[str, int]]:
        """FSW_HEALTH raw signals: mode, degraded flag, stale sensors, missed ticks."""
        m = self.modes
        return ("FSW_HEALTH", {"mode": m.mode, "degraded": int(m.degraded),
                               "stale_sensor_mask": m.stale_mask & 0xFFFF,
                               "missed_ticks": min(int(missed_ticks), (1 << 24) - 1)})

    # ------------------------------------------------------------------ ground commands

    def queue(self, kind: str, *args) -> None:
        """Queue a ground command or parameter set; it takes effect at the start of the
        next cycle, so a run is reproducible from the cycles at which commands arrived."""
        self.pending.append((kind, *args))

    def _apply_pending(self, t_s: float) -> None:
        pending, self.pending = self.pending, []
        book = self.ledger
        for kind, *args in pending:
            book.counters["commands"] += 1
            if kind == "set_mode":
                self.modes.command_mode(args[0], t_s)
            elif kind == "param":
                field, value = args
                self._configure(dataclasses.replace(self.model.cfg, **{field: float(value)}))
                book.counters["param_sets"] += 1
                book.event(t_s, f"param {field} = {float(value):.6g}")
            elif kind == "burn":
                self.modes.command_burn(args[0], t_s, self.estimation.ekf, self.drivers.tick_us)

    # ------------------------------------------------------------------ the cycle

    def _estimate_orbit(self, t_s: float) -> bool:
        """The orbit stage: the propellant of the last command booked, then the EKF."""
        dt = self.drivers.tick_us * 1e-6
        ctl = self.control
        mass = ctl.mass_kg()
        ctl.book_propellant(dt)
        return self.estimation.orbit(t_s, dt, mass, ctl, self.modes.burn, self.drivers)

    def cycle(self, t_us: int, tick_mod: int, frames: Sequence[DecodedFrame]) -> list[tuple[str, dict[str, int]]]:
        """One flight-software cycle; returns the actuator commands as raw DBC signals.
        Never raises: each stage runs guarded (`stages.guard`)."""
        t_s = t_us * 1e-6
        book, guard = self.ledger, self.guard
        drivers, est, modes, ctl = self.drivers, self.estimation, self.modes, self.control
        book.t_s = t_s
        book.counters["cycles"] += 1
        guard.run("commands_in", None, None, self._apply_pending, t_s)
        drivers.ingest(t_us, tick_mod, frames)
        drivers.close_groups()
        gps_updated = guard.run("orbit", est, "ekf", self._estimate_orbit, t_s) is True
        if guard.run("fdir", None, None, self.fdir.check, t_s, drivers, est, ctl):
            self._install(FswModel(self.model.cfg, self.fdir.failed_wheels))   # fly around the failed wheels
        if self.model.cfg.adcs != "external":
            guard.run("attitude", est, "att", est.attitude, t_s, drivers.tick_us * 1e-6, drivers)
        modes.sensor_health(t_s, drivers)
        guard.run("modes", None, None, modes.step, t_s, drivers, est.ekf, est.att, ctl.att_error_rad,
                  self.troubled(t_s), self.fdir.safe_hold)
        w, h_w = guard.run("control", ctl, "outputs", ctl.step, t_s, t_us, modes.name, drivers, est, modes.burn,
                           drivers.tick_us) or (None, None)
        ctl.keep_rates(w, h_w)
        guard.run("burn_estimates", None, None, est.thrust_estimates, t_s, modes.burn, gps_updated, w, h_w,
                  drivers, ctl.mass_kg())
        guard.run("modes", None, None, modes.end_check, t_s, est.ekf, ctl.energy_spec)
        cmds = guard.run("commands_out", None, None, commands.encode, drivers.codec, self.model, ctl, tick_mod)
        if cmds is None:   # not encodable: the safe answer
            ctl.zero_outputs()
            cmds = guard.run("commands_out", None, None, commands.encode, drivers.codec, self.model, ctl,
                             tick_mod) or []
        return cmds

    @property
    def telemetry(self) -> dict:
        """The last cycle's telemetry row: flat columns of plain Python values, built on
        the first access after each cycle from the state the cycle left (nothing changes
        that state between cycles), so a log that keeps one cycle in N builds one in N.
        Empty before the first cycle."""
        cycles = self.ledger.counters["cycles"]
        if self._telemetry_cycle != cycles:
            self._telemetry = fsw_telemetry.record(self.ledger.t_s, self.ledger, self.estimation, self.modes,
                                                   self.control, self.fdir) if cycles else {}
            self._telemetry_cycle = cycles
        return self._telemetry

    # ------------------------------------------------------------------ warm-up

    def warm_up(self) -> None:
        """Run each algorithm once on made-up inputs (this instance is spoiled after)."""
        model, est, cfg = self.model, self.estimation, self.model.cfg
        r = np.array([6.8e6, 1.0e5, 2.0e5])
        v = np.array([-100.0, 7.5e3, 1.0e3])
        est.ekf = orbit_ekf.OrbitEkfState.initial(0.0, r, v, 10.0, 0.1)
        orbit_ekf.predict(model.ekf_spec, est.ekf, 0.1, 1e-4)
        orbit_ekf.update_gps(model.ekf_spec, est.ekf, r, v)
        res = quest(np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array([[0, 1.0, 0], [-1.0, 0, 0]]), np.array([1.0, 1.0]))
        est.att = mekf.MekfState.initial(0.0, res.q_ib, np.zeros(3), 0.1, 1e-3)
        mekf.propagate(model.mekf_spec, est.att, np.array([1e-3, 0, 0]), 0.1)
        mekf.update_attitude(est.att, res.q_ib, res.cov_rad2)
        mekf.update_vector(est.att, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 0.01)
        self.drivers.epoch_jd_utc = 2461000.5
        if cfg.adcs != "external":
            self._references(0.0)
        onboard_frames.ecef_to_eci(r, v, onboard_refs.ecef_to_eci_matrix(self.slow_terms(0.0), self.epoch_jd_utc))
        gps_fix_eci(np.array([*r, *v, 1.4e9]), self.slow_terms(0.0).c_gcrf_tod, 0.0, 0.05)
        for tgt in (control.target_velocity(r, v, cfg.thruster_axis_body, 1.0, secondary_axis(cfg.thruster_axis_body)),
                    control.target_sun(np.array([1.0, 0, 0]), cfg.sun_axis_body, res.q_ib)):
            control.wheel_control(model.ctrl_spec, res.q_ib, np.zeros(3), np.zeros(model.n_wheels), tgt)
        control.bdot_dipole(np.array([1e-5, 0, 0]), np.array([1.1e-5, 0, 0]), 0.1, 1.0, 0.2)
        control.momentum_dump_dipole(np.array([1e-5, 2e-5, 0]), np.array([1e-3, 0, 0]), 1e-3, 0.2)
        self.control.set_energy_target(specific_energy(r, v, model.force))
        energy_thrust(self.control.energy_spec, r, v)
        # a short burn of each kind through the estimators
        for direction in ("normal", "along"):
            b = BurnConfig(duration_s=0.2, thrust_N=1e-4, start_s=0.0, direction=direction)
            run = mnv.BurnRun(b, "warm-up", 0.0, 2)
            mnv.start_coast(run, est.ekf, 0.0, cfg.mass_kg)
            run.ticks_fired, run.t_off_s = 2, 0.2
            for k in (1, 2):
                mnv.step_coast(run, model.ekf_spec, est.ekf, 0.1, 0.1 * k, cfg.mass_kg)
            mnv.orbit_estimates(run, est.ekf, 0.3, model.force, None)
            run.accel_body.append(np.array([0.0, 0.0, 1e-5]))
            mnv.accel_estimate(run, model.thrust_axis, cfg.mass_kg, np.zeros(3), 1e-5, 1e-5, None)
            run.h_axis_on = 0.0
            mnv.spinup_estimate(run, 1e-6, 0.2, 0.01, 0.05, 1e-4, None)
        mnv.drag_body(model.force, est.ekf.x, np.eye(3), cfg.mass_kg)
        mnv.burn_start_s(BurnConfig(duration_s=5.0, thrust_N=0.1, true_latitude_deg=90.0), 0.0, r, v, 100.0)
        commands.encode(self.drivers.codec, model, self.control, 0)
