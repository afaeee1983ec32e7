"""The flight software's cycle: decoded frames in, actuator commands out, every tick.

`FlightSoftware.cycle()` is the whole flight code of one 10 Hz cycle, independent of
how the frames arrived (a CAN bus in `hil` and `inprocess`, handed over directly in
`direct`): the drivers turn the raw counts of each sensor message into timed,
validated samples; the orbit EKF (seed thesis 000 §3.2) predicts and takes GPS
fixes; QUEST (Shuster & Oh 1981) and the multiplicative EKF estimate the attitude
from the Sun and the magnetic field against the onboard Sun ephemeris and WMM;
the mode logic steps detumble → sun-point → nominal (velocity-aligned flight with
the energy controller of seed thesis 000 §3.1) and falls to safe when a sensor goes
silent; the controllers produce wheel torques, magnetorquer dipoles and the thrust
level, which leave as raw command signals for the DBC.

Bounded work per cycle, no I/O, no randomness: the same frames give the same
commands, bit for bit, which is what regression of flight code needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from firmware_sim import mathutil as mu
from firmware_sim.attitude import control, mekf
from firmware_sim.attitude.quest import quest
from firmware_sim.config import MODE_ID, MODES, FswConfig
from firmware_sim.onboard import frames as onboard_frames
from firmware_sim.onboard import sun as onboard_sun
from firmware_sim.onboard import time as onboard_time
from firmware_sim.onboard import wmm as onboard_wmm
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.orbit.energy import EnergyControllerSpec, energy_thrust, target_energy
from firmware_sim.orbit.models import ForceModelSpec, specific_energy
from protocols.can_codec import GPS_GROUP, IMU_GROUP, CSS_GROUP, CanCodec, DecodedFrame, GroupAssembler

TT_MINUS_UTC_S = 69.184  # 37 s leap seconds (since 2017) + 32.184 s; valid for the mission epochs


@dataclass
class Sample:
    """A driver's latest sample: its measurement time (s since the run epoch) and values."""

    t_s: float
    value: np.ndarray
    valid: bool


class FlightSoftware:
    """One instance is one flight computer running: build once, `cycle()` every tick."""

    def __init__(self, cfg: FswConfig, codec: CanCodec | None = None):
        self.cfg = cfg
        self.codec = codec or CanCodec()
        self.assemblers = {g.name: GroupAssembler(g) for g in (GPS_GROUP, IMU_GROUP, CSS_GROUP)}
        self.tick_us = 100_000
        self.epoch_jd_utc = None         # from BENCH_CONFIG / BENCH_EPOCH
        self._epoch_parts = [None, None]
        self.samples: dict[str, Sample] = {}
        self.counters = {"frames": 0, "stale": 0, "invalid": 0, "gps_fixes": 0, "cycles": 0}
        self.inertia = np.asarray(cfg.inertia_kgm2, float)
        self.wheel_axes = np.asarray(cfg.wheel_axes_body, float)  # (n, 3)
        self.n_wheels = len(self.wheel_axes)
        # q_sensor_body maps body vectors into the sensor frame (the sensors' convention):
        # sensor -> body is its transpose
        self.c_body_mag = mu.quat_to_dcm(np.asarray(cfg.mag_q_sensor_body, float)).T
        self.c_body_gyro = mu.quat_to_dcm(np.asarray(cfg.gyro_q_sensor_body, float)).T
        self.c_body_fss = mu.quat_to_dcm(np.asarray(cfg.fss_q_sensor_body, float)).T
        self.css_normals = np.asarray(cfg.css_normals_body, float)
        self.force = ForceModelSpec(mass_kg=cfg.mass_kg, cd_area_m2=cfg.drag_cd * cfg.drag_area_m2)
        self.ekf_spec = orbit_ekf.OrbitEkfSpec(force=self.force, q_sqrt_m_s1p5=cfg.ekf_q_sqrt_m_s1p5,
                                               sigma_r_m=cfg.gps_sigma_r_m, sigma_v_mps=cfg.gps_sigma_v_mps)
        self.ekf: orbit_ekf.OrbitEkfState | None = None
        self.mekf_spec = mekf.MekfSpec(sigma_v_rad_sqrts=cfg.gyro_arw_rad_sqrts, sigma_u_rad_s1p5=cfg.gyro_rrw_rad_s1p5)
        self.att: mekf.MekfState | None = None
        self.ctrl_spec = control.AttitudeControlSpec(
            inertia_kgm2=self.inertia, kp_Nm=cfg.kp_Nm, kd_Nms=cfg.kd_Nms, w_max_radps=cfg.slew_rate_max_radps,
            tau_max_Nm=cfg.wheel_max_torque_Nm,
            h_max_Nms=0.9 * cfg.wheel_rotor_inertia_kgm2 * cfg.wheel_max_speed_radps,
            wheel_axes_body=self.wheel_axes.T)
        self.wmm = onboard_wmm.load_wmm()
        self.energy_spec: EnergyControllerSpec | None = None
        if cfg.target_r_eci_m is not None:
            self._set_energy_target(target_energy(np.asarray(cfg.target_r_eci_m), np.asarray(cfg.target_v_eci_mps),
                                                  self.force))
        # mode logic
        self.sequence = [m for m in cfg.mode_sequence]
        self.seq_index = 0
        self.mode = MODE_ID[self.sequence[0]]
        self.mode_since_s = 0.0
        self._cond_since: float | None = None
        self.degraded = False
        self.events: list[tuple[float, str]] = []
        # last outputs
        self.b_prev_body_T = None
        self.wheel_torque_cmd = np.zeros(self.n_wheels)
        self.dipole_cmd = np.zeros(3)
        self.thrust_cmd_N = 0.0
        self.thrust_on = False
        self.q_quest = None
        self.quest_loss = math.nan
        self.q_target = None
        self.att_error_rad = math.nan
        self.energy_error = math.nan
        self.telemetry: dict = {}

    # ------------------------------------------------------------------ time

    def jd_utc(self, t_s: float) -> float:
        if self.epoch_jd_utc is None:
            return math.nan
        return self.epoch_jd_utc + t_s / 86400.0

    def _set_epoch(self, name: str, raw: dict) -> None:
        if name == "BENCH_CONFIG":
            self.tick_us = int(raw["tick_us"]) or self.tick_us
            self._epoch_parts[0] = int(raw["epoch_mjd_day"])
        else:
            self._epoch_parts[1] = int(raw["epoch_tod_us"])
        if None not in self._epoch_parts:
            self.epoch_jd_utc = 2400000.5 + self._epoch_parts[0] + self._epoch_parts[1] / 86400e6

    def _set_energy_target(self, e_t: float) -> None:
        c = self.cfg
        self.energy_spec = EnergyControllerSpec(target_energy_m2ps2=e_t, gain=c.energy_gain,
                                                gain_form=c.energy_gain_form, t_min_N=c.thrust_min_N,
                                                t_max_N=c.thrust_max_N, force=self.force)

    # ------------------------------------------------------------------ drivers

    def _epoch_of(self, t_us: int, tick_mod8_now: int, epoch_mod: int) -> float:
        age_ticks = (tick_mod8_now - int(epoch_mod)) % 256
        return (t_us - age_ticks * self.tick_us) * 1e-6

    def _ingest(self, t_us: int, tick_mod: int, frames: Sequence[DecodedFrame]) -> None:
        phys = self.codec.to_physical
        now8 = tick_mod % 256
        for f in frames:
            self.counters["frames"] += 1
            name, raw = f.name, f.signals
            if name in ("BENCH_CONFIG", "BENCH_EPOCH"):
                self._set_epoch(name, raw)
                continue
            for asm in self.assemblers.values():
                done = asm.push(f)
                if done is not None:
                    self._group(done.group, done.frames, t_us, now8)
            if name == "MAG":
                p = phys(name, raw)
                b = np.array([p["bx"], p["by"], p["bz"]])
                ok = raw["valid"] == 1 and raw["saturated"] == 0 and raw["fault"] == 0
                self._store("mag", self._epoch_of(t_us, now8, raw["epoch_mod"]), self.c_body_mag @ b * 1e-9, ok)
            elif name == "FSS":
                p = phys(name, raw)
                ok = raw["valid"] == 1 and raw["in_fov"] == 1 and raw["eclipse"] == 0 and raw["fault"] == 0
                s = np.array([math.tan(math.radians(p["alpha"])), math.tan(math.radians(p["beta"])), 1.0])
                self._store("fss", self._epoch_of(t_us, now8, raw["epoch_mod"]),
                            self.c_body_fss @ (s / np.linalg.norm(s)), ok)
            elif name in ("TACH_0", "TACH_1"):
                p = phys(name, raw)
                base = 0 if name == "TACH_0" else 3
                prev = self.samples.get("tach")
                w = prev.value.copy() if prev is not None else np.zeros(self.n_wheels)
                for k in range(3):
                    if base + k < self.n_wheels:
                        w[base + k] = p[f"w_{base + k}"]
                self._store("tach", self._epoch_of(t_us, now8, raw["epoch_mod"]), w, raw["valid"] == 1)

    def _group(self, group: str, fr, t_us: int, now8: int) -> None:
        phys = self.codec.to_physical
        if group == "GPS":
            xy = phys("GPS_POS_XY", fr["GPS_POS_XY"].signals)
            zv = phys("GPS_POS_Z_VX", fr["GPS_POS_Z_VX"].signals)
            vv = phys("GPS_VEL_YZ", fr["GPS_VEL_YZ"].signals)
            raw_t = fr["GPS_TIME"].signals
            ok = raw_t["valid"] == 1 and raw_t["fix"] == 2 and raw_t["fault"] == 0
            rv = np.array([xy["x"], xy["y"], zv["z"], zv["vx"], vv["vy"], vv["vz"]])
            self._store("gps", self._epoch_of(t_us, now8, raw_t["epoch_mod"]), rv, ok)
            if ok:
                self.counters["gps_fixes"] += 1
        elif group == "IMU":
            g = fr["GYRO"].signals
            pg = phys("GYRO", g)
            pa = phys("ACCEL", fr["ACCEL"].signals)
            ok = g["valid"] == 1 and g["saturated"] == 0 and g["fault"] == 0
            te = self._epoch_of(t_us, now8, g["epoch_mod"])
            self._store("gyro", te, self.c_body_gyro @ np.array([pg["wx"], pg["wy"], pg["wz"]]), ok)
            self._store("accel", te, self.c_body_gyro @ np.array([pa["ax"], pa["ay"], pa["az"]]), ok)
        elif group == "CSS":
            a = fr["CSS_A"].signals
            b = fr["CSS_B"].signals
            pa, pb = phys("CSS_A", a), phys("CSS_B", b)
            counts = np.array([pa["css_0"], pa["css_1"], pa["css_2"], pa["css_3"], pb["css_4"], pb["css_5"]])
            ok = a["valid"] == 1 and a["eclipse"] == 0 and a["fault"] == 0 and b["fault"] == 0
            s = (counts[:, None] * self.css_normals).sum(axis=0) / self.cfg.css_full_scale_counts
            n = float(np.linalg.norm(s))
            ok = ok and n > 0.3
            self._store("css", self._epoch_of(t_us, now8, a["epoch_mod"]), s / n if n > 0 else s, ok)

    def _store(self, key: str, t_s: float, value: np.ndarray, ok: bool) -> None:
        if not ok:
            self.counters["invalid"] += 1
        prev = self.samples.get(key)
        if prev is not None and t_s < prev.t_s:
            self.counters["stale"] += 1  # older than what we hold: out of order
            return
        self.samples[key] = Sample(t_s, value, ok)

    def fresh(self, key: str, t_s: float, max_age_s: float | None = None) -> Sample | None:
        s = self.samples.get(key)
        if s is None or not s.valid:
            return None
        if t_s - s.t_s > (self.cfg.sensor_timeout_s if max_age_s is None else max_age_s):
            return None
        return s

    # ------------------------------------------------------------------ estimation

    def _ecef_to_eci(self, t_s: float) -> np.ndarray:
        jd = self.jd_utc(t_s)
        return onboard_frames.ecef_to_eci_matrix(jd, jd + TT_MINUS_UTC_S / 86400.0)

    def _estimate_orbit(self, t_s: float) -> None:
        dt = self.tick_us * 1e-6
        if self.ekf is not None:
            thrust_t = self.thrust_cmd_N if self.thrust_on else 0.0
            orbit_ekf.predict(self.ekf_spec, self.ekf, dt, thrust_t)
        gps = self.fresh("gps", t_s, max_age_s=0.5 * dt)
        if gps is None or self.epoch_jd_utc is None:
            return
        M = self._ecef_to_eci(gps.t_s)
        r, v = onboard_frames.ecef_to_eci(gps.value[:3], gps.value[3:], M)
        # a fix stamped before the cycle time is carried forward (latency)
        age = t_s - gps.t_s
        if age > 0:
            r = r + v * age
        if self.ekf is None:
            s = self.cfg
            self.ekf = orbit_ekf.OrbitEkfState.initial(t_s, r, v, s.gps_sigma_r_m, s.gps_sigma_v_mps)
            self.events.append((t_s, "orbit EKF initialised from GPS"))
        else:
            self.ekf.t_s = t_s
            self.last_gps_update = orbit_ekf.update_gps(self.ekf_spec, self.ekf, r, v)
        self.samples["gps"] = Sample(gps.t_s, gps.value, False)  # consumed

    def _references(self, t_s: float):
        """Onboard Sun and field directions in ECI at the estimated position."""
        if self.ekf is None or self.epoch_jd_utc is None:
            return None, None
        jd = self.jd_utc(t_s)
        r = self.ekf.x[:3]
        r_sun = onboard_sun.sun_position_eci_m(jd + TT_MINUS_UTC_S / 86400.0)
        s_eci = onboard_sun.sun_direction_from_sat(r, r_sun)
        eclipse = onboard_sun.in_shadow(r, r_sun)
        M = self._ecef_to_eci(t_s)
        b_ecef = onboard_wmm.field_ecef_nT(self.wmm, M.T @ r, onboard_time.decimal_year(jd))
        return (None if eclipse else s_eci), M @ b_ecef * 1e-9

    def _estimate_attitude(self, t_s: float) -> None:
        c = self.cfg
        dt = self.tick_us * 1e-6
        gyro = self.fresh("gyro", t_s, max_age_s=1.0)
        if self.att is not None and gyro is not None:
            mekf.propagate(self.mekf_spec, self.att, gyro.value, dt)
        s_ref, b_ref = self._references(t_s)
        mag = self.fresh("mag", t_s, max_age_s=1.0)
        sun = self.fresh("fss", t_s, max_age_s=1.0)
        sun_sigma = c.fss_sigma_rad
        if sun is None:
            sun, sun_sigma = self.fresh("css", t_s, max_age_s=1.0), c.css_sigma_rad
        self.q_quest = None
        if s_ref is None or b_ref is None or mag is None or sun is None:
            return
        b_norm = float(np.linalg.norm(mag.value))
        mag_sigma = c.mag_sigma_nT * 1e-9 / b_norm
        b_body = np.array([sun.value, mag.value / b_norm])
        r_ref = np.array([s_ref, b_ref / np.linalg.norm(b_ref)])
        res = quest(b_body, r_ref, np.array([1.0 / sun_sigma ** 2, 1.0 / mag_sigma ** 2]))
        self.q_quest, self.quest_loss = res.q_ib, res.loss
        if self.att is None:
            if gyro is not None:
                self.att = mekf.MekfState.initial(t_s, res.q_ib, np.zeros(3), 0.2, 1e-3)
                self.events.append((t_s, "attitude filter initialised from QUEST"))
            return
        mekf.update_attitude(self.att, res.q_ib, res.cov_rad2)

    # ------------------------------------------------------------------ modes

    def _enter(self, mode: str, t_s: float, why: str) -> None:
        self.mode = MODE_ID[mode]
        self.mode_since_s = t_s
        self._cond_since = None
        self.events.append((t_s, f"mode {mode}: {why}"))

    def _held(self, cond: bool, t_s: float) -> bool:
        """True once `cond` has held for hold_s without a break."""
        if not cond:
            self._cond_since = None
            return False
        if self._cond_since is None:
            self._cond_since = t_s
        return t_s - self._cond_since >= self.cfg.hold_s

    def _advance(self, t_s: float, why: str) -> None:
        if self.seq_index + 1 < len(self.sequence):
            self.seq_index += 1
            self._enter(self.sequence[self.seq_index], t_s, why)

    def _mode_logic(self, t_s: float) -> None:
        c = self.cfg
        name = MODES[self.mode]
        gyro = self.fresh("gyro", t_s, max_age_s=1.0)
        mag = self.fresh("mag", t_s, max_age_s=1.0)
        self.degraded = gyro is None or mag is None or (self.ekf is None and t_s > 10.0)
        if name != "safe" and (gyro is None or mag is None) and t_s > c.sensor_timeout_s:
            self._enter("safe", t_s, "attitude sensor timeout")
            return
        if name == "safe":
            if gyro is not None and mag is not None and self._held(True, t_s):
                self._enter(self.sequence[self.seq_index], t_s, "sensors back")
            return
        if name == "detumble":
            rate = float(np.linalg.norm(gyro.value)) if gyro is not None else math.inf
            if self._held(rate < c.detumble_exit_rate_radps, t_s):
                self._advance(t_s, f"rate {math.degrees(rate):.2f} deg/s")
        elif name == "sun_point":
            ok = self.att is not None and self.att_error_rad < math.radians(5.0)
            if self._held(ok, t_s) and self.ekf is not None:
                self._advance(t_s, "Sun acquired")

    # ------------------------------------------------------------------ control

    def _control(self, t_s: float) -> None:
        c = self.cfg
        name = MODES[self.mode]
        self.wheel_torque_cmd = np.zeros(self.n_wheels)
        self.dipole_cmd = np.zeros(3)
        self.thrust_on = False
        mag = self.fresh("mag", t_s, max_age_s=1.0)
        b_body = mag.value if mag is not None else None
        if name in ("detumble", "safe"):
            if b_body is not None and self.b_prev_body_T is not None:
                self.dipole_cmd = control.bdot_dipole(self.b_prev_body_T, b_body, self.tick_us * 1e-6,
                                                      c.bdot_gain_Am2s_per_T, c.mtq_max_dipole_Am2)
        else:
            target = None
            if self.att is not None:
                gyro = self.fresh("gyro", t_s, max_age_s=1.0)
                w = (gyro.value - self.att.bias_radps) if gyro is not None else np.zeros(3)
                tach = self.fresh("tach", t_s, max_age_s=1.0)
                h_w = (tach.value if tach is not None else np.zeros(self.n_wheels)) * c.wheel_rotor_inertia_kgm2
                if name == "sun_point":
                    s_ref, _ = self._references(t_s)
                    if s_ref is not None:
                        target = control.target_sun(s_ref, c.sun_axis_body, self.att.q_ib)
                    elif self.q_target is not None:
                        target = control.target_inertial(self.q_target)
                elif name in ("nominal", "manoeuvre") and self.ekf is not None:
                    target = control.target_velocity(self.ekf.x[:3], self.ekf.x[3:], c.thruster_axis_body, +1.0,
                                                     _secondary(c.thruster_axis_body))
                if target is not None:
                    cmd = control.wheel_control(self.ctrl_spec, self.att.q_ib, w, h_w, target)
                    self.wheel_torque_cmd = cmd.wheel_torque_Nm
                    self.att_error_rad = cmd.att_error_rad
                    self.q_target = target.q_ib
                    if b_body is not None:
                        h_body = self.wheel_axes.T @ h_w
                        self.dipole_cmd = control.momentum_dump_dipole(b_body, h_body, c.dump_gain_per_s,
                                                                       c.mtq_max_dipole_Am2)
            if name == "nominal" and self.ekf is not None:
                if self.energy_spec is None:
                    self._set_energy_target(specific_energy(self.ekf.x[:3], self.ekf.x[3:], self.force))
                e = energy_thrust(self.energy_spec, self.ekf.x[:3], self.ekf.x[3:])
                self.energy_error = e.e_minus_et_m2ps2
                self.thrust_cmd_N = e.thrust_t_N
                self.thrust_on = bool(self.att_error_rad < c.pointing_ok_rad)
        if b_body is not None:
            self.b_prev_body_T = b_body

    def _commands(self, tick_mod: int) -> list[tuple[str, dict[str, int]]]:
        fp = self.codec.from_physical
        t8 = tick_mod % 256
        out = []
        tq = {f"torque_{k}": float(self.wheel_torque_cmd[k]) if k < self.n_wheels else 0.0 for k in range(3)}
        raw = fp("WHEEL_TORQUE_CMD_0", tq)
        raw.update(tick_mod=t8, enable_mask=(1 << min(self.n_wheels, 3)) - 1)
        out.append(("WHEEL_TORQUE_CMD_0", raw))
        if self.n_wheels > 3:
            tq = {f"torque_{k}": float(self.wheel_torque_cmd[k]) if k < self.n_wheels else 0.0 for k in range(3, 6)}
            raw = fp("WHEEL_TORQUE_CMD_1", tq)
            raw.update(tick_mod=t8, enable_mask=(1 << (self.n_wheels - 3)) - 1)
            out.append(("WHEEL_TORQUE_CMD_1", raw))
        raw = fp("MTQ_CMD", {"dipole_x": self.dipole_cmd[0], "dipole_y": self.dipole_cmd[1],
                             "dipole_z": self.dipole_cmd[2]})
        raw.update(tick_mod=t8, enable=1)
        out.append(("MTQ_CMD", raw))
        raw = fp("THRUST_CMD", {"thrust": self.thrust_cmd_N if self.thrust_on else 0.0})
        raw.update(thruster_id=self.cfg.thruster_id, on=int(self.thrust_on), tick_mod=t8)
        out.append(("THRUST_CMD", raw))
        return out

    # ------------------------------------------------------------------ the cycle

    def cycle(self, t_us: int, tick_mod: int, frames: Sequence[DecodedFrame]) -> list[tuple[str, dict[str, int]]]:
        """One flight-software cycle; returns the actuator commands as raw DBC signals."""
        t_s = t_us * 1e-6
        self.counters["cycles"] += 1
        self._ingest(t_us, tick_mod, frames)
        for asm in self.assemblers.values():
            asm.push(_SYNC)  # the tick is over: an unfinished group is incomplete
        self._estimate_orbit(t_s)
        self._estimate_attitude(t_s)
        self._mode_logic(t_s)
        self._control(t_s)
        self._record(t_s)
        return self._commands(tick_mod)

    def warm_up(self) -> None:
        """Run each algorithm once on made-up inputs (this instance is spoiled after)."""
        r = np.array([6.8e6, 1.0e5, 2.0e5])
        v = np.array([-100.0, 7.5e3, 1.0e3])
        self.ekf = orbit_ekf.OrbitEkfState.initial(0.0, r, v, 10.0, 0.1)
        orbit_ekf.predict(self.ekf_spec, self.ekf, 0.1, 1e-4)
        orbit_ekf.update_gps(self.ekf_spec, self.ekf, r, v)
        res = quest(np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array([[0, 1.0, 0], [-1.0, 0, 0]]), np.array([1.0, 1.0]))
        self.att = mekf.MekfState.initial(0.0, res.q_ib, np.zeros(3), 0.1, 1e-3)
        mekf.propagate(self.mekf_spec, self.att, np.array([1e-3, 0, 0]), 0.1)
        mekf.update_attitude(self.att, res.q_ib, res.cov_rad2)
        mekf.update_vector(self.att, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 0.01)
        self.epoch_jd_utc = 2461000.5
        self._references(0.0)
        for tgt in (control.target_velocity(r, v, self.cfg.thruster_axis_body, 1.0, _secondary(self.cfg.thruster_axis_body)),
                    control.target_sun(np.array([1.0, 0, 0]), self.cfg.sun_axis_body, res.q_ib)):
            control.wheel_control(self.ctrl_spec, res.q_ib, np.zeros(3), np.zeros(self.n_wheels), tgt)
        control.bdot_dipole(np.array([1e-5, 0, 0]), np.array([1.1e-5, 0, 0]), 0.1, 1.0, 0.2)
        control.momentum_dump_dipole(np.array([1e-5, 2e-5, 0]), np.array([1e-3, 0, 0]), 1e-3, 0.2)
        self._set_energy_target(specific_energy(r, v, self.force))
        energy_thrust(self.energy_spec, r, v)
        self._commands(0)

    def _record(self, t_s: float) -> None:
        tm = {"t_s": t_s, "mode": self.mode, "mode_name": MODES[self.mode], "degraded": self.degraded,
              "quest_loss": self.quest_loss, "energy_error_m2ps2": self.energy_error,
              "thrust_cmd_N": self.thrust_cmd_N if self.thrust_on else 0.0,
              "att_error_target_deg": math.degrees(self.att_error_rad)}
        _put(tm, "q_quest", self.q_quest, "wxyz")
        if self.att is not None:
            _put(tm, "q_est", self.att.q_ib, "wxyz")
            _put(tm, "att_sigma_rad", np.sqrt(np.diag(self.att.P)[:3]), "xyz")
            _put(tm, "gyro_bias_radps", self.att.bias_radps, "xyz")
        else:
            _put(tm, "q_est", None, "wxyz")
            _put(tm, "att_sigma_rad", None, "xyz")
            _put(tm, "gyro_bias_radps", None, "xyz")
        if self.ekf is not None:
            _put(tm, "r_est_eci_m", self.ekf.x[:3], "xyz")
            _put(tm, "v_est_eci_mps", self.ekf.x[3:], "xyz")
            sd = np.sqrt(np.diag(self.ekf.P))
            _put(tm, "pos_sigma_m", sd[:3], "xyz")
            _put(tm, "vel_sigma_mps", sd[3:], "xyz")
        else:
            for k in ("r_est_eci_m", "v_est_eci_mps", "pos_sigma_m", "vel_sigma_mps"):
                _put(tm, k, None, "xyz")
        _put(tm, "q_target", self.q_target, "wxyz")
        _put(tm, "mtq_dipole_cmd_Am2", self.dipole_cmd, "xyz")
        for k in range(self.n_wheels):
            tm[f"wheel_torque_cmd_Nm_{k}"] = float(self.wheel_torque_cmd[k])
        self.telemetry = tm


def _secondary(axis) -> tuple:
    a = np.asarray(axis, float)
    return (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)


def _put(tm: dict, name: str, v, axes: str) -> None:
    for i, a in enumerate(axes):
        tm[f"{name}_{a}"] = float(v[i]) if v is not None else math.nan


_SYNC = DecodedFrame("SYNC", {}, 0x010, 0.0)
