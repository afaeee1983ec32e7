"""The flight software's cycle: decoded frames in, actuator commands out, every tick.

`FlightSoftware.cycle()` is the whole flight code of one 10 Hz cycle, independent of
how the frames arrived (a CAN bus in `hil` and `inprocess`, handed over directly in
`direct`): the drivers turn the raw counts of each sensor message into timed,
validated samples; the orbit EKF (seed thesis 000 §3.2) predicts and takes GPS
fixes; QUEST (Shuster & Oh 1981) and the multiplicative EKF estimate the attitude
from the Sun and the magnetic field against the onboard Sun ephemeris and WMM (their
slowly varying terms held over 10 s windows, firmware_sim.onboard.references);
the mode logic steps detumble → sun-point → nominal (velocity-aligned flight with
the energy controller of seed thesis 000 §3.1), flies the planned or commanded burns
in the manoeuvre mode with in-flight thrust determination (firmware_sim.manoeuvre,
seed thesis 001), and falls to safe when a sensor goes silent; the controllers
produce wheel torques, magnetorquer dipoles and the thrust level, which leave as raw
command signals for the DBC. With `adcs = "external"` a separate attitude unit holds
the commanded pointing: the cycle runs the orbit EKF and the energy controller only
(seed thesis 000's assumption; the long-mission express ticks of bench.run.express
reproduce that cycle bit for bit). Ground commands and parameter changes are queued
and take effect at the start of the next cycle.

Bounded work per cycle, no I/O, no randomness, no clock: the same frames (and the
same commands at the same cycles) give the same commands, bit for bit, which is what
regression of flight code needs.

The flight software never dies of its input. Every decoded sample is checked against
a physical band before a driver stores it (a GPS fix inside the LEO band and on the
clock, a field no stronger than the Earth's, a Sun direction above the sensor's
horizon, a wheel within its rating, a bench configuration that agrees with the one in
force); a refused frame is counted by message and reason in `rejected`, the stale
sample is kept, and the device shows stale in FSW_HEALTH for sensor_timeout_s. Each
stage of the cycle runs guarded (`_stage`): an exception or a non-finite estimate
puts the estimator back to its state before the stage, is counted (`estimator_faults`
for numerical failures, `software_errors` for anything else, which is also written to
`events` with its type and place) and leaves the cycle degraded; a controller that
cannot produce finite commands sends zeros and goes safe.
"""

from __future__ import annotations

import dataclasses
import math
import traceback
from collections import Counter
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

from firmware_sim import manoeuvre as mnv
from firmware_sim import mathutil as mu
from firmware_sim.attitude import control, mekf
from firmware_sim.attitude.quest import quest
from firmware_sim.config import MODE_ID, MODES, BurnConfig, FswConfig
from firmware_sim.onboard import frames as onboard_frames
from firmware_sim.onboard import references as onboard_refs
from firmware_sim.onboard import time as onboard_time
from firmware_sim.onboard import wmm as onboard_wmm
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.orbit.energy import EnergyControllerSpec, energy_thrust, target_energy
from firmware_sim.orbit.models import MU_EARTH_M3PS2, OMEGA_EARTH_RADPS, ForceModelSpec, specific_energy
from protocols.can_codec import GPS_GROUP, IMU_GROUP, CSS_GROUP, CanCodec, DecodedFrame, GroupAssembler

TT_MINUS_UTC_S = 69.184  # 37 s leap seconds (since 2017) + 32.184 s; valid for the mission epochs
THRUST_HOLD_US = 100_000  # thrust level recomputed at 10 Hz, held in between (seed 000 §3.1)
GPS_UPDATE_S = 1.0        # orbit EKF takes at most one fix per second (seed 000 §3.2, 1 Hz receiver)
# FSW_HEALTH.stale_sensor_mask bit of each driver (protocols/cubesat.dbc)
STALE_BIT = {"gps": 0, "mag": 1, "css": 2, "fss": 3, "gyro": 4, "accel": 5, "tach": 6}
# --- the physical bands a decoded value must fall in before the flight software uses it
# a GPS fix below the Earth's surface (WGS-84 polar radius) is no spacecraft's
R_SURFACE_MIN_M = 6_356_752.3
# the top of the LEO band the flight code is written for: 2000 km over the equator
R_LEO_MAX_M = 6_378_137.0 + 2_000_000.0
# slower than this (ECEF) nothing stays up above the re-entry altitudes the runs stop at
V_ECEF_MIN_MPS = 3_000.0
# the strongest geomagnetic field anywhere at the surface is about 67 000 nT (WMM2025):
# 70 000 nT plus margin for the sensor's bias and scale error
B_FIELD_MAX_NT = 80_000.0
# the weakest field in the LEO band is ~10 000 nT (2000 km over the South Atlantic
# anomaly); a vector much shorter has no direction worth using
B_FIELD_MIN_NT = 1_000.0
# a Sun sensor angle atan2(s_x, s_z) of the Sun in view has |angle| < 90 deg (s_z > 0)
FSS_ANGLE_MAX_DEG = 90.0
# a tachometer reading beyond twice the wheel's rated speed is no wheel's
TACH_RATING_MARGIN = 2.0
# bench tick periods the flight code runs at: 0.1 Hz .. 1000 Hz (the scenario's range)
TICK_US_MIN, TICK_US_MAX = 1_000, 10_000_000
# epochs the onboard time scales cover: the leap-second table (onboard.time) starts on
# 2012-07-01 (MJD 56109) and the calendar on which it rests ends in 2100 (MJD 88069)
EPOCH_MJD_MIN, EPOCH_MJD_MAX = 56_109, 88_069
TOD_US_MAX = 86_401_000_000       # a UTC day with a leap second
GPS_S_MIN = (56_109 - 44_244) * 86400.0 + 16.0       # 2012-07-01 in GPS seconds
GPS_S_MAX = (88_069 - 44_244) * 86400.0              # 2100-01-01
GPS_WEEK_MS = 604_800_000
# a receiver's fix time and the bench clock (BENCH_CONFIG/EPOCH + SYNC) agree within
# the latency the drivers undo (epoch_mod, at most 255 ticks) and the receiver's own
# rounding; a fix further off belongs to another time
GPS_CLOCK_TOLERANCE_S = 1.0
# above this cosine of the angle between Sun and field (in either frame; a sine
# below 1e-6) QUEST's covariance is singular to working precision: a single-vector
# update instead
QUEST_MAX_COS = 1.0 - 5e-13
# consecutive faulted cycles after which an estimator is started again from its sensors
FAULTS_TO_RESET = 10
# the signals of each sensor message the drivers read, in the order they use them
_SIGNALS_USED = {
    "MAG": ("bx", "by", "bz"), "FSS": ("alpha", "beta"),
    "TACH_0": ("w_0", "w_1", "w_2"), "TACH_1": ("w_3", "w_4", "w_5"),
    "GPS_POS_XY": ("x", "y"), "GPS_POS_Z_VX": ("z", "vx"), "GPS_VEL_YZ": ("vy", "vz"),
    "GYRO": ("wx", "wy", "wz"), "ACCEL": ("ax", "ay", "az"),
    "CSS_A": ("css_0", "css_1", "css_2", "css_3"), "CSS_B": ("css_4", "css_5"),
}


@dataclass
class Sample:
    """A driver's latest sample: its measurement time (s since the run epoch) and values."""

    t_s: float
    value: np.ndarray
    valid: bool


class FlightSoftware:
    """One instance is one flight computer running: build once, `cycle()` every tick."""

    def __init__(self, cfg: FswConfig, codec: CanCodec | None = None, *,
                 reference_window_s: float = onboard_refs.REFERENCE_WINDOW_S):
        self.codec = codec or CanCodec()
        # the window over which the attitude references' slow terms are held
        # (onboard.references; 0 evaluates them every cycle)
        self.reference_window_s = float(reference_window_s)
        self._slow: onboard_refs.SlowTerms | None = None
        self._refs_memo = None
        self.assemblers = {g.name: GroupAssembler(g) for g in (GPS_GROUP, IMU_GROUP, CSS_GROUP)}
        # message name -> the assemblers that take it (SYNC closes every group)
        self._route: dict[str, tuple[GroupAssembler, ...]] = {"SYNC": tuple(self.assemblers.values())}
        for asm in self.assemblers.values():
            for name in (asm.spec.opener, *asm.spec.members):
                self._route[name] = self._route.get(name, ()) + (asm,)
        self._drivers = {"MAG": self._mag, "FSS": self._fss, "TACH_0": self._tach, "TACH_1": self._tach}
        # (signal, factor, offset) of the signals used, from the DBC through the codec
        self._conv = {}
        for name, keys in _SIGNALS_USED.items():
            spec = {sig.name: sig for sig in self.codec.messages[name].signals}
            self._conv[name] = tuple((k, spec[k].factor, spec[k].offset) for k in keys)
        self.tick_us = 100_000
        self.epoch_jd_utc = None         # from BENCH_CONFIG / BENCH_EPOCH, else from GPS time
        self._epoch_parts = [None, None]
        self.samples: dict[str, Sample] = {}
        self.last_valid_t: dict[str, float] = {}
        self.counters = {"frames": 0, "stale": 0, "invalid": 0, "gps_fixes": 0, "gps_updates": 0, "cycles": 0,
                         "commands": 0, "commands_rejected": 0, "param_sets": 0, "burns": 0, "burns_aborted": 0,
                         "frames_rejected": 0, "estimator_faults": 0, "software_errors": 0, "nonfinite_state": 0}
        # refused input, "MESSAGE:reason" -> frames; and when each device last sent one
        self.rejected: Counter = Counter()
        self.last_rejected_t: dict[str, float] = {}
        # (stage, kind) -> count of guarded failures; consecutive faulted cycles per stage
        self.faults: Counter = Counter()
        self._fault_run: dict[str, int] = {}
        self.last_fault_t = -math.inf
        self.last_error: str | None = None   # the traceback of the last software error
        # the BENCH_CONFIG / BENCH_EPOCH values in force (the first ones accepted)
        self._bench_config: tuple | None = None
        self._bench_epoch: tuple | None = None
        self.wmm = onboard_wmm.load_wmm()
        self.energy_spec: EnergyControllerSpec | None = None
        self._configure(cfg)
        if cfg.target_r_eci_m is not None:
            self._set_energy_target(target_energy(np.asarray(cfg.target_r_eci_m), np.asarray(cfg.target_v_eci_mps),
                                                  self.force))
        self.ekf: orbit_ekf.OrbitEkfState | None = None
        self.att: mekf.MekfState | None = None
        self.last_gps_update = None
        self._gps_used_t_s = -math.inf
        # mode logic; "manoeuvre" is entered for burns, not stepped into
        self.sequence = [m for m in cfg.mode_sequence if m != "manoeuvre"] or ["nominal"]
        self.seq_index = 0
        self.mode = MODE_ID[self.sequence[0]]
        self.mode_since_s = 0.0
        self._cond_since: float | None = None
        self.safe_commanded = False
        self.degraded = False
        self.stale_mask = 0
        self.events: list[tuple[float, str]] = []
        # manoeuvres and propellant book-keeping
        self.burn_queue: list[BurnConfig] = list(cfg.burns)
        self.burn_index = 0
        self.burn: mnv.BurnRun | None = None
        self.last_burn: mnv.BurnRun | None = None
        self.mode_before_burn: str | None = None
        self.propellant_used_kg = 0.0
        self.thrust_truth_N: float | None = None    # set by a test bench that knows the truth
        self.thrust_axis_error_rad = math.nan
        self._thrust_eci_N = np.zeros(3)  # burn thrust vector commanded last cycle (EKF input)
        self._next_thrust_us = 0
        # ground commands and parameter sets, applied at the start of the next cycle
        self.pending: list[tuple] = []
        # last outputs
        self.b_prev_body_T = None
        self.wheel_torque_cmd = np.zeros(self.n_wheels)
        self.dipole_cmd = np.zeros(3)
        self.thrust_cmd_N = 0.0
        self.thrust_on = False
        self._energy_wants_thrust = True
        self.q_quest = None
        self.quest_loss = math.nan
        self.quest_sigma_rad = np.full(3, math.nan)
        self.q_target = None
        self.att_error_rad = math.nan
        self.energy_error = math.nan
        self.w_body_radps = np.zeros(3)
        self.wheel_speed_radps = np.zeros(self.n_wheels)
        self.t_s = 0.0
        self._telemetry: dict = {}
        self._telemetry_cycle = 0

    def _configure(self, cfg: FswConfig) -> None:
        """(Re)build everything derived from the configuration table (at start and on PARAM_SET)."""
        self.cfg = cfg
        self.inertia = np.asarray(cfg.inertia_kgm2, float)
        self.wheel_axes = np.asarray(cfg.wheel_axes_body, float)  # (n, 3)
        self.n_wheels = len(self.wheel_axes)
        # q_sensor_body maps body vectors into the sensor frame (the sensors' convention):
        # sensor -> body is its transpose
        self.c_body_mag = mu.quat_to_dcm(np.asarray(cfg.mag_q_sensor_body, float)).T
        self.c_body_gyro = mu.quat_to_dcm(np.asarray(cfg.gyro_q_sensor_body, float)).T
        self.c_body_fss = mu.quat_to_dcm(np.asarray(cfg.fss_q_sensor_body, float)).T
        self.css_normals = np.asarray(cfg.css_normals_body, float)
        self.thrust_axis = mu.unit(np.asarray(cfg.thruster_axis_body, float))
        # the nominal (velocity-aligned) target's axes, as configured
        self.thrust_axis_cfg = np.asarray(cfg.thruster_axis_body, float)
        self.secondary_axis = np.asarray(_secondary(cfg.thruster_axis_body), float)
        self.torque_axis, self.lever_m = mnv.torque_axis(cfg.thruster_position_body_m, cfg.com_body_m,
                                                         self.thrust_axis)
        self.force = ForceModelSpec(mass_kg=cfg.mass_kg, cd_area_m2=cfg.drag_cd * cfg.drag_area_m2,
                                    zonal_degree=int(cfg.orbit_zonal_degree))
        self.ekf_spec = orbit_ekf.OrbitEkfSpec(force=self.force, q_sqrt_m_s1p5=cfg.ekf_q_sqrt_m_s1p5,
                                               sigma_r_m=cfg.gps_sigma_r_m, sigma_v_mps=cfg.gps_sigma_v_mps)
        self.ekf_spec_burn = self.ekf_spec
        self.mekf_spec = mekf.MekfSpec(sigma_v_rad_sqrts=cfg.gyro_arw_rad_sqrts, sigma_u_rad_s1p5=cfg.gyro_rrw_rad_s1p5)
        self.ctrl_spec = control.AttitudeControlSpec(
            inertia_kgm2=self.inertia, kp_Nm=cfg.kp_Nm, kd_Nms=cfg.kd_Nms, w_max_radps=cfg.slew_rate_max_radps,
            tau_max_Nm=cfg.wheel_max_torque_Nm,
            h_max_Nms=0.9 * cfg.wheel_rotor_inertia_kgm2 * cfg.wheel_max_speed_radps,
            wheel_axes_body=self.wheel_axes.T)
        if self.energy_spec is not None:
            self._set_energy_target(self.energy_spec.target_energy_m2ps2)

    def mass_kg(self) -> float:
        """Current wet mass: the configured mass less the propellant the thrust commands used."""
        return self.cfg.mass_kg - self.propellant_used_kg

    # ------------------------------------------------------------------ time

    def jd_utc(self, t_s: float) -> float:
        if self.epoch_jd_utc is None:
            return math.nan
        return self.epoch_jd_utc + t_s / 86400.0

    def _set_epoch(self, name: str, raw: dict) -> None:
        """Take the bench timing: the first BENCH_CONFIG / BENCH_EPOCH inside the bands
        is the one in force for the run; one that disagrees with it is refused."""
        if name == "BENCH_CONFIG":
            value = (int(raw["tick_us"]), int(raw["epoch_mjd_day"]))
            if not TICK_US_MIN <= value[0] <= TICK_US_MAX:
                return self._reject("bench", name, "tick_period_out_of_range")
            if not EPOCH_MJD_MIN <= value[1] <= EPOCH_MJD_MAX:
                return self._reject("bench", name, "epoch_outside_onboard_time_table")
            if self._bench_config is not None:
                if value != self._bench_config:
                    self._reject("bench", name, "disagrees_with_config_in_force")
                return
            self._bench_config = value
            self.tick_us = value[0]
            self._epoch_parts[0] = value[1]
        else:
            value = (int(raw["epoch_tod_us"]), int(raw["run_id"]))
            if not 0 <= value[0] < TOD_US_MAX:
                return self._reject("bench", name, "time_of_day_beyond_day")
            if self._bench_epoch is not None:
                if value != self._bench_epoch:
                    self._reject("bench", name, "disagrees_with_epoch_in_force")
                return
            self._bench_epoch = value
            self._epoch_parts[1] = value[0]
        if None not in self._epoch_parts:
            self.epoch_jd_utc = 2400000.5 + self._epoch_parts[0] + self._epoch_parts[1] / 86400e6

    def _set_energy_target(self, e_t: float) -> None:
        c = self.cfg
        self.energy_spec = EnergyControllerSpec(target_energy_m2ps2=e_t, gain=c.energy_gain,
                                                gain_form=c.energy_gain_form, t_min_N=c.thrust_min_N,
                                                t_max_N=c.thrust_max_N, force=self.force,
                                                direction=float(c.energy_direction))

    # ------------------------------------------------------------------ drivers

    def _epoch_of(self, t_us: int, tick_mod8_now: int, epoch_mod: int) -> float:
        age_ticks = (tick_mod8_now - int(epoch_mod)) % 256
        return (t_us - age_ticks * self.tick_us) * 1e-6

    def _ingest(self, t_us: int, tick_mod: int, frames: Sequence[DecodedFrame]) -> None:
        now8 = tick_mod % 256
        counters = self.counters
        route = self._route
        drivers = self._drivers
        for f in frames:
            counters["frames"] += 1
            name = f.name
            try:
                if name in ("BENCH_CONFIG", "BENCH_EPOCH"):
                    self._set_epoch(name, f.signals)
                    continue
                # a frame goes only to the assembler of its group (the others ignore it)
                for asm in route.get(name, ()):
                    done = asm.push(f)
                    if done is not None:
                        self._group(done.group, done.frames, t_us, now8)
                driver = drivers.get(name)
                if driver is not None:
                    driver(name, f.signals, t_us, now8)
            except Exception as err:  # noqa: BLE001 - one frame never ends the cycle; counted in _fault
                self._fault("drivers", None, None, err)

    def _physical(self, name: str, raw) -> list[float]:
        """The physical values of the signals of `name` the drivers use, in the order of
        _SIGNALS_USED: raw · factor + offset, the DBC conversion of
        CanCodec.to_physical, bit for bit, without building a dict per message."""
        return [float(raw[key]) * factor + offset for key, factor, offset in self._conv[name]]

    def _reject(self, key: str, name: str, reason: str) -> None:
        """Refuse one decoded frame (or group): counted by message and reason, the
        device's stale sample kept, the device shown stale for sensor_timeout_s. The
        first refusal of each kind, and every tenfold after, goes to the events."""
        self.counters["frames_rejected"] += 1
        tag = f"{name}:{reason}"
        self.rejected[tag] += 1
        self.last_rejected_t[key] = self.t_s
        n = self.rejected[tag]
        if n == 10 ** (len(str(n)) - 1):
            self.events.append((self.t_s, f"input refused x{n}: {tag}"))

    def _mag(self, name: str, raw, t_us: int, now8: int) -> None:
        b = np.array(self._physical(name, raw))
        ok = raw["valid"] == 1 and raw["saturated"] == 0 and raw["fault"] == 0
        if ok and not B_FIELD_MIN_NT <= mu.norm3(b) <= B_FIELD_MAX_NT:
            return self._reject("mag", name, "field_magnitude_not_geomagnetic")
        self._store("mag", self._epoch_of(t_us, now8, raw["epoch_mod"]), self.c_body_mag @ b * 1e-9, ok)

    def _fss(self, name: str, raw, t_us: int, now8: int) -> None:
        alpha, beta = self._physical(name, raw)
        ok = raw["valid"] == 1 and raw["in_fov"] == 1 and raw["eclipse"] == 0 and raw["fault"] == 0
        if ok and not (abs(alpha) < FSS_ANGLE_MAX_DEG and abs(beta) < FSS_ANGLE_MAX_DEG):
            return self._reject("fss", name, "sun_angle_beyond_sensor_horizon")
        s = np.array([math.tan(math.radians(alpha)), math.tan(math.radians(beta)), 1.0])
        self._store("fss", self._epoch_of(t_us, now8, raw["epoch_mod"]), self.c_body_fss @ (s / mu.norm3(s)), ok)

    def _tach(self, name: str, raw, t_us: int, now8: int) -> None:
        base = 0 if name == "TACH_0" else 3
        speeds = self._physical(name, raw)
        w_max = TACH_RATING_MARGIN * self.cfg.wheel_max_speed_radps
        if raw["valid"] == 1 and not all(abs(x) <= w_max for x in speeds[:max(0, self.n_wheels - base)]):
            return self._reject("tach", name, "wheel_speed_beyond_rating")
        prev = self.samples.get("tach")
        w = prev.value.copy() if prev is not None else np.zeros(self.n_wheels)
        for k, value in enumerate(speeds):
            if base + k < self.n_wheels:
                w[base + k] = value
        self._store("tach", self._epoch_of(t_us, now8, raw["epoch_mod"]), w, raw["valid"] == 1)

    def _gps_check(self, raw_t, rv: np.ndarray, t_sample_s: float) -> str | None:
        """Why a valid GPS fix is refused (None: it is a fix of this spacecraft, now)."""
        if raw_t["tow_ms"] >= GPS_WEEK_MS:
            return "time_of_week_beyond_week"
        gps_s = rv[6]
        if not GPS_S_MIN <= gps_s < GPS_S_MAX:
            return "gps_time_outside_onboard_time_table"
        r_m = mu.norm3(rv[0:3])
        if not R_SURFACE_MIN_M <= r_m <= R_LEO_MAX_M:
            return "position_outside_leo_band"
        # bound to the Earth: below escape speed, plus the frame's rotation at |r|
        v_max = math.sqrt(2.0 * MU_EARTH_M3PS2 / r_m) + OMEGA_EARTH_RADPS * r_m
        if not V_ECEF_MIN_MPS <= mu.norm3(rv[3:6]) <= v_max:
            return "speed_outside_orbit_band"
        if self.epoch_jd_utc is not None and abs(
                (onboard_time.jd_utc_from_gps(gps_s) - self.jd_utc(t_sample_s)) * 86400.0) > GPS_CLOCK_TOLERANCE_S:
            return "gps_time_disagrees_with_bench_clock"
        return None

    def _group(self, group: str, fr, t_us: int, now8: int) -> None:
        phys = self._physical
        if group == "GPS":
            raw_t = fr["GPS_TIME"].signals
            ok = raw_t["valid"] == 1 and raw_t["fix"] == 2 and raw_t["fault"] == 0
            gps_s = onboard_time.gps_seconds(int(raw_t["week"]), int(raw_t["tow_ms"]) * 1e-3)
            rv = np.array([*phys("GPS_POS_XY", fr["GPS_POS_XY"].signals),
                           *phys("GPS_POS_Z_VX", fr["GPS_POS_Z_VX"].signals),
                           *phys("GPS_VEL_YZ", fr["GPS_VEL_YZ"].signals), gps_s])
            t_sample_s = self._epoch_of(t_us, now8, raw_t["epoch_mod"])
            why = self._gps_check(raw_t, rv, t_sample_s) if ok else None
            if why is not None:
                return self._reject("gps", "GPS_TIME", why)
            self._store("gps", t_sample_s, rv, ok)
            if ok:
                self.counters["gps_fixes"] += 1
        elif group == "IMU":
            g = fr["GYRO"].signals
            ok = g["valid"] == 1 and g["saturated"] == 0 and g["fault"] == 0
            te = self._epoch_of(t_us, now8, g["epoch_mod"])
            self._store("gyro", te, self.c_body_gyro @ np.array(phys("GYRO", g)), ok)
            self._store("accel", te, self.c_body_gyro @ np.array(phys("ACCEL", fr["ACCEL"].signals)), ok)
        elif group == "CSS":
            a = fr["CSS_A"].signals
            b = fr["CSS_B"].signals
            counts = np.array([*phys("CSS_A", a), *phys("CSS_B", b)])
            ok = a["valid"] == 1 and a["eclipse"] == 0 and a["fault"] == 0 and b["fault"] == 0
            s = (counts[:, None] * self.css_normals).sum(axis=0) / self.cfg.css_full_scale_counts
            n = mu.norm3(s)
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
        if ok:
            self.last_valid_t[key] = t_s

    def fresh(self, key: str, t_s: float, max_age_s: float | None = None) -> Sample | None:
        s = self.samples.get(key)
        if s is None or not s.valid:
            return None
        if t_s - s.t_s > (self.cfg.sensor_timeout_s if max_age_s is None else max_age_s):
            return None
        return s

    # ------------------------------------------------------------------ estimation

    def _estimate_orbit(self, t_s: float) -> bool:
        """Predict over the last tick with the thrust that was commanded for it, then take
        a GPS fix (at most one a second). Returns True when a fix was taken."""
        dt = self.tick_us * 1e-6
        mass = self.mass_kg()
        if self.thrust_on:
            # the propellant the last command used (dm = F dt / (Isp g0)), booked after the tick
            self.propellant_used_kg += self.thrust_cmd_N * dt / (self.cfg.isp_s * mnv.G0_MPS2)
        if self.ekf is not None:
            if self.thrust_on and self.burn is not None:
                # a burn is a known input along the commanded axis (ZOH over the tick),
                # its level uncertain: the burn's process noise covers that
                orbit_ekf.predict(self.ekf_spec_burn, self.ekf, dt, 0.0, mass)
                a = self._thrust_eci_N / mass
                self.ekf.x[3:] += a * dt
                self.ekf.x[:3] += 0.5 * a * dt * dt
            else:
                # the commanded thrust along T̂, signed: retrograde in a −T̂ attitude
                thrust_t = self.thrust_cmd_N * self.cfg.energy_direction if self.thrust_on else 0.0
                orbit_ekf.predict(self.ekf_spec, self.ekf, dt, thrust_t, mass)
            if self.burn is not None:
                mnv.step_coast(self.burn, self.ekf_spec, self.ekf, dt, t_s, mass)
        gps = self.fresh("gps", t_s, max_age_s=0.5 * dt)
        if gps is None or gps.t_s < self._gps_used_t_s + GPS_UPDATE_S - 1e-6:
            return False
        gps_s = float(gps.value[6])
        if self.epoch_jd_utc is None:
            # no bench epoch on the bus: the receiver's clock is the time reference
            self.epoch_jd_utc = onboard_time.jd_utc_from_gps(gps_s) - gps.t_s / 86400.0
            self.events.append((t_s, "epoch set from GPS time"))
        # the fix is rotated at its own GPS epoch (week, time of week), the receiver's time,
        # with the precession-nutation of the window (onboard.references)
        slow = self._slow_terms(t_s)
        r, v = gps_fix_eci(gps.value, slow.c_gcrf_tod, slow.eqeq_rad, t_s - gps.t_s)
        self._gps_used_t_s = gps.t_s
        self.samples["gps"] = Sample(gps.t_s, gps.value, False)  # consumed
        if self.ekf is None:
            s = self.cfg
            self.ekf = orbit_ekf.OrbitEkfState.initial(t_s, r, v, s.gps_sigma_r_m, s.gps_sigma_v_mps)
            self.events.append((t_s, "orbit EKF initialised from GPS"))
            return False
        self.ekf.t_s = t_s
        self.last_gps_update = orbit_ekf.update_gps(self.ekf_spec, self.ekf, r, v)
        self.counters["gps_updates"] += 1
        return True

    def _slow_terms(self, t_s: float) -> onboard_refs.SlowTerms:
        """The reference model's slow terms for the window holding `t_s`, evaluated at
        the window's centre once per window (every cycle with a window of 0): a pure
        function of the time, whatever the cycles that asked before."""
        w = self.reference_window_s
        k = math.floor(t_s / w) if w > 0 else t_s
        key = (self.epoch_jd_utc, k)
        if self._slow is None or self._slow.key != key:
            jd = self.jd_utc((k + 0.5) * w if w > 0 else t_s)
            self._slow = onboard_refs.slow_terms(self.wmm, jd, jd + TT_MINUS_UTC_S / 86400.0, key,
                                                 with_attitude=self.cfg.adcs != "external")
        return self._slow

    def _references(self, t_s: float):
        """Onboard Sun (None in the shadow) and field [T] directions in ECI at the
        estimated position; computed once per cycle (attitude estimation and the
        sun-pointing target ask for the same)."""
        if self.ekf is None or self.epoch_jd_utc is None:
            return None, None
        memo = self._refs_memo
        if memo is not None and memo[0] == t_s and memo[1] is self.ekf.x:
            return memo[2]
        refs = onboard_refs.references(self._slow_terms(t_s), self.jd_utc(t_s), self.ekf.x[:3])
        self._refs_memo = (t_s, self.ekf.x, refs)
        return refs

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
        if b_ref is None or mag is None:
            return
        b_norm = mu.norm3(mag.value)
        mag_sigma = c.mag_sigma_nT * 1e-9 / b_norm
        if s_ref is None or sun is None:
            # no Sun (eclipse, or no sun sensor): the field alone still fixes two axes
            # (Markley & Crassidis 2014, §6.2 vector measurement update)
            if self.att is not None:
                mekf.update_vector(self.att, mag.value / b_norm, b_ref, mag_sigma)
            return
        b_body = np.array([sun.value, mag.value / b_norm])
        r_ref = np.array([s_ref, b_ref / mu.norm3(b_ref)])
        if max(abs(b_body[0] @ b_body[1]), abs(r_ref[0] @ r_ref[1])) > QUEST_MAX_COS:
            # Sun and field (nearly) parallel: the rotation about them is unobservable and
            # QUEST's covariance singular; the field alone still fixes two axes
            self.faults[("attitude", "collinear_vectors")] += 1
            if self.att is not None:
                mekf.update_vector(self.att, mag.value / b_norm, b_ref, mag_sigma)
            return
        res = quest(b_body, r_ref, np.array([1.0 / sun_sigma ** 2, 1.0 / mag_sigma ** 2]))
        self.q_quest, self.quest_loss = res.q_ib, res.loss
        self.quest_sigma_rad = np.sqrt(np.maximum(np.diag(res.cov_rad2), 0.0))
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

    def _sensor_health(self, t_s: float) -> None:
        """Stale mask: a fitted sensor without a valid sample for sensor_timeout_s, or
        any device whose frames were refused within sensor_timeout_s."""
        mask = 0
        for key in self.cfg.sensors_fitted:
            if key in STALE_BIT and self._silent(key, t_s):
                mask |= 1 << STALE_BIT[key]
        for key, t_rej in self.last_rejected_t.items():
            if key in STALE_BIT and t_s - t_rej < self.cfg.sensor_timeout_s:
                mask |= 1 << STALE_BIT[key]
        self.stale_mask = mask

    def _mode_logic(self, t_s: float) -> None:
        c = self.cfg
        name = MODES[self.mode]
        gyro = self.fresh("gyro", t_s, max_age_s=1.0)
        mag = self.fresh("mag", t_s, max_age_s=1.0)
        self.degraded = ((c.adcs != "external" and (gyro is None or mag is None))
                         or (self.ekf is None and t_s > 10.0) or self.stale_mask != 0
                         or self.troubled(t_s))
        silent = ("gyro" in c.sensors_fitted and self._silent("gyro", t_s)) or \
            ("mag" in c.sensors_fitted and self._silent("mag", t_s))
        if name != "safe" and silent:
            self._abort_burn(t_s, "attitude sensor timeout")
            self._enter("safe", t_s, "attitude sensor timeout")
            return
        if name == "safe":
            if not self.safe_commanded and gyro is not None and mag is not None and self._held(True, t_s):
                self._enter(self.sequence[self.seq_index], t_s, "sensors back")
            return
        if name == "detumble":
            rate = mu.norm3(gyro.value) if gyro is not None else math.inf
            if self._held(rate < c.detumble_exit_rate_radps, t_s):
                self._advance(t_s, f"rate {math.degrees(rate):.2f} deg/s")
            return
        if name == "sun_point" and self.burn is None:
            ok = self.att is not None and self.att_error_rad < c.sun_point_ok_rad
            if self._held(ok, t_s) and self.ekf is not None:
                self._advance(t_s, "Sun acquired")
        self._burn_logic(t_s)

    def troubled(self, t_s: float) -> bool:
        """A guarded stage failed, or some input was refused, within sensor_timeout_s
        (the cycle is degraded; a fast path that does not re-check input must not run)."""
        timeout = self.cfg.sensor_timeout_s
        return t_s - self.last_fault_t < timeout or any(t_s - t < timeout for t in self.last_rejected_t.values())

    def _silent(self, key: str, t_s: float) -> bool:
        """No valid sample for sensor_timeout_s (from the start, for one never heard)."""
        return t_s - self.last_valid_t.get(key, 0.0) > self.cfg.sensor_timeout_s

    # ------------------------------------------------------------------ manoeuvres

    def _burn_logic(self, t_s: float) -> None:
        """Plan the next burn, enter the manoeuvre mode one slew lead ahead, leave it after."""
        c = self.cfg
        if self.burn is None and self.burn_index < len(self.burn_queue) and self.ekf is not None:
            b = self.burn_queue[self.burn_index]
            if t_s >= max(b.not_before_s, -math.inf if b.start_s is None else b.start_s) - c.burn_lead_s:
                self._plan_burn(b, t_s, f"burn {self.burn_index}")
                self.burn_index += 1
        run = self.burn
        if run is None:
            return
        name = MODES[self.mode]
        if name != "manoeuvre" and run.t_on_s is None and t_s >= run.start_s - c.burn_lead_s:
            self.mode_before_burn = name
            self._enter("manoeuvre", t_s, f"{run.label} in {run.start_s - t_s:.0f} s")
        elif run.t_on_s is None and t_s > run.start_s + c.burn_lead_s:
            self._abort_burn(t_s, "thruster axis not on the burn direction")
        elif name == "manoeuvre" and run.fired:
            self._enter(self.mode_before_burn or self.sequence[self.seq_index], t_s, f"{run.label} done")
        if run.fired and t_s >= run.t_off_s + c.thrust_est_window_s:
            self._finish_burn(t_s)

    def _plan_burn(self, b: BurnConfig, t_s: float, label: str) -> None:
        dt = self.tick_us * 1e-6
        start = mnv.burn_start_s(b, t_s, self.ekf.x[:3], self.ekf.x[3:], self.cfg.burn_lead_s)
        self.burn = mnv.BurnRun(b, label, start, max(1, int(round(b.duration_s / dt))))
        self.counters["burns"] += 1
        self.events.append((t_s, f"{label}: {b.direction} {b.thrust_N:.4g} N {b.duration_s:g} s at t={start:.1f}"))

    def _abort_burn(self, t_s: float, why: str) -> None:
        if self.burn is None:
            return
        if self.burn.t_on_s is None or self.burn.firing:
            self.counters["burns_aborted"] += 1
            self.events.append((t_s, f"{self.burn.label} aborted: {why}"))
            self.burn.n_ticks = self.burn.ticks_fired
        self._finish_burn(t_s)

    def _finish_burn(self, t_s: float) -> None:
        run = self.burn
        run.finished = True
        self.events.append((t_s, mnv.summary_text(run)))
        self.last_burn, self.burn = run, None
        if MODES[self.mode] == "manoeuvre":   # an aborted burn: back to where it came from
            self._enter(self.mode_before_burn or self.sequence[self.seq_index], t_s, f"{run.label} ended")

    def _burn_control(self, t_s: float, w_body, h_w) -> bool:
        """Manoeuvre mode: thruster axis onto the burn direction; thrust on for n ticks.
        Returns True during a spin-up burn's firing (the wheels keep the spin on the
        torque axis; no momentum dumping)."""
        run, c = self.burn, self.cfg
        if run is None or self.ekf is None or self.att is None:
            return False
        r, v = self.ekf.x[:3], self.ekf.x[3:]
        d = mnv.burn_direction(run.burn, r, v)
        # roll about the thrust axis left free: the smallest rotation that puts the axis on
        # the burn direction (the shortest slew); ±T̂ turns at the orbit rate, ±ĥ is fixed
        tgt = control.target_sun(d, self.thrust_axis, self.att.q_ib)
        w_t = mu.cross3(r, v) / (r @ r) if run.burn.direction in ("along", "anti") else np.zeros(3)
        target = control.Target(tgt.q_ib, w_t)
        q_t = tgt.q_ib
        c_ib = mu.quat_to_dcm(self.att.q_ib)
        self.thrust_axis_error_rad = math.acos(min(1.0, max(-1.0, float((c_ib @ self.thrust_axis) @ d))))
        hold = False
        if run.firing or (run.t_on_s is None and t_s >= run.start_s - 1e-9
                          and self.thrust_axis_error_rad < c.burn_pointing_ok_rad):
            if run.t_on_s is None:
                mnv.start_coast(run, self.ekf, t_s, self.mass_kg())
                if self.lever_m > 1e-3:
                    run.h_axis_on = self._h_axis(w_body, h_w)
                qb = max(c.ekf_q_sqrt_m_s1p5, c.burn_q_frac * run.burn.thrust_N / self.mass_kg()
                         * math.sqrt(run.burn.duration_s))
                self.ekf_spec_burn = dataclasses.replace(self.ekf_spec, q_sqrt_m_s1p5=qb)
                self.events.append((t_s, f"{run.label}: thrust on"))
            self.thrust_on = True
            self.thrust_cmd_N = min(max(run.burn.thrust_N, c.thrust_min_N), c.thrust_max_N)
            self._thrust_eci_N = self.thrust_cmd_N * (c_ib @ self.thrust_axis)
            run.ticks_fired += 1
            if run.fired:
                run.t_off_s = t_s + self.tick_us * 1e-6
            hold = run.burn.kind == "spinup"
        if hold:
            # spin-up: the wheels keep the body turning about the torque axis only
            # (manoeuvre.spinup_hold_torque), so the momentum about it changes by the
            # thruster's torque alone (seed 001 Eq. 3.9)
            u = mnv.spinup_hold_torque(w_body, self.wheel_axes.T @ h_w, self.inertia, self.torque_axis, c.kd_Nms)
            tau_w = -(self.ctrl_spec.wheel_pinv @ u)
            peak = float(np.max(np.abs(tau_w)))
            if peak > c.wheel_max_torque_Nm:
                tau_w = tau_w * (c.wheel_max_torque_Nm / peak)
            self.wheel_torque_cmd = tau_w
        else:
            cmd = control.wheel_control(self.ctrl_spec, self.att.q_ib, w_body, h_w, target)
            self.wheel_torque_cmd = cmd.wheel_torque_Nm
            self.att_error_rad = cmd.att_error_rad
        self.q_target = q_t
        return hold

    def _h_axis(self, w_body, h_w) -> float:
        """Angular momentum about the thruster's torque axis, â·(J ω + A h_w)."""
        return float(self.torque_axis @ (self.inertia @ w_body + self.wheel_axes.T @ h_w))

    def _burn_estimates(self, t_s: float, gps_updated: bool, w_body, h_w) -> None:
        run = self.burn
        if run is None or run.t_on_s is None:
            return
        c = self.cfg
        truth = self.thrust_truth_N
        acc = self.samples.get("accel")
        if acc is not None and acc.valid and run.t_on_s < acc.t_s <= (run.t_off_s or math.inf) + 1e-9 \
                and acc.t_s > run.last_accel_t_s:
            run.accel_body.append(acc.value.copy())
            run.last_accel_t_s = acc.t_s
        cut_off = run.fired and abs(t_s - run.t_off_s) < 0.5e-6 * self.tick_us
        if run.accel_body and (gps_updated or cut_off):   # 1 Hz and at cut-off: bounded work
            c_ib = mu.quat_to_dcm(self.att.q_ib) if self.att is not None else np.eye(3)
            mnv.accel_estimate(run, self.thrust_axis, run.mass_on_kg,
                               mnv.drag_body(self.force, self.ekf.x, c_ib, self.mass_kg()),
                               c.accel_sigma_mps2, c.accel_bias_sigma_mps2, truth)
        if w_body is not None and self.fresh("gyro", t_s, max_age_s=1.0) is not None \
                and t_s <= (run.t_off_s if run.t_off_s is not None else math.inf) + 1e-9:
            # the momentum about the torque axis while the gyro measures: a rate beyond its
            # range leaves Eq. 3.9 the unsaturated part of the burn (constant thrust)
            run.h_axis_last, run.t_h_last_s = self._h_axis(w_body, h_w), t_s
        if run.fired and "spinup" not in run.estimates and t_s >= run.t_off_s - 1e-9 \
                and run.t_h_last_s > run.t_on_s:
            inertia_axis = float(self.torque_axis @ self.inertia @ self.torque_axis)
            sigma_w = c.gyro_arw_rad_sqrts / math.sqrt(self.tick_us * 1e-6)
            mnv.spinup_estimate(run, run.h_axis_last, run.t_h_last_s, inertia_axis, self.lever_m, sigma_w, truth)
        if gps_updated:
            mnv.orbit_estimates(run, self.ekf, t_s, self.force, truth)

    # ------------------------------------------------------------------ ground commands

    def queue(self, kind: str, *args) -> None:
        """Queue a ground command or parameter set; it takes effect at the start of the
        next cycle, so a run is reproducible from the cycles at which commands arrived."""
        self.pending.append((kind, *args))

    def _apply_pending(self, t_s: float) -> None:
        pending, self.pending = self.pending, []
        for kind, *args in pending:
            self.counters["commands"] += 1
            if kind == "set_mode":
                self._command_mode(args[0], t_s)
            elif kind == "param":
                field, value = args
                self._configure(dataclasses.replace(self.cfg, **{field: float(value)}))
                self.counters["param_sets"] += 1
                self.events.append((t_s, f"param {field} = {float(value):.6g}"))
            elif kind == "burn":
                self._command_burn(args[0], t_s)

    def _command_mode(self, mode: str, t_s: float) -> None:
        if mode == "manoeuvre":
            self.counters["commands_rejected"] += 1
            self.events.append((t_s, "manoeuvre mode is entered by a burn command"))
            return
        self._abort_burn(t_s, "mode commanded")
        self.safe_commanded = mode == "safe"
        if mode in self.sequence:
            self.seq_index = self.sequence.index(mode)
        self._enter(mode, t_s, "ground command")

    def _command_burn(self, b: BurnConfig, t_s: float) -> None:
        if self.burn is not None or self.ekf is None or MODES[self.mode] in ("safe", "detumble"):
            self.counters["commands_rejected"] += 1
            self.events.append((t_s, "burn command rejected: busy, no orbit or not pointing"))
            return
        self._plan_burn(b, t_s, f"ground burn {self.counters['burns']}")

    # ------------------------------------------------------------------ control

    def _control(self, t_s: float, t_us: int) -> tuple:
        c = self.cfg
        name = MODES[self.mode]
        self.wheel_torque_cmd = np.zeros(self.n_wheels)
        self.dipole_cmd = np.zeros(3)
        thrust_was = self.thrust_cmd_N
        self.thrust_on = False
        self._thrust_eci_N = np.zeros(3)
        mag = self.fresh("mag", t_s, max_age_s=1.0)
        b_body = mag.value if mag is not None else None
        w = h_w = None
        if self.att is not None:
            gyro = self.fresh("gyro", t_s, max_age_s=1.0)
            w = (gyro.value - self.att.bias_radps) if gyro is not None else np.zeros(3)
            tach = self.fresh("tach", t_s, max_age_s=1.0)
            h_w = (tach.value if tach is not None else np.zeros(self.n_wheels)) * c.wheel_rotor_inertia_kgm2
        if name in ("detumble", "safe"):
            if b_body is not None and self.b_prev_body_T is not None:
                self.dipole_cmd = control.bdot_dipole(self.b_prev_body_T, b_body, self.tick_us * 1e-6,
                                                      c.bdot_gain_Am2s_per_T, c.mtq_max_dipole_Am2)
        elif name == "manoeuvre":
            hold = self._burn_control(t_s, w, h_w)
            if b_body is not None and h_w is not None and not hold:
                self.dipole_cmd = control.momentum_dump_dipole(b_body, self.wheel_axes.T @ h_w,
                                                               c.dump_gain_per_s, c.mtq_max_dipole_Am2)
        else:
            target = None
            if self.att is not None:
                if name == "sun_point":
                    s_ref, _ = self._references(t_s)
                    if s_ref is not None:
                        target = control.target_sun(s_ref, c.sun_axis_body, self.att.q_ib)
                    elif self.q_target is not None:
                        target = control.target_inertial(self.q_target)
                elif name == "nominal" and self.ekf is not None:
                    target = control.target_velocity(self.ekf.x[:3], self.ekf.x[3:], self.thrust_axis_cfg, +1.0,
                                                     self.secondary_axis)
                if target is not None:
                    cmd = control.wheel_control(self.ctrl_spec, self.att.q_ib, w, h_w, target)
                    self.wheel_torque_cmd = cmd.wheel_torque_Nm
                    self.att_error_rad = cmd.att_error_rad
                    self.q_target = target.q_ib
                    if b_body is not None:
                        h_body = self.wheel_axes.T @ h_w
                        self.dipole_cmd = control.momentum_dump_dipole(b_body, h_body, c.dump_gain_per_s,
                                                                       c.mtq_max_dipole_Am2)
            self.thrust_cmd_N = thrust_was
            if name == "nominal" and self.ekf is not None:
                if self.energy_spec is None:
                    self._set_energy_target(specific_energy(self.ekf.x[:3], self.ekf.x[3:], self.force))
                if t_us >= self._next_thrust_us:
                    # 10 Hz thrust level, held in between whatever the tick rate
                    self._next_thrust_us = t_us - t_us % THRUST_HOLD_US + THRUST_HOLD_US
                    e = energy_thrust(self.energy_spec, self.ekf.x[:3], self.ekf.x[3:])
                    self.energy_error = e.e_minus_et_m2ps2
                    self.thrust_cmd_N = e.thrust_t_N
                    self._energy_wants_thrust = not (c.energy_off_when_surplus
                                                     and e.thrust_unclamped_N < c.thrust_min_N)
                # with an external attitude unit the pointing is its business (no gate)
                pointing_ok = c.adcs == "external" or self.att_error_rad < c.pointing_ok_rad
                self.thrust_on = bool(pointing_ok) and self._energy_wants_thrust
        if b_body is not None:
            self.b_prev_body_T = b_body
        return w, h_w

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
        """One flight-software cycle; returns the actuator commands as raw DBC signals.
        Never raises: each stage runs guarded (`_stage`)."""
        t_s = t_us * 1e-6
        self.t_s = t_s
        self.counters["cycles"] += 1
        self._stage("commands_in", None, self._apply_pending, t_s)
        self._ingest(t_us, tick_mod, frames)
        for asm in self.assemblers.values():
            asm.push(_SYNC)  # the tick is over: an unfinished group is incomplete
        gps_updated = self._stage("orbit", "ekf", self._estimate_orbit, t_s) is True
        if self.cfg.adcs != "external":
            self._stage("attitude", "att", self._estimate_attitude, t_s)
        self._sensor_health(t_s)
        self._stage("modes", None, self._mode_logic, t_s)
        w, h_w = self._stage("control", "outputs", self._control, t_s, t_us) or (None, None)
        if w is not None:
            self.w_body_radps = w
            self.wheel_speed_radps = h_w / self.cfg.wheel_rotor_inertia_kgm2
        self._stage("burn_estimates", None, self._burn_estimates, t_s, gps_updated, w, h_w)
        cmds = self._stage("commands_out", None, self._commands, tick_mod)
        if cmds is None:   # not encodable: the safe answer
            self._zero_outputs()
            cmds = self._stage("commands_out", None, self._commands, tick_mod) or []
        return cmds

    # ------------------------------------------------------------------ the guard

    def _stage(self, stage: str, owns: str | None, fn, *args):
        """Run one stage of the cycle so that nothing it meets ends the flight software.

        `owns` names the state the stage produces ("ekf", "att", "outputs"): it must be
        finite afterwards. On an exception or a non-finite result the estimator is put
        back as it was before the stage (the previous estimate is kept), the failure is
        counted and the cycle runs degraded; returns None then, else what `fn` returned."""
        before = self._snapshot(owns)
        try:
            out = fn(*args)
        except Exception as err:  # noqa: BLE001 - counted and logged in _fault, never swallowed
            self._fault(stage, owns, before, err)
            return None
        if owns is not None and not self._finite(owns):
            self._fault(stage, owns, before, None)
            return None
        if self._fault_run.get(stage):
            self._fault_run[stage] = 0
        return out

    def _snapshot(self, owns: str | None):
        if owns == "ekf" and self.ekf is not None:
            e = self.ekf
            return e, e.x.copy(), e.P.copy(), e.t_s
        if owns == "att" and self.att is not None:
            a = self.att
            return a, a.q_ib.copy(), a.bias_radps.copy(), a.P.copy(), a.t_s
        return None

    def _finite(self, owns: str) -> bool:
        # 1ᵀP1 and v·v are NaN or inf as soon as one element is (NaN·0 is NaN): one
        # product per array instead of a reduction each
        if owns == "ekf":
            e = self.ekf
            return e is None or math.isfinite(_ONES6 @ (e.P @ _ONES6) + e.x @ e.x)
        if owns == "att":
            a = self.att
            return a is None or math.isfinite(_ONES6 @ (a.P @ _ONES6) + a.q_ib @ a.q_ib + a.bias_radps @ a.bias_radps)
        w, d = self.wheel_torque_cmd, self.dipole_cmd
        return math.isfinite(w @ w + d @ d + self.thrust_cmd_N)

    def _restore(self, owns: str | None, before) -> None:
        if owns == "ekf":
            if before is not None:
                e = before[0]
                e.x, e.P, e.t_s = before[1], before[2], before[3]
            self.ekf = before[0] if before is not None else None
        elif owns == "att":
            if before is not None:
                a = before[0]
                a.q_ib, a.bias_radps, a.P, a.t_s = before[1], before[2], before[3], before[4]
            self.att = before[0] if before is not None else None
        elif owns == "outputs":
            self._zero_outputs()

    def _zero_outputs(self) -> None:
        self.wheel_torque_cmd = np.zeros(self.n_wheels)
        self.dipole_cmd = np.zeros(3)
        self.thrust_cmd_N = 0.0
        self.thrust_on = False
        self._thrust_eci_N = np.zeros(3)

    def _fault(self, stage: str, owns: str | None, before, err: Exception | None) -> None:
        """Book one failed stage: restore, count, log, and escalate a lasting failure."""
        t_s = self.t_s
        self._restore(owns, before)
        self.last_fault_t = t_s
        if err is None:
            kind = "nonfinite_state"
            self.counters["nonfinite_state"] += 1
            self.counters["estimator_faults"] += 1
        elif isinstance(err, (ArithmeticError, ValueError)):   # LinAlgError is a ValueError
            kind = type(err).__name__
            self.counters["estimator_faults"] += 1
        else:
            # not a property of the input: a defect of the flight code, kept visible
            kind = type(err).__name__
            self.counters["software_errors"] += 1
            self.last_error = "".join(traceback.format_exception(err))
        self.faults[(stage, kind)] += 1
        n = self.faults[(stage, kind)]
        if n == 10 ** (len(str(n)) - 1):
            where = ""
            if err is not None and err.__traceback__ is not None:
                last = traceback.extract_tb(err.__traceback__)[-1]
                where = f" at {last.name}:{last.lineno}"
            self.events.append((t_s, f"{stage} failed x{n}: {kind}{where}"))
        run = self._fault_run[stage] = self._fault_run.get(stage, 0) + 1
        if owns == "outputs" or (owns in ("ekf", "att") and run >= FAULTS_TO_RESET):
            if owns in ("ekf", "att"):
                setattr(self, owns, None)   # started again from the sensors
                self._fault_run[stage] = 0
                self.events.append((t_s, f"{stage}: estimator restarted after {run} failed cycles"))
            if MODES[self.mode] != "safe":
                self._abort_burn(t_s, f"{stage} failed")
                self._enter("safe", t_s, f"{stage} failed")

    def health(self, missed_ticks: int = 0) -> tuple[str, dict[str, int]]:
        """FSW_HEALTH raw signals: mode, degraded flag, stale sensors, missed ticks."""
        return ("FSW_HEALTH", {"mode": self.mode, "degraded": int(self.degraded),
                               "stale_sensor_mask": self.stale_mask & 0xFFFF,
                               "missed_ticks": min(int(missed_ticks), (1 << 24) - 1)})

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
        if self.cfg.adcs != "external":
            self._references(0.0)
        onboard_frames.ecef_to_eci(r, v, onboard_refs.ecef_to_eci_matrix(self._slow_terms(0.0), self.epoch_jd_utc))
        gps_fix_eci(np.array([*r, *v, 1.4e9]), self._slow_terms(0.0).c_gcrf_tod, 0.0, 0.05)
        for tgt in (control.target_velocity(r, v, self.cfg.thruster_axis_body, 1.0, _secondary(self.cfg.thruster_axis_body)),
                    control.target_sun(np.array([1.0, 0, 0]), self.cfg.sun_axis_body, res.q_ib)):
            control.wheel_control(self.ctrl_spec, res.q_ib, np.zeros(3), np.zeros(self.n_wheels), tgt)
        control.bdot_dipole(np.array([1e-5, 0, 0]), np.array([1.1e-5, 0, 0]), 0.1, 1.0, 0.2)
        control.momentum_dump_dipole(np.array([1e-5, 2e-5, 0]), np.array([1e-3, 0, 0]), 1e-3, 0.2)
        self._set_energy_target(specific_energy(r, v, self.force))
        energy_thrust(self.energy_spec, r, v)
        # a short burn of each kind through the estimators
        for direction in ("normal", "along"):
            b = BurnConfig(duration_s=0.2, thrust_N=1e-4, start_s=0.0, direction=direction)
            run = mnv.BurnRun(b, "warm-up", 0.0, 2)
            mnv.start_coast(run, self.ekf, 0.0, self.cfg.mass_kg)
            run.ticks_fired, run.t_off_s = 2, 0.2
            for k in (1, 2):
                mnv.step_coast(run, self.ekf_spec, self.ekf, 0.1, 0.1 * k, self.cfg.mass_kg)
            mnv.orbit_estimates(run, self.ekf, 0.3, self.force, None)
            run.accel_body.append(np.array([0.0, 0.0, 1e-5]))
            mnv.accel_estimate(run, self.thrust_axis, self.cfg.mass_kg, np.zeros(3), 1e-5, 1e-5, None)
            run.h_axis_on = 0.0
            mnv.spinup_estimate(run, 1e-6, 0.2, 0.01, 0.05, 1e-4, None)
        mnv.drag_body(self.force, self.ekf.x, np.eye(3), self.cfg.mass_kg)
        mnv.burn_start_s(BurnConfig(duration_s=5.0, thrust_N=0.1, true_latitude_deg=90.0), 0.0, r, v, 100.0)
        self._commands(0)

    @property
    def telemetry(self) -> dict:
        """The last cycle's telemetry row: flat columns of plain Python values, built on
        the first access after each cycle from the state the cycle left (nothing changes
        that state between cycles), so a log that keeps one cycle in N builds one in N.
        Empty before the first cycle."""
        cycles = self.counters["cycles"]
        if self._telemetry_cycle != cycles:
            self._telemetry = self._record(self.t_s) if cycles else {}
            self._telemetry_cycle = cycles
        return self._telemetry

    def _record(self, t_s: float) -> dict:
        nan = math.nan
        tm = {"t_s": t_s, "mode": self.mode, "mode_name": MODES[self.mode], "degraded": self.degraded,
              "quest_loss": self.quest_loss, "energy_error_m2ps2": self.energy_error,
              "thrust_cmd_N": self.thrust_cmd_N if self.thrust_on else 0.0,
              "att_error_target_deg": math.degrees(self.att_error_rad)}
        _put(tm, "q_quest", self.q_quest)
        att = self.att
        _put(tm, "q_est", att.q_ib if att is not None else None)
        _put(tm, "att_sigma_rad", np.sqrt(np.diag(att.P)[:3]) if att is not None else None)
        _put(tm, "gyro_bias_radps", att.bias_radps if att is not None else None)
        ekf = self.ekf
        if ekf is not None:
            _put(tm, "r_est_eci_m", ekf.x[:3])
            _put(tm, "v_est_eci_mps", ekf.x[3:])
            sd = np.sqrt(np.diag(ekf.P))
            _put(tm, "pos_sigma_m", sd[:3])
            _put(tm, "vel_sigma_mps", sd[3:])
        else:
            for k in ("r_est_eci_m", "v_est_eci_mps", "pos_sigma_m", "vel_sigma_mps"):
                _put(tm, k, None)
        _put(tm, "q_target", self.q_target)
        # manoeuvres: the burn in progress (or the last one) and its thrust estimates
        run = self.burn if self.burn is not None else self.last_burn
        tm["burn_active"] = self.burn is not None
        tm["burn_ticks_fired"] = run.ticks_fired if run is not None else 0
        tm["thrust_axis_error_deg"] = math.degrees(self.thrust_axis_error_rad)
        for k, (k_n, k_sigma, k_error) in _ESTIMATE_KEYS.items():
            est = run.estimates.get(k) if run is not None else None
            if est is None:
                tm[k_n] = tm[k_sigma] = tm[k_error] = nan
            else:
                tm[k_n] = est.thrust_N
                tm[k_sigma] = est.sigma_N
                tm[k_error] = est.error_N if est.error_N is not None else nan
        tm["propellant_used_kg"] = self.propellant_used_kg
        tm["mass_est_kg"] = self.mass_kg()
        tm["stale_sensor_mask"] = self.stale_mask
        tm["frames_rejected"] = self.counters["frames_rejected"]
        tm["fsw_faults"] = self.counters["estimator_faults"] + self.counters["software_errors"]
        tm["gps_nis"] = self.last_gps_update.nis if self.last_gps_update is not None else nan
        _put(tm, "mtq_dipole_cmd_Am2", self.dipole_cmd)
        for k, x in enumerate(self.wheel_torque_cmd.tolist()):
            tm[f"wheel_torque_cmd_Nm_{k}"] = float(x)
        return tm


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


def _secondary(axis) -> tuple:
    a = np.asarray(axis, float)
    return (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)


# telemetry column names: vector name -> its component columns
_COLUMNS = {name: tuple(f"{name}_{a}" for a in axes) for name, axes in (
    ("q_quest", "wxyz"), ("q_est", "wxyz"), ("q_target", "wxyz"), ("att_sigma_rad", "xyz"),
    ("gyro_bias_radps", "xyz"), ("r_est_eci_m", "xyz"), ("v_est_eci_mps", "xyz"), ("pos_sigma_m", "xyz"),
    ("vel_sigma_mps", "xyz"), ("mtq_dipole_cmd_Am2", "xyz"))}
_ESTIMATE_KEYS = {k: (f"thrust_est_{k}_N", f"thrust_est_{k}_sigma_N", f"thrust_est_{k}_error_N")
                  for k in mnv.ESTIMATORS}


def _put(tm: dict, name: str, v) -> None:
    """The components of vector `name` as float columns (NaN when there is none)."""
    keys = _COLUMNS[name]
    if v is None:
        for k in keys:
            tm[k] = math.nan
    else:
        for k, x in zip(keys, v.tolist()):
            tm[k] = float(x)


_SYNC = DecodedFrame("SYNC", {}, 0x010, 0.0)
_ONES6 = np.ones(6)
