"""The estimation stage: orbit EKF, attitude (QUEST and the MEKF), references, thrust.

Owns the estimates and what they rest on. The orbit EKF (seed thesis 000 §3.2)
predicts over each tick with the thrust commanded for it and takes at most one GPS
fix a second, rotated into ECI at the receiver's own epoch; QUEST (Shuster & Oh 1981)
and the multiplicative EKF estimate the attitude from the Sun and the magnetic field
against the onboard Sun ephemeris and WMM, whose slowly varying terms are held over
a window (firmware_sim.onboard.references). During a burn the in-flight thrust
determination (firmware_sim.manoeuvre, seed thesis 001) books accelerometer samples,
the momentum about the torque axis and the orbit's change, after the controller has
run. The guarded parts are "ekf" and "att": snapshot, finite check, restore, reset.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_sim import manoeuvre as mnv
from firmware_sim import mathutil as mu
from firmware_sim.attitude import mekf
from firmware_sim.attitude.quest import quest, quest_covariance
from firmware_sim.onboard import frames as onboard_frames
from firmware_sim.onboard import references as onboard_refs
from firmware_sim.onboard import time as onboard_time
from firmware_sim.onboard import wmm as onboard_wmm
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.orbit import ukf as orbit_ukf
from firmware_sim.stages import fdir as fdir_stage

TT_MINUS_UTC_S = 69.184  # 37 s leap seconds (since 2017) + 32.184 s; valid for the mission epochs
GPS_UPDATE_S = 1.0        # orbit EKF takes at most one fix per second (seed 000 §3.2, 1 Hz receiver)
# above this cosine of the angle between Sun and field (in either frame; a sine
# below 1e-6) QUEST's covariance is singular to working precision: a single-vector
# update instead
QUEST_MAX_COS = 1.0 - 5e-13
_ONES6 = np.ones(6)


@njit(cache=True)
def gps_fix_eci(rv_ecef, c_gcrf_tod, eqeq_rad, age_s):
    """A GPS fix (ECEF r, v; GPS seconds in rv_ecef[6]) as the ECI state at the cycle
    time: rotated at its own GPS epoch with the window's precession-nutation
    (onboard.references) and carried forward by its age (latency). Compiled: the
    cycle and the compiled long-mission loop share it bit for bit."""
    m_fix = onboard_frames.earth_rotation_kernel(
        c_gcrf_tod, onboard_frames.gmst_rad(onboard_time.jd_utc_from_gps(rv_ecef[6])) + eqeq_rad)
    r, v = onboard_frames.ecef_to_eci_kernel(rv_ecef[0:3], rv_ecef[3:6], m_fix)
    if age_s > 0:
        for i in range(3):
            r[i] = r[i] + v[i] * age_s
    return r, v


class Estimation:
    """The estimators of one flight computer and their reference model."""

    def __init__(self, ledger, guard, reference_window_s: float):
        self.ledger = ledger
        self.guard = guard
        self.fdir = None    # the FDIR stage whose gates the measurements pass, set by the cycle
        self.model = None   # the model block in force, set by the cycle
        # the window over which the attitude references' slow terms are held
        # (onboard.references; 0 evaluates them every cycle)
        self.reference_window_s = float(reference_window_s)
        self.wmm = onboard_wmm.load_wmm()
        self.slow: onboard_refs.SlowTerms | None = None
        self._refs_memo = None
        self.ekf: orbit_ekf.OrbitEkfState | None = None
        self.att: mekf.MekfState | None = None
        self.last_gps_update = None
        self.gps_used_t_s = -math.inf
        # the EKF spec during a burn (its process noise covers the thrust level), set at thrust on
        self.ekf_spec_burn = None
        self._orbit_filter = None      # the estimator cfg.orbit_filter names (orbit_ukf.select_orbit_filter)
        self._filter_specs: dict = {}  # id of an EKF spec -> (that spec, the selected filter's)
        self.q_quest = None
        self.quest_loss = math.nan
        self.quest_sigma_rad = np.full(3, math.nan)
        self.thrust_truth_N: float | None = None    # set by a test bench that knows the truth

    # ------------------------------------------------------------------ the guarded parts

    def snapshot(self, part: str):
        if part == "ekf" and self.ekf is not None:
            e = self.ekf
            return e, e.x.copy(), e.P.copy(), e.t_s
        if part == "att" and self.att is not None:
            a = self.att
            return a, a.q_ib.copy(), a.bias_radps.copy(), a.P.copy(), a.t_s
        return None

    def finite(self, part: str) -> bool:
        # 1ᵀP1 and v·v are NaN or inf as soon as one element is (NaN·0 is NaN): one
        # product per array instead of a reduction each
        if part == "ekf":
            e = self.ekf
            return e is None or math.isfinite(_ONES6 @ (e.P @ _ONES6) + e.x @ e.x)
        a = self.att
        return a is None or math.isfinite(_ONES6 @ (a.P @ _ONES6) + a.q_ib @ a.q_ib + a.bias_radps @ a.bias_radps)

    def restore(self, part: str, before) -> None:
        if part == "ekf":
            if before is not None:
                e = before[0]
                e.x, e.P, e.t_s = before[1], before[2], before[3]
            self.ekf = before[0] if before is not None else None
        else:
            if before is not None:
                a = before[0]
                a.q_ib, a.bias_radps, a.P, a.t_s = before[1], before[2], before[3], before[4]
            self.att = before[0] if before is not None else None

    def reset(self, part: str) -> None:
        """Forget the estimate of `part`: it starts again from its sensors."""
        setattr(self, part, None)

    # ------------------------------------------------------------------ references

    def slow_terms(self, t_s: float, clock) -> onboard_refs.SlowTerms:
        """The reference model's slow terms for the window holding `t_s`, evaluated at
        the window's centre once per window (every cycle with a window of 0): a pure
        function of the time, whatever the cycles that asked before. `clock`: the
        drivers' run epoch."""
        w = self.reference_window_s
        k = math.floor(t_s / w) if w > 0 else t_s
        key = (clock.epoch_jd_utc, k)
        if self.slow is None or self.slow.key != key:
            jd = clock.jd_utc((k + 0.5) * w if w > 0 else t_s)
            self.slow = onboard_refs.slow_terms(self.wmm, jd, jd + TT_MINUS_UTC_S / 86400.0, key,
                                                with_attitude=self.model.cfg.adcs != "external")
        return self.slow

    def references(self, t_s: float, clock):
        """Onboard Sun (None in the shadow) and field [T] directions in ECI at the
        estimated position; computed once per cycle (attitude estimation and the
        sun-pointing target ask for the same)."""
        if self.ekf is None or clock.epoch_jd_utc is None:
            return None, None
        memo = self._refs_memo
        if memo is not None and memo[0] == t_s and memo[1] is self.ekf.x:
            return memo[2]
        refs = onboard_refs.references(self.slow_terms(t_s, clock), clock.jd_utc(t_s), self.ekf.x[:3])
        self._refs_memo = (t_s, self.ekf.x, refs)
        return refs

    # ------------------------------------------------------------------ orbit

    def _filter(self, ekf_spec):
        """The configured orbit estimator and its spec on the model's EKF tuning (the EKF's
        own spec object when the EKF is configured, so its path is unchanged)."""
        name = self.model.cfg.orbit_filter
        if self._orbit_filter is None or self._orbit_filter.name != name:
            self._orbit_filter, self._filter_specs = orbit_ukf.select_orbit_filter(name), {}
        f = self._orbit_filter
        if f.name == "ekf":
            return f, ekf_spec
        held = self._filter_specs.get(id(ekf_spec))
        if held is None or held[0] is not ekf_spec:
            held = self._filter_specs[id(ekf_spec)] = (ekf_spec, orbit_ukf.OrbitUkfSpec.of(ekf_spec))
        if self.ekf is not None and not isinstance(self.ekf, orbit_ukf.OrbitUkfState):
            self.ekf = orbit_ukf.OrbitUkfState.of(held[1], self.ekf)   # e.g. restored from the persisted state
        return f, held[1]

    def orbit(self, t_s: float, dt: float, mass: float, actuation, burn, drivers) -> bool:
        """Predict over the last tick with the thrust `actuation` (the control stage's
        state) commanded for it, then take a GPS fix from `drivers` (at most one a
        second). Returns True when a fix was taken."""
        cfg = self.model.cfg
        if self.ekf is not None:
            if actuation.thrust_on and burn is not None:
                # a burn is a known input along the commanded axis (ZOH over the tick),
                # its level uncertain: the burn's process noise covers that
                f, spec = self._filter(self.ekf_spec_burn)
                f.predict(spec, self.ekf, dt, 0.0, mass)
                a = actuation.thrust_eci_N / mass
                self.ekf.x[3:] += a * dt
                self.ekf.x[:3] += 0.5 * a * dt * dt
            else:
                # the commanded thrust along T̂, signed: retrograde in a −T̂ attitude
                thrust_t = actuation.thrust_cmd_N * cfg.energy_direction if actuation.thrust_on else 0.0
                f, spec = self._filter(self.model.ekf_spec)
                f.predict(spec, self.ekf, dt, thrust_t, mass)
            if burn is not None:
                mnv.step_coast(burn, self.model.ekf_spec, self.ekf, dt, t_s, mass)
        gps = drivers.fresh("gps", t_s, max_age_s=0.5 * dt, isolated_too=True)
        if gps is None or gps.t_s < self.gps_used_t_s + GPS_UPDATE_S - 1e-6:
            return False
        gps_s = float(gps.value[6])
        if drivers.epoch_jd_utc is None:
            # no bench epoch on the bus: the receiver's clock is the time reference
            drivers.epoch_jd_utc = onboard_time.jd_utc_from_gps(gps_s) - gps.t_s / 86400.0
            self.ledger.event(t_s, "epoch set from GPS time")
        # the fix is rotated at its own GPS epoch (week, time of week), the receiver's time,
        # with the precession-nutation of the window (onboard.references)
        slow = self.slow_terms(t_s, drivers)
        r, v = gps_fix_eci(gps.value, slow.c_gcrf_tod, slow.eqeq_rad, t_s - gps.t_s)
        self.gps_used_t_s = gps.t_s
        drivers.consume("gps", gps)
        isolated = "gps" in drivers.isolated
        if self.ekf is None:
            if isolated:
                return False
            f, spec = self._filter(self.model.ekf_spec)
            self.ekf = f.initial(spec, t_s, r, v, cfg.gps_sigma_r_m, cfg.gps_sigma_v_mps)
            self.ledger.event(t_s, "orbit EKF initialised from GPS" if f.name == "ekf" else
                              f"orbit {f.name.upper()} initialised from GPS")
            return False
        # the innovation gate (FDIR): the fix against the prediction, within its spread
        P = self.ekf.P
        miss = mu.norm3(r - self.ekf.x[:3])
        sigma = math.sqrt(P[0, 0] + P[1, 1] + P[2, 2] + 3.0 * cfg.gps_sigma_r_m ** 2)
        if not self.fdir.gate("gps", t_s, gps.t_s, miss, sigma, fdir_stage.GATE_FLOOR_M) or isolated:
            return False
        self.ekf.t_s = t_s
        f, spec = self._filter(self.model.ekf_spec)
        self.last_gps_update = f.update_gps(spec, self.ekf, r, v)
        self.ledger.counters["gps_updates"] += 1
        return True

    # ------------------------------------------------------------------ attitude

    def attitude(self, t_s: float, dt: float, drivers) -> None:
        c = self.model.cfg
        gyro = drivers.fresh("gyro", t_s, max_age_s=1.0)
        if self.att is not None and gyro is not None:
            mekf.propagate(self.model.mekf_spec, self.att, gyro.value, dt)
        s_ref, b_ref = self.references(t_s, drivers)
        mag = drivers.fresh("mag", t_s, max_age_s=1.0, isolated_too=True)
        sun_key, sun_sigma = "fss", c.fss_sigma_rad
        sun = drivers.fresh("fss", t_s, max_age_s=1.0, isolated_too=True)
        if sun is None or "fss" in drivers.isolated and drivers.fresh("css", t_s, max_age_s=1.0) is not None:
            sun_key, sun_sigma = "css", c.css_sigma_rad
            sun = drivers.fresh("css", t_s, max_age_s=1.0, isolated_too=True)
        self.q_quest = None
        mag_refused = False
        # FDIR: a vector sensor it isolated is not used (the attitude vectors are not
        # gated on their innovation: in the orbit fidelity the attitude jumps to the
        # commanded one without the gyro seeing it, and the sun sensors' albedo and
        # the QUEST weights disagree with the filter by more than any fixed gate)
        if mag is not None and "mag" in drivers.isolated:
            mag, mag_refused = None, True
        if sun is not None and sun_key in drivers.isolated:
            sun = None
        # the filter's weight of a sample: its white noise plus the correlated error as the
        # white noise that carries as much information over the error's correlation time
        # (cfg.att_sys_corr_s); QUEST's solution keeps the white weights
        n_corr = c.att_sys_corr_s / dt if dt > 0 else 0.0
        sun_sys = c.css_sys_rad if sun_key == "css" else 0.0
        sun_eff = math.sqrt(sun_sigma ** 2 + sun_sys ** 2 * n_corr)
        if mag_refused and self.att is not None and sun is not None and s_ref is not None:
            # the field refused: the Sun alone still fixes two axes (Markley &
            # Crassidis 2014, §6.2), the gyro carries the third
            mekf.update_vector(self.att, sun.value, s_ref, sun_eff)
            return
        if sun is not None and sun_key in drivers.isolated:
            sun = None
        if b_ref is None or mag is None:
            return
        b_norm = mu.norm3(mag.value)
        mag_sigma = c.mag_sigma_nT * 1e-9 / b_norm
        mag_eff = math.sqrt(mag_sigma ** 2 + (c.mag_sys_nT * 1e-9 / b_norm) ** 2 * n_corr)
        if s_ref is None or sun is None:
            # no Sun (eclipse, or no sun sensor): the field alone still fixes two axes
            # (Markley & Crassidis 2014, §6.2 vector measurement update)
            if self.att is not None:
                mekf.update_vector(self.att, mag.value / b_norm, b_ref, mag_eff)
            return
        b_body = np.array([sun.value, mag.value / b_norm])
        r_ref = np.array([s_ref, b_ref / mu.norm3(b_ref)])
        if max(abs(b_body[0] @ b_body[1]), abs(r_ref[0] @ r_ref[1])) > QUEST_MAX_COS:
            # Sun and field (nearly) parallel: the rotation about them is unobservable and
            # QUEST's covariance singular; the field alone still fixes two axes
            self.guard.faults[("attitude", "collinear_vectors")] += 1
            if self.att is not None:
                mekf.update_vector(self.att, mag.value / b_norm, b_ref, mag_eff)
            return
        res = quest(b_body, r_ref, np.array([1.0 / sun_sigma ** 2, 1.0 / mag_sigma ** 2]))
        self.q_quest, self.quest_loss = res.q_ib, res.loss
        self.quest_sigma_rad = np.sqrt(np.maximum(np.diag(res.cov_rad2), 0.0))
        if self.att is None:
            if gyro is not None:
                self.att = mekf.MekfState.initial(t_s, res.q_ib, np.zeros(3), 0.2, 1e-3)
                self.ledger.event(t_s, "attitude filter initialised from QUEST")
            return
        cov = res.cov_rad2 if sun_eff == sun_sigma and mag_eff == mag_sigma else \
            quest_covariance(b_body, np.array([1.0 / sun_eff ** 2, 1.0 / mag_eff ** 2]))
        mekf.update_attitude(self.att, res.q_ib, cov)

    # ------------------------------------------------------------------ thrust determination

    def thrust_estimates(self, t_s: float, run, gps_updated: bool, w_body, h_w, drivers, mass_kg: float) -> None:
        """The in-flight thrust estimates of burn `run` (seed 001): accelerometer
        samples while firing, the momentum about the torque axis (spin-up, Eq. 3.9),
        the orbit's change at each GPS update. `mass_kg`: the current estimate."""
        if run is None or run.t_on_s is None:
            return
        model = self.model
        c = model.cfg
        tick_us = drivers.tick_us
        truth = self.thrust_truth_N
        acc = drivers.samples.get("accel")
        if acc is not None and acc.valid and run.t_on_s < acc.t_s <= (run.t_off_s or math.inf) + 1e-9 \
                and acc.t_s > run.last_accel_t_s:
            run.accel_body.append(acc.value.copy())
            run.last_accel_t_s = acc.t_s
        cut_off = run.fired and abs(t_s - run.t_off_s) < 0.5e-6 * tick_us
        if run.accel_body and (gps_updated or cut_off):   # 1 Hz and at cut-off: bounded work
            c_ib = mu.quat_to_dcm(self.att.q_ib) if self.att is not None else np.eye(3)
            mnv.accel_estimate(run, model.thrust_axis, run.mass_on_kg,
                               mnv.drag_body(model.force, self.ekf.x, c_ib, mass_kg),
                               c.accel_sigma_mps2, c.accel_bias_sigma_mps2, truth)
        if w_body is not None and drivers.fresh("gyro", t_s, max_age_s=1.0) is not None \
                and t_s <= (run.t_off_s if run.t_off_s is not None else math.inf) + 1e-9:
            # the momentum about the torque axis while the gyro measures: a rate beyond its
            # range leaves Eq. 3.9 the unsaturated part of the burn (constant thrust)
            run.h_axis_last, run.t_h_last_s = model.h_axis(w_body, h_w), t_s
        if run.fired and "spinup" not in run.estimates and t_s >= run.t_off_s - 1e-9 \
                and run.t_h_last_s > run.t_on_s:
            inertia_axis = float(model.torque_axis @ model.inertia @ model.torque_axis)
            sigma_w = c.gyro_arw_rad_sqrts / math.sqrt(tick_us * 1e-6)
            mnv.spinup_estimate(run, run.h_axis_last, run.t_h_last_s, inertia_axis, model.lever_m, sigma_w, truth)
        if gps_updated:
            mnv.orbit_estimates(run, self.ekf, t_s, model.force, truth)
