"""The drivers stage: decoded frames in, timed and checked samples out, and the bench clock.

Each sensor message's raw counts become physical values through the DBC conversion
(`CanCodec`'s factor and offset, bit for bit), in the body frame, stamped with their
measurement time (the epoch_mod a device sends undoes its latency). Every decoded
sample is checked against a physical band before it is stored (a GPS fix inside the
LEO band and on the clock, a field no stronger than the Earth's, a Sun direction above
the sensor's horizon, a wheel within its rating, a bench configuration that agrees
with the one in force); a refused frame is counted by message and reason in
`rejected`, the stale sample is kept, and the device shows stale for
sensor_timeout_s. The stage owns the freshness store (`samples`, `last_valid_t`),
the refusal book, the group assemblers, and the bench clock (tick period and run
epoch from BENCH_CONFIG / BENCH_EPOCH).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

from firmware_sim import mathutil as mu
from firmware_sim.onboard import time as onboard_time
from firmware_sim.orbit.models import MU_EARTH_M3PS2, OMEGA_EARTH_RADPS
from protocols.can_codec import CSS_GROUP, GPS_GROUP, IMU_GROUP, CanCodec, DecodedFrame, GroupAssembler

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
# the signals of each sensor message the drivers read, in the order they use them
SIGNALS_USED = {
    "MAG": ("bx", "by", "bz"), "FSS": ("alpha", "beta"),
    "TACH_0": ("w_0", "w_1", "w_2"), "TACH_1": ("w_3", "w_4", "w_5"),
    "GPS_POS_XY": ("x", "y"), "GPS_POS_Z_VX": ("z", "vx"), "GPS_VEL_YZ": ("vy", "vz"),
    "GYRO": ("wx", "wy", "wz"), "ACCEL": ("ax", "ay", "az"),
    "CSS_A": ("css_0", "css_1", "css_2", "css_3"), "CSS_B": ("css_4", "css_5"),
}
_SYNC = DecodedFrame("SYNC", {}, 0x010, 0.0)


def sample_time_s(t_us: int, now8: int, epoch_mod: int, tick_us: int) -> float:
    """The measurement time [s since the run epoch] of a sample that carries the tick
    it belongs to (`epoch_mod`, the tick mod 256) and arrived at tick `now8` (mod 256)
    at `t_us`: its latency undone. The compiled long-mission loop calls
    `sample_time_s_kernel`, this same function compiled."""
    age_ticks = (now8 - epoch_mod) % 256
    return (t_us - age_ticks * tick_us) * 1e-6


sample_time_s_kernel = njit(cache=True)(sample_time_s)


@dataclass
class Sample:
    """A driver's latest sample: its measurement time (s since the run epoch) and values."""

    t_s: float
    value: np.ndarray
    valid: bool


class Drivers:
    """The bus drivers of one flight computer: `ingest` every tick, `fresh` to read."""

    def __init__(self, codec: CanCodec, ledger, guard):
        self.codec = codec
        self.ledger = ledger
        self.guard = guard
        self.assemblers = {g.name: GroupAssembler(g) for g in (GPS_GROUP, IMU_GROUP, CSS_GROUP)}
        # message name -> the assemblers that take it (SYNC closes every group)
        self._route: dict[str, tuple[GroupAssembler, ...]] = {"SYNC": tuple(self.assemblers.values())}
        for asm in self.assemblers.values():
            for name in (asm.spec.opener, *asm.spec.members):
                self._route[name] = self._route.get(name, ()) + (asm,)
        self._drivers = {"MAG": self._mag, "FSS": self._fss, "TACH_0": self._tach, "TACH_1": self._tach}
        # (signal, factor, offset) of the signals used, from the DBC through the codec
        self._conv = {}
        for name, keys in SIGNALS_USED.items():
            spec = {sig.name: sig for sig in codec.messages[name].signals}
            self._conv[name] = tuple((k, spec[k].factor, spec[k].offset) for k in keys)
        self.tick_us = 100_000
        self.epoch_jd_utc = None         # from BENCH_CONFIG / BENCH_EPOCH, else from GPS time
        self.css_sum = math.nan          # the coarse cells' summed light, full-Sun units
        self._epoch_parts = [None, None]
        # the BENCH_CONFIG / BENCH_EPOCH values in force (the first ones accepted)
        self._bench_config: tuple | None = None
        self._bench_epoch: tuple | None = None
        self.samples: dict[str, Sample] = {}
        self.last_valid_t: dict[str, float] = {}
        # refused input, "MESSAGE:reason" -> frames; and when each device last sent one
        self.rejected: Counter = Counter()
        self.last_rejected_t: dict[str, float] = {}
        self.model = None   # the model block in force, set by the cycle before each ingest
        # sensors the FDIR stage isolated (its dict, shared): `fresh` does not offer them
        self.isolated: dict = {}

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
                return self.reject("bench", name, "tick_period_out_of_range")
            if not EPOCH_MJD_MIN <= value[1] <= EPOCH_MJD_MAX:
                return self.reject("bench", name, "epoch_outside_onboard_time_table")
            if self._bench_config is not None:
                if value != self._bench_config:
                    self.reject("bench", name, "disagrees_with_config_in_force")
                return
            self._bench_config = value
            self.tick_us = value[0]
            self._epoch_parts[0] = value[1]
        else:
            value = (int(raw["epoch_tod_us"]), int(raw["run_id"]))
            if not 0 <= value[0] < TOD_US_MAX:
                return self.reject("bench", name, "time_of_day_beyond_day")
            if self._bench_epoch is not None:
                if value != self._bench_epoch:
                    self.reject("bench", name, "disagrees_with_epoch_in_force")
                return
            self._bench_epoch = value
            self._epoch_parts[1] = value[0]
        if None not in self._epoch_parts:
            self.epoch_jd_utc = 2400000.5 + self._epoch_parts[0] + self._epoch_parts[1] / 86400e6

    # ------------------------------------------------------------------ frames in

    def _epoch_of(self, t_us: int, tick_mod8_now: int, epoch_mod: int) -> float:
        return sample_time_s(t_us, tick_mod8_now, int(epoch_mod), self.tick_us)

    def ingest(self, t_us: int, tick_mod: int, frames: Sequence[DecodedFrame]) -> None:
        """One tick's frames into the store; a frame that raises is a counted fault."""
        now8 = tick_mod % 256
        counters = self.ledger.counters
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
            except Exception as err:  # noqa: BLE001 - one frame never ends the cycle; counted by the guard
                self.guard.fault("drivers", None, None, None, err)

    def close_groups(self) -> None:
        """The tick is over: an unfinished group is incomplete."""
        for asm in self.assemblers.values():
            asm.push(_SYNC)

    def physical(self, name: str, raw) -> list[float]:
        """The physical values of the signals of `name` the drivers use, in the order of
        SIGNALS_USED: raw · factor + offset, the DBC conversion of
        CanCodec.to_physical, bit for bit, without building a dict per message."""
        return [float(raw[key]) * factor + offset for key, factor, offset in self._conv[name]]

    def reject(self, key: str, name: str, reason: str) -> None:
        """Refuse one decoded frame (or group): counted by message and reason, the
        device's stale sample kept, the device shown stale for sensor_timeout_s. The
        first refusal of each kind, and every tenfold after, goes to the events."""
        book = self.ledger
        book.counters["frames_rejected"] += 1
        tag = f"{name}:{reason}"
        self.rejected[tag] += 1
        self.last_rejected_t[key] = book.t_s
        n = self.rejected[tag]
        if book.tenfold(n):
            book.event(book.t_s, f"input refused x{n}: {tag}")

    def _mag(self, name: str, raw, t_us: int, now8: int) -> None:
        b = np.array(self.physical(name, raw))
        ok = raw["valid"] == 1 and raw["saturated"] == 0 and raw["fault"] == 0
        if ok and not B_FIELD_MIN_NT <= mu.norm3(b) <= B_FIELD_MAX_NT:
            return self.reject("mag", name, "field_magnitude_not_geomagnetic")
        self._store("mag", self._epoch_of(t_us, now8, raw["epoch_mod"]), self.model.c_body_mag @ b * 1e-9, ok)

    def _fss(self, name: str, raw, t_us: int, now8: int) -> None:
        alpha, beta = self.physical(name, raw)
        ok = raw["valid"] == 1 and raw["in_fov"] == 1 and raw["eclipse"] == 0 and raw["fault"] == 0
        if ok and not (abs(alpha) < FSS_ANGLE_MAX_DEG and abs(beta) < FSS_ANGLE_MAX_DEG):
            return self.reject("fss", name, "sun_angle_beyond_sensor_horizon")
        s = np.array([math.tan(math.radians(alpha)), math.tan(math.radians(beta)), 1.0])
        self._store("fss", self._epoch_of(t_us, now8, raw["epoch_mod"]), self.model.c_body_fss @ (s / mu.norm3(s)),
                    ok)

    def _tach(self, name: str, raw, t_us: int, now8: int) -> None:
        n_wheels = self.model.n_wheels
        base = 0 if name == "TACH_0" else 3
        speeds = self.physical(name, raw)
        w_max = TACH_RATING_MARGIN * self.model.cfg.wheel_max_speed_radps
        if raw["valid"] == 1 and not all(abs(x) <= w_max for x in speeds[:max(0, n_wheels - base)]):
            return self.reject("tach", name, "wheel_speed_beyond_rating")
        prev = self.samples.get("tach")
        w = prev.value.copy() if prev is not None else np.zeros(n_wheels)
        for k, value in enumerate(speeds):
            if base + k < n_wheels:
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
        phys = self.physical
        model = self.model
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
                return self.reject("gps", "GPS_TIME", why)
            self._store("gps", t_sample_s, rv, ok)
            if ok:
                self.ledger.counters["gps_fixes"] += 1
        elif group == "IMU":
            g = fr["GYRO"].signals
            ok = g["valid"] == 1 and g["saturated"] == 0 and g["fault"] == 0
            te = self._epoch_of(t_us, now8, g["epoch_mod"])
            self._store("gyro", te, model.c_body_gyro @ np.array(phys("GYRO", g)), ok)
            self._store("accel", te, model.c_body_gyro @ np.array(phys("ACCEL", fr["ACCEL"].signals)), ok)
        elif group == "CSS":
            a = fr["CSS_A"].signals
            b = fr["CSS_B"].signals
            counts = np.array([*phys("CSS_A", a), *phys("CSS_B", b)])
            ok = a["valid"] == 1 and a["eclipse"] == 0 and a["fault"] == 0 and b["fault"] == 0
            s = (counts[:, None] * model.css_normals).sum(axis=0) / model.cfg.css_full_scale_counts
            self.css_sum = float(counts.sum()) / model.cfg.css_full_scale_counts   # FDIR's illumination check
            n = mu.norm3(s)
            ok = ok and n > 0.3
            self._store("css", self._epoch_of(t_us, now8, a["epoch_mod"]), s / n if n > 0 else s, ok)

    def _store(self, key: str, t_s: float, value: np.ndarray, ok: bool) -> None:
        if not ok:
            self.ledger.counters["invalid"] += 1
        prev = self.samples.get(key)
        if prev is not None and t_s < prev.t_s:
            self.ledger.counters["stale"] += 1  # older than what we hold: out of order
            return
        self.samples[key] = Sample(t_s, value, ok)
        if ok:
            self.last_valid_t[key] = t_s

    # ------------------------------------------------------------------ samples out

    def fresh(self, key: str, t_s: float, max_age_s: float | None = None, *,
              isolated_too: bool = False) -> Sample | None:
        """The valid sample of `key` no older than max_age_s (sensor_timeout_s if None);
        None for a sensor FDIR isolated, unless `isolated_too` (to gate it, not use it)."""
        if key in self.isolated and not isolated_too:
            return None
        s = self.samples.get(key)
        if s is None or not s.valid:
            return None
        if t_s - s.t_s > (self.model.cfg.sensor_timeout_s if max_age_s is None else max_age_s):
            return None
        return s

    def consume(self, key: str, s: Sample) -> None:
        """Mark sample `s` of `key` used: a later `fresh` does not offer it again."""
        self.samples[key] = Sample(s.t_s, s.value, False)

    def silent(self, key: str, t_s: float) -> bool:
        """No valid sample for sensor_timeout_s (from the start, for one never heard)."""
        return t_s - self.last_valid_t.get(key, 0.0) > self.model.cfg.sensor_timeout_s

    def refused_lately(self, t_s: float, timeout_s: float) -> bool:
        """Some device's input was refused within timeout_s."""
        return any(t_s - t < timeout_s for t in self.last_rejected_t.values())
