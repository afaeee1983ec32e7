"""GPS receiver emulator (CAN messages GPS_TIME, GPS_POS_XY, GPS_POS_Z_VX, GPS_VEL_YZ).

Reports the ECEF (ITRF) position and velocity of the measured instant with per-axis
white noise, an optional first-order Gauss-Markov correlated error per axis (the slowly
wandering error of a navigation solution) and constant biases; the GPS week and time of
week come from the plant's time scale (`plant.environment.time.gps_week_tow`, leap
seconds applied). Fix status: 3D once the time to first fix has elapsed and outside
outage windows, otherwise no fix, invalid and zero position/velocity. One sample is four
frames, GPS_TIME first. Error channels (for a bias_step fault): x, y, z in m, then
vx, vy, vz in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import erfa
import numpy as np
from numba import njit

from plant.constants import JD_GPS_EPOCH, TAI_MINUS_GPS_S
from plant.truth import TruthSample

from .base import Availability, Frame, Sensor, SensorTiming, check_params, common_from_params
from .errors import ChannelErrorSpec, CountField, make_error_spec, make_error_state, measure

POS_FIELD = CountField(lsb=0.01, bits=32, signed=True)    # GPS x, y, z: i32, factor 0.01 m
VEL_FIELD = CountField(lsb=0.001, bits=32, signed=True)   # GPS vx, vy, vz: i32, factor 0.001 m/s

FIX_NONE, FIX_2D, FIX_3D = 0, 1, 2
MS_PER_WEEK = 604_800_000
# the count fields as compiled constants (both i32: one range)
_POS_LSB_M, _VEL_LSB_MPS = POS_FIELD.lsb, VEL_FIELD.lsb
_COUNT_LO, _COUNT_HI = float(POS_FIELD.lo), float(POS_FIELD.hi)
assert (VEL_FIELD.lo, VEL_FIELD.hi) == (POS_FIELD.lo, POS_FIELD.hi)


@njit(cache=True)
def gps_week_tow_ms(jd_utc, tai_minus_utc_s):
    """GPS week and time of week [ms, rounded half to even] of a UTC instant, with the
    day's TAI − UTC (GPS = TAI − 19 s, IS-GPS-200). Compiled: the receiver emulator
    and the compiled long-mission loop share it bit for bit."""
    s_gps = (jd_utc - JD_GPS_EPOCH) * 86400.0 + (tai_minus_utc_s - TAI_MINUS_GPS_S)
    week = math.floor(s_gps / 604800.0)
    tow_ms = np.rint((s_gps - week * 604800.0) * 1000.0)
    if tow_ms >= MS_PER_WEEK:  # rounding up into the next week
        week += 1
        tow_ms -= MS_PER_WEEK
    return int(week), int(tow_ms)


@njit(cache=True)
def gps_sample_kernel(jd_utc, tai_minus_utc_s, t_us, ttff_us, available, pv_measured, counts):
    """One GPS sample, measured value to counts: returns (week mod 2^16, time of week
    [ms], fix) and fills `counts` (6: x, y, z in 0.01 m, vx, vy, vz in 0.001 m/s;
    rounded half to even, clamped to i32; zero without a fix). `pv_measured`: the
    ECEF position and velocity with the receiver's errors (sensors.errors.measure).
    The one implementation: `GpsReceiver` and the compiled long-mission loop call it."""
    week, tow_ms = gps_week_tow_ms(jd_utc, tai_minus_utc_s)
    fix = FIX_3D if available and t_us >= ttff_us else FIX_NONE
    for i in range(6):
        if fix == FIX_NONE:
            counts[i] = 0.0
            continue
        c = np.rint(pv_measured[i] / (_POS_LSB_M if i < 3 else _VEL_LSB_MPS))
        counts[i] = _COUNT_LO if c < _COUNT_LO else (_COUNT_HI if c > _COUNT_HI else c)
    return week & 0xFFFF, tow_ms, fix


def utc_day_key(jd_utc: float) -> int:
    """The UTC day holding a Julian date (days start at JD x.5)."""
    return math.floor(jd_utc - 0.5)


def tai_minus_utc_s(jd_utc: float) -> float:
    """TAI − UTC [s] on the UTC day of ``jd_utc`` (ERFA's leap-second table)."""
    y, m, d, _ = erfa.jd2cal(utc_day_key(jd_utc) + 0.5, 0.0)
    return float(erfa.dat(int(y), int(m), int(d), 0.0))

_PARAMS = ("pos_noise_m", "vel_noise_mps", "pos_bias_m", "vel_bias_mps", "pos_gm_sigma_m", "pos_gm_tau_s",
           "vel_gm_sigma_mps", "vel_gm_tau_s", "ttff_s")


@dataclass(frozen=True)
class GpsSpec:
    name: str
    timing: SensorTiming
    availability: Availability
    errors: ChannelErrorSpec   # 6 channels: ECEF x, y, z (m), vx, vy, vz (m/s)
    ttff_us: int               # sim time of the first fix (time to first fix after start)


class GpsReceiver(Sensor):
    device_class = "gps"

    def __init__(self, spec: GpsSpec, run_seed: int):
        super().__init__(spec, run_seed)
        self.err = make_error_state(spec.errors, self.rng("noise"), self.rng("init"))
        self.dat_day, self.dat_s = None, 0.0   # TAI − UTC of the UTC day last asked for

    def tai_minus_utc_s(self, jd_utc: float) -> float:
        """TAI − UTC [s] on the day of ``jd_utc``, looked up once per UTC day."""
        day = utc_day_key(jd_utc)
        if day != self.dat_day:
            self.dat_day, self.dat_s = day, tai_minus_utc_s(jd_utc)
        return self.dat_s

    @classmethod
    def from_params(cls, name: str, params: dict, tick_us: int, run_seed: int) -> GpsReceiver:
        check_params(cls.device_class, params, _PARAMS)
        timing, availability = common_from_params(params, tick_us)

        def pair(key_pos, key_vel, default):
            pos = np.broadcast_to(np.asarray(params.get(key_pos, default), dtype=float), (3,))
            vel = np.broadcast_to(np.asarray(params.get(key_vel, default), dtype=float), (3,))
            return np.concatenate([pos, vel])

        errors = make_error_spec(
            6, timing.dt_s,
            bias=pair("pos_bias_m", "vel_bias_mps", 0.0),
            noise_sigma=pair("pos_noise_m", "vel_noise_mps", 0.0),
            gm_sigma=pair("pos_gm_sigma_m", "vel_gm_sigma_mps", 0.0),
            gm_tau_s=pair("pos_gm_tau_s", "vel_gm_tau_s", np.inf))
        spec = GpsSpec(name, timing, availability, errors, int(round(float(params.get("ttff_s", 0.0)) * 1e6)))
        return cls(spec, run_seed)

    def _error_states(self) -> dict:
        return {"pv": self.err}

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        pv = measure(self.spec.errors, self.err, np.concatenate([truth.r_ecef_m, truth.v_ecef_mps]))
        counts = np.empty(6)
        week, tow_ms, fix = gps_sample_kernel(truth.jd_utc, self.tai_minus_utc_s(truth.jd_utc), truth.t_us,
                                              self.spec.ttff_us, available, pv, counts)
        x, y, z, vx, vy, vz = (int(c) for c in counts)
        valid = int(fix != FIX_NONE)
        return [
            ("GPS_TIME", {"week": week, "tow_ms": tow_ms,
                          "valid": valid, "fix": fix, **trailer}),
            ("GPS_POS_XY", {"x": x, "y": y}),
            ("GPS_POS_Z_VX", {"z": z, "vx": vx}),
            ("GPS_VEL_YZ", {"vy": vy, "vz": vz}),
        ]
