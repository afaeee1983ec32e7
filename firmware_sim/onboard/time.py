"""Onboard time: GPS time → UTC, TT and Julian dates, and calendar dates.

Owns the flight code's time scales.  GPS receivers report seconds since the GPS
epoch (1980-01-06 00:00:00 UTC, JD 2444244.5) without leap seconds; UTC =
GPS − (GPS−UTC), and TT = GPS + 19 s + 32.184 s (TAI − GPS = 19 s by definition).
The GPS−UTC table below is constant (IERS Bulletin C): 16 s from 2012-07-01,
17 s from 2015-07-01, 18 s from 2017-01-01, with no leap second after that as of
the table's writing; it is valid for mission epochs from 2012-07-01 until IERS
announces the next leap second (then add a row).  Julian dates are single
floats (resolution ≈ 40 µs near JD 2.46e6, i.e. 3 mm of Earth rotation).
"""
from __future__ import annotations

import numpy as np
from numba import njit

JD_GPS_EPOCH = 2444244.5
SECONDS_PER_DAY = 86400.0
TT_MINUS_GPS_S = 19.0 + 32.184
# (GPS seconds at which the offset starts, GPS − UTC [s]); IERS Bulletin C.
_LEAP_TABLE = (
    ((2456109.5 - JD_GPS_EPOCH) * SECONDS_PER_DAY + 16.0, 16.0),   # 2012-07-01
    ((2457204.5 - JD_GPS_EPOCH) * SECONDS_PER_DAY + 17.0, 17.0),   # 2015-07-01
    ((2457754.5 - JD_GPS_EPOCH) * SECONDS_PER_DAY + 18.0, 18.0),   # 2017-01-01
)
GPS_SECONDS_PER_WEEK = 604800.0


@njit(cache=True)
def gps_minus_utc_s(gps_s: float) -> float:
    """GPS − UTC [s] at GPS time ``gps_s`` (s since the GPS epoch)."""
    if gps_s < _LEAP_TABLE[0][0]:
        raise ValueError("epoch before 2012-07-01 is outside the onboard leap-second table")
    offset = _LEAP_TABLE[0][1]
    for start, off in _LEAP_TABLE:
        if gps_s >= start:
            offset = off
    return offset


def gps_seconds(week: int, tow_s: float) -> float:
    """GPS seconds since the GPS epoch from (full week number, time of week)."""
    return week * GPS_SECONDS_PER_WEEK + tow_s


@njit(cache=True)
def jd_utc_from_gps(gps_s: float) -> float:
    """Julian date (UTC) of GPS time ``gps_s``."""
    return JD_GPS_EPOCH + (gps_s - gps_minus_utc_s(gps_s)) / SECONDS_PER_DAY


def jd_tt_from_gps(gps_s: float) -> float:
    """Julian date (TT) of GPS time ``gps_s``."""
    return JD_GPS_EPOCH + (gps_s + TT_MINUS_GPS_S) / SECONDS_PER_DAY


def julian_date(year: int, month: int, day: int, hour: int = 0, minute: int = 0,
                second: float = 0.0) -> float:
    """Julian date of a Gregorian calendar date, 1900–2100 (Vallado 4th ed.,
    Alg. 14; seed thesis 001 Eq. 2.7)."""
    return (367.0 * year - np.floor(7.0 * (year + np.floor((month + 9) / 12.0)) / 4.0)
            + np.floor(275.0 * month / 9.0) + day + 1721013.5
            + (hour * 60.0 + minute + second / 60.0) / 1440.0)


def decimal_year(jd_utc: float) -> float:
    """Decimal year for the WMM secular variation: 2000.0 + (JD − J2000)/365.25
    (within a day of the calendar definition, < 0.3 nT of secular change)."""
    return 2000.0 + (jd_utc - 2451545.0) / 365.25
