"""Time scales of the truth plant: the scenario epoch, sim time, UTC, TAI, TT, GPS.

This module owns the plant's clock arithmetic. A run has one scenario epoch in UTC;
sim time is an integer number of microseconds of elapsed SI time since that epoch
(``t_us``), so a tick count never accumulates floating-point error. From those two
it gives the Julian date in UTC (for the frames, the Sun and logs), TT (for the
IAU 2006/2000A precession-nutation and the Sun), the decimal year as NOAA defines it
for the World Magnetic Model, and GPS week / time of week for the GPS receiver
emulator. Leap seconds come from the ERFA/SOFA table (``erfa.dat`` through
``erfa.utctai``/``erfa.taiutc``), so elapsed time across a leap second is right.
UT1 is taken equal to UTC (|UT1 - UTC| < 0.9 s by definition; no Earth-orientation
data are shipped): the resulting error in the Earth rotation angle is at most
0.9 s * 7.29e-5 rad/s = 66 urad, i.e. up to 0.46 km in the Earth-fixed position at
LEO radius (7000 km) and 2.8 km at GEO radius.

Julian dates are either a single float (about 20-40 us resolution near the present,
enough for everything but timing pulses) or a two-part pair ``(jd1, jd2)`` with
``jd1`` at a midnight (``*.5``) and ``jd2`` the fraction, as SOFA recommends, where
microseconds matter (GPS time of week).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import erfa
import numpy as np

from plant.constants import (
    JD_GPS_EPOCH,
    SECONDS_PER_DAY,
    SECONDS_PER_WEEK,
    TAI_MINUS_GPS_S,
)

_US_PER_DAY = SECONDS_PER_DAY * 1e6


def split_jd(jd: float) -> tuple[float, float]:
    """Split a single-float Julian date into (jd1 at the preceding midnight, fraction).

    The split is exact (no rounding), and puts ``jd1`` on a UTC/TT midnight so that
    the day-based SOFA routines (utctai, dat) see the right calendar day.
    """
    jd1 = np.floor(jd - 0.5) + 0.5
    return float(jd1), float(jd - jd1)


def jd_from_calendar_utc(year: int, month: int, day: int,
                         hour: int = 0, minute: int = 0, second: float = 0.0) -> tuple[float, float]:
    """Two-part Julian date (UTC) of a civil UTC date and time.

    Uses ``erfa.dtf2d('UTC', ...)``, which accepts second = 60.x on a leap-second day.
    Returns ``(jd1, jd2)``; ``jd1 + jd2`` is the single-float JD.
    Reference: SOFA ``iauDtf2d``; check value JD(2019-04-30 12:00 UTC) = 2458604.0
    (seed thesis 001, Eq. 2.7 worked example).
    """
    jd1, jd2 = erfa.dtf2d("UTC", year, month, day, hour, minute, second)
    return split_jd_parts(float(jd1), float(jd2))


def split_jd_parts(jd1: float, jd2: float) -> tuple[float, float]:
    """Renormalise a two-part JD so that jd1 is a midnight (x.5) and 0 <= jd2 < 1."""
    whole = np.floor(jd1 - 0.5) + 0.5
    frac = (jd1 - whole) + jd2
    shift = np.floor(frac)
    return float(whole + shift), float(frac - shift)


_ISO_RE = re.compile(
    r"^\s*(\d{4})-(\d{2})-(\d{2})(?:[T ](\d{2}):(\d{2})(?::(\d{2}(?:\.\d*)?))?)?\s*(?:Z|UTC|\+00:00)?\s*$")


def jd_from_iso_utc(text: str) -> tuple[float, float]:
    """Two-part JD (UTC) from an ISO-8601 UTC string, e.g. '2026-03-20T12:00:00Z'.

    Seconds may be 60.x on a leap-second day (Python's datetime cannot represent
    that, hence the own parser). Only UTC ('Z', 'UTC', '+00:00' or nothing) is accepted.
    """
    m = _ISO_RE.match(text)
    if m is None:
        raise ValueError(f"not an ISO-8601 UTC date-time: {text!r}")
    y, mo, d = int(m.group(1)), int(m.group(2)), int(m.group(3))
    hh = int(m.group(4) or 0)
    mi = int(m.group(5) or 0)
    ss = float(m.group(6) or 0.0)
    return jd_from_calendar_utc(y, mo, d, hh, mi, ss)


# --- scale conversions (two-part in, two-part out; arrays accepted) --------------------

def utc_to_tai(jd1_utc, jd2_utc):
    """(jd1, jd2) UTC -> (jd1, jd2) TAI, leap seconds from erfa.dat (SOFA iauUtctai)."""
    return erfa.utctai(jd1_utc, jd2_utc)


def tai_to_utc(jd1_tai, jd2_tai):
    """(jd1, jd2) TAI -> (jd1, jd2) UTC (SOFA iauTaiutc)."""
    return erfa.taiutc(jd1_tai, jd2_tai)


def utc_to_tt(jd1_utc, jd2_utc):
    """(jd1, jd2) UTC -> (jd1, jd2) TT: TT = TAI + 32.184 s (SOFA iauUtctai, iauTaitt)."""
    tai1, tai2 = erfa.utctai(jd1_utc, jd2_utc)
    return erfa.taitt(tai1, tai2)


def tt_to_utc(jd1_tt, jd2_tt):
    """(jd1, jd2) TT -> (jd1, jd2) UTC (SOFA iauTttai, iauTaiutc)."""
    tai1, tai2 = erfa.tttai(jd1_tt, jd2_tt)
    return erfa.taiutc(tai1, tai2)


def jd_tt_from_utc(jd_utc: float) -> float:
    """Single-float JD(TT) of a single-float JD(UTC)."""
    tt1, tt2 = utc_to_tt(*split_jd(jd_utc))
    return float(tt1 + tt2)


def jd_utc_from_tt(jd_tt: float) -> float:
    """Single-float JD(UTC) of a single-float JD(TT)."""
    u1, u2 = tt_to_utc(*split_jd(jd_tt))
    return float(u1 + u2)


def ut1_from_utc(jd_utc):
    """JD(UT1) from JD(UTC): the plant assumes UT1 = UTC (module docstring)."""
    return jd_utc


# --- sim time ---------------------------------------------------------------------------

def jd_utc_parts_at(epoch_jd_utc: float | tuple[float, float], t_us: int) -> tuple[float, float]:
    """Two-part JD (UTC) ``t_us`` microseconds of elapsed SI time after the epoch.

    ``epoch_jd_utc`` is a single float or a (jd1, jd2) pair. The elapsed time is added
    in TAI (a uniform scale) and converted back, so a leap second inside the run is
    counted: 1 s of sim time across 23:59:60 lands on 23:59:60, not on 00:00:00.
    """
    if isinstance(epoch_jd_utc, tuple):
        e1, e2 = split_jd_parts(*epoch_jd_utc)
    else:
        e1, e2 = split_jd(epoch_jd_utc)
    tai1, tai2 = erfa.utctai(e1, e2)
    u1, u2 = erfa.taiutc(tai1, tai2 + int(t_us) / _US_PER_DAY)
    return float(u1), float(u2)


def jd_utc_at(epoch_jd_utc: float | tuple[float, float], t_us: int) -> float:
    """Single-float JD (UTC) ``t_us`` microseconds of elapsed SI time after the epoch.

    Same as ``jd_utc_parts_at`` summed; resolution about 20-40 us near the present.
    """
    u1, u2 = jd_utc_parts_at(epoch_jd_utc, t_us)
    return u1 + u2


@dataclass(frozen=True)
class Epoch:
    """The scenario epoch (frozen spec): a UTC instant, with its TAI form cached.

    ``jd1_utc + jd2_utc`` is the epoch's JD(UTC); ``jd1_tai + jd2_tai`` its JD(TAI).
    Build with ``Epoch.from_iso('2026-03-20T12:00:00Z')`` or
    ``Epoch.from_jd_utc(2461120.0)``. Methods take sim time ``t_us`` (int microseconds
    of elapsed SI time since the epoch) and give the instant in the other scales;
    ``Epoch.jd_utc(t_us)`` equals ``jd_utc_at(epoch_jd_utc, t_us)``.
    """

    jd1_utc: float
    jd2_utc: float
    jd1_tai: float
    jd2_tai: float

    @classmethod
    def from_jd_utc(cls, jd1_utc: float, jd2_utc: float = 0.0) -> "Epoch":
        u1, u2 = split_jd_parts(jd1_utc, jd2_utc)
        tai1, tai2 = erfa.utctai(u1, u2)
        return cls(u1, u2, float(tai1), float(tai2))

    @classmethod
    def from_iso(cls, text: str) -> "Epoch":
        return cls.from_jd_utc(*jd_from_iso_utc(text))

    @property
    def epoch_jd_utc(self) -> float:
        return self.jd1_utc + self.jd2_utc

    def jd_tai_parts(self, t_us: int) -> tuple[float, float]:
        return self.jd1_tai, self.jd2_tai + int(t_us) / _US_PER_DAY

    def jd_utc_parts(self, t_us: int) -> tuple[float, float]:
        u1, u2 = erfa.taiutc(*self.jd_tai_parts(t_us))
        return float(u1), float(u2)

    def jd_utc(self, t_us: int) -> float:
        u1, u2 = self.jd_utc_parts(t_us)
        return u1 + u2

    def jd_tt_parts(self, t_us: int) -> tuple[float, float]:
        tt1, tt2 = erfa.taitt(*self.jd_tai_parts(t_us))
        return float(tt1), float(tt2)

    def jd_tt(self, t_us: int) -> float:
        tt1, tt2 = self.jd_tt_parts(t_us)
        return tt1 + tt2

    def gps_week_tow(self, t_us: int) -> tuple[int, float]:
        return _gps_week_tow_from_tai(*self.jd_tai_parts(t_us))


# --- calendar-based quantities ------------------------------------------------------------

def decimal_year(jd_utc: float) -> float:
    """Decimal year of a UTC instant as NOAA's WMM software defines it.

    year + (day_of_year - 1 + fraction_of_day) / days_in_year, days_in_year = 365 or
    366 (Gregorian leap years). Check values: 2020-07-02 00:00 -> 2020.5 (WMM2020
    report / pygeomag's ``decimal_year_from_date``), 2025-01-01 -> 2025.0.
    """
    jd1, jd2 = split_jd(jd_utc)
    year, _, _, _ = erfa.jd2cal(jd1, jd2)
    year = int(year)
    j0a, j0b = erfa.cal2jd(year, 1, 1)
    j1a, j1b = erfa.cal2jd(year + 1, 1, 1)
    days_in_year = (j1a + j1b) - (j0a + j0b)
    return year + ((jd1 - (j0a + j0b)) + jd2) / days_in_year


def _gps_week_tow_from_tai(jd1_tai: float, jd2_tai: float) -> tuple[int, float]:
    # GPS = TAI - 19 s (IS-GPS-200); GPS time 0 is JD 2444244.5 in the GPS scale.
    s_gps = ((jd1_tai - JD_GPS_EPOCH) + jd2_tai) * SECONDS_PER_DAY - TAI_MINUS_GPS_S
    week = int(np.floor(s_gps / SECONDS_PER_WEEK))
    tow_s = s_gps - week * SECONDS_PER_WEEK
    if tow_s >= SECONDS_PER_WEEK:          # guard the rounding edge at the week boundary
        week, tow_s = week + 1, tow_s - SECONDS_PER_WEEK
    return week, float(tow_s)


def gps_week_tow(jd_utc: float, jd_utc2: float = 0.0) -> tuple[int, float]:
    """GPS week number and seconds of week of a UTC instant, leap seconds applied.

    GPS = TAI - 19 s, TAI from UTC through the ERFA leap-second table. The week is the
    full (not modulo-1024) count since 1980-01-06 00:00:00 UTC; the sensor emulator
    reduces it modulo 1024 or 8192 if its message format needs that. ``jd_utc`` may be
    a single float, or the two parts ``jd_utc, jd_utc2`` for microsecond resolution.
    Check value: 2017-01-01 00:00:00 UTC (TAI-UTC = 37 s) is week 1930, TOW 18 s
    (GPS-UTC = 18 s; IERS Bulletin C 52).
    """
    u1, u2 = split_jd_parts(jd_utc, jd_utc2)
    tai1, tai2 = erfa.utctai(u1, u2)
    return _gps_week_tow_from_tai(float(tai1), float(tai2))
