"""The telemetry a stock ground station reads, in the units and frames of common.xml.

It owns the modes by name (the dialect's CUBESAT_MODE, announced as AVAILABLE_MODES
and CURRENT_MODE of the standard modes protocol and written as pymavlink's
custom_mode_map.json, which stock MAVProxy reads), the conversions of the
spacecraft's state into the standard fields (geodetic WGS-84 through ERFA's gc2gd,
NED velocities, Z-Y-X Euler angles, integer fields saturated at their limits), and
``TelemetrySender``, the part of ``MavlinkEndpoint`` that sends HEARTBEAT (as
MAV_TYPE_SPACECRAFT_ORBITER), SYS_STATUS, ATTITUDE_QUATERNION with ATTITUDE,
GPS_RAW_INT and GLOBAL_POSITION_INT of a receiver fix, and STATUSTEXT in chunks.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import erfa

from protocols.mavlink import cubesat as mavlink

INT16_MAX, UINT16_MAX, INT32_MAX = 32767, 65535, 2**31 - 1
MODE_PREFIX = "CUBESAT_MODE_"
CUSTOM_MODE_MAP_FILE = Path(__file__).resolve().parent / "mavlink" / "custom_mode_map.json"


def mode_names() -> dict[int, str]:
    """custom_mode -> the name a ground station shows, from the dialect's CUBESAT_MODE."""
    return {int(v): e.name[len(MODE_PREFIX):] for v, e in mavlink.enums["CUBESAT_MODE"].items()
            if e.name.startswith(MODE_PREFIX) and not e.name.endswith("ENUM_END")}


def custom_mode_map() -> dict[str, dict[str, str]]:
    """pymavlink's ``~/.pymavlink/custom_mode_map.json`` content naming the modes of
    MAV_TYPE_SPACECRAFT_ORBITER: what stock pymavlink and MAVProxy (``mode_string_v10``)
    read to show a heartbeat's custom_mode by name (they do not read AVAILABLE_MODES)."""
    return {str(mavlink.MAV_TYPE_SPACECRAFT_ORBITER): {str(k): v for k, v in mode_names().items()}}


def custom_mode_map_text() -> str:
    """The shipped protocols/mavlink/custom_mode_map.json, byte for byte."""
    return json.dumps(custom_mode_map(), indent=1) + "\n"


def saturate(x: float, lo: int, hi: int) -> int:
    """``x`` rounded into an integer field's [lo, hi] (a value beyond it reads as the limit)."""
    return int(min(max(round(x), lo), hi))


def geodetic_of_ecef(r_ecef_m) -> tuple[float, float, float]:
    """(geodetic latitude [rad], longitude [rad], height above the WGS-84 ellipsoid [m])
    of an ECEF (ITRF) position: ERFA's gc2gd (SOFA iauGc2gd) on WGS-84."""
    lon, lat, h = erfa.gc2gd(erfa.WGS84, [float(r_ecef_m[0]), float(r_ecef_m[1]), float(r_ecef_m[2])])
    return float(lat), float(lon), float(h)


def ned_of_ecef(lat_rad: float, lon_rad: float, v_ecef) -> tuple[float, float, float]:
    """An ECEF vector's north, east and down components at a geodetic latitude and longitude."""
    sl, cl, so, co = math.sin(lat_rad), math.cos(lat_rad), math.sin(lon_rad), math.cos(lon_rad)
    x, y, z = float(v_ecef[0]), float(v_ecef[1]), float(v_ecef[2])
    return (-sl * co * x - sl * so * y + cl * z, -so * x + co * y, -cl * co * x - cl * so * y - sl * z)


def euler_of_quaternion(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of q = [w, x, y, z] (body to reference, Hamilton) in
    ATTITUDE's convention: the aeronautical Z-Y-X intrinsic sequence (yaw, then pitch,
    then roll), as pymavlink's Quaternion.euler gives it."""
    w, x, y, z = (float(q[i]) for i in range(4))
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


@dataclass(frozen=True)
class ModeInfo:
    """One mode as the standard modes protocol announces it (AVAILABLE_MODES)."""

    custom_mode: int
    name: str
    properties: int = 0   # MAV_MODE_PROPERTY bits (e.g. NOT_USER_SELECTABLE)


class TelemetrySender:
    """Sending of ``MavlinkEndpoint`` (a mixin: it uses the endpoint's ``mav``,
    ``send``, ``_clock``, ``_t_boot``, ``custom_mode``, ``system_status``,
    ``available_modes`` and ``_statustext_id``)."""

    def time_boot_ms(self) -> int:
        return int((self._clock() - self._t_boot) * 1000) & 0xFFFFFFFF

    def _heartbeat(self):
        return self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_SPACECRAFT_ORBITER, mavlink.MAV_AUTOPILOT_GENERIC,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, self.custom_mode, self.system_status)

    def send_heartbeat(self) -> None:
        self.send(self._heartbeat())

    def _current_mode(self):
        # the spacecraft's own mode logic moves it on purpose: the mode it is in is the
        # mode it intends (no standard mode fits a spacecraft's: NON_STANDARD)
        return self.mav.current_mode_encode(mavlink.MAV_STANDARD_MODE_NON_STANDARD, self.custom_mode,
                                            self.custom_mode)

    def send_current_mode(self) -> None:
        """CURRENT_MODE (standard modes protocol): on every mode change and at a low rate."""
        self.send(self._current_mode())

    def _available_modes(self, index: float) -> list | None:
        """AVAILABLE_MODES for param2 = 0 (every mode) or one 1-based index; None otherwise."""
        n = len(self.available_modes)
        if index == 0:
            chosen = range(1, n + 1)
        elif math.isfinite(index) and index == int(index) and 1 <= index <= n:
            chosen = [int(index)]
        else:
            return None
        return [self.mav.available_modes_encode(n, i, mavlink.MAV_STANDARD_MODE_NON_STANDARD,
                                                self.available_modes[i - 1].custom_mode,
                                                self.available_modes[i - 1].properties,
                                                self.available_modes[i - 1].name.encode("ascii"))
                for i in chosen]


    def send_sys_status(self, *, load_permille: int = 0, voltage_mV: int = 0xFFFF,
                        current_cA: int = -1, battery_pct: int = -1, drop_rate_comm: int = 0,
                        errors_comm: int = 0, sensors_present: int = 0,
                        sensors_enabled: int = 0, sensors_health: int = 0) -> None:
        self.send(self.mav.sys_status_encode(sensors_present, sensors_enabled, sensors_health,
                                             load_permille, voltage_mV, current_cA, battery_pct,
                                             drop_rate_comm, errors_comm, 0, 0, 0, 0))

    def send_attitude(self, q_ib, w_body_radps, time_boot_ms: int | None = None) -> None:
        """ATTITUDE_QUATERNION from q_ib = [w, x, y, z] (body to inertial) and body rates,
        and beside it ATTITUDE: the same attitude as roll, pitch, yaw (Z-Y-X, against
        the same inertial frame), so a ground station that reads either shows one attitude."""
        t = self.time_boot_ms() if time_boot_ms is None else time_boot_ms
        wx, wy, wz = float(w_body_radps[0]), float(w_body_radps[1]), float(w_body_radps[2])
        self.send(self.mav.attitude_quaternion_encode(
            t, float(q_ib[0]), float(q_ib[1]), float(q_ib[2]), float(q_ib[3]), wx, wy, wz,
            [0.0, 0.0, 0.0, 0.0]))
        roll, pitch, yaw = euler_of_quaternion(q_ib)
        self.send(self.mav.attitude_encode(t, roll, pitch, yaw, wx, wy, wz))

    def send_gps(self, r_ecef_m, v_ecef_mps, *, time_usec: int, time_boot_ms: int,
                 sigma_r_m: float = math.nan, sigma_v_mps: float = math.nan) -> None:
        """GPS_RAW_INT and GLOBAL_POSITION_INT of a receiver fix (ECEF position and
        velocity); ``r_ecef_m`` None: GPS_RAW_INT without a fix, and no position.

        Latitude and longitude are geodetic (WGS-84) in degE7.  Altitude: the height
        above the WGS-84 ellipsoid, in ``alt_ellipsoid`` and, for want of a geoid model
        onboard, in the fields that ask for MSL (``alt``; EGM96's undulation is -106 to
        +85 m, under 0.03 % of a LEO altitude); ``relative_alt`` is the same height, as
        above a home on the ellipsoid (a spacecraft has no home: no HOME_POSITION is
        sent).  Velocities are relative to the Earth in the local NED frame (vx north,
        vy east, vz down, GLOBAL_POSITION_INT) and as speed and course over ground
        (GPS_RAW_INT); orbital speed is beyond those fields (327.67 m/s in int16 cm/s,
        655.34 m/s in uint16 cm/s): they saturate at their limits, and the exact
        velocity is in CUBESAT_ORBIT_STATE (source GPS, frame ECEF).  ``sigma_*``: the
        receiver's 1-sigma accuracy per axis (h_acc, v_acc, vel_acc); NaN: unknown."""
        m = self.mav
        if r_ecef_m is None:
            self.send(m.gps_raw_int_encode(time_usec, mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, UINT16_MAX,
                                           UINT16_MAX, UINT16_MAX, UINT16_MAX, 255, 0, 0, 0, 0, 0, 0))
            return
        lat, lon, h_m = geodetic_of_ecef(r_ecef_m)
        v_n, v_e, v_d = ned_of_ecef(lat, lon, v_ecef_mps)
        lat_e7 = saturate(math.degrees(lat) * 1e7, -900_000_000, 900_000_000)
        lon_e7 = saturate(math.degrees(lon) * 1e7, -1_800_000_000, 1_800_000_000)
        h_mm = saturate(h_m * 1e3, -INT32_MAX, INT32_MAX)
        ground_cmps = math.hypot(v_n, v_e) * 100.0
        cog_cdeg = saturate(math.degrees(math.atan2(v_e, v_n)) * 100.0, -36_000, 36_000) % 36_000

        def acc(sigma, scale):   # 0 in an accuracy field means unknown too
            return saturate(sigma * scale, 0, 2**32 - 1) if math.isfinite(sigma) else 0
        self.send(m.gps_raw_int_encode(time_usec, mavlink.GPS_FIX_TYPE_3D_FIX, lat_e7, lon_e7, h_mm, UINT16_MAX,
                                       UINT16_MAX, saturate(ground_cmps, 0, UINT16_MAX - 1), cog_cdeg, 255,
                                       h_mm, acc(sigma_r_m, 1e3), acc(sigma_r_m, 1e3), acc(sigma_v_mps, 1e3), 0, 0))
        self.send(m.global_position_int_encode(time_boot_ms, lat_e7, lon_e7, h_mm, h_mm,
                                               saturate(v_n * 100.0, -INT16_MAX, INT16_MAX),
                                               saturate(v_e * 100.0, -INT16_MAX, INT16_MAX),
                                               saturate(v_d * 100.0, -INT16_MAX, INT16_MAX), UINT16_MAX))

    def send_statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT; a text longer than one message's 50 characters goes in chunks
        (MAVLink 2 ``id`` / ``chunk_seq``, reassembled by MAVProxy and QGroundControl)."""
        raw = text.encode("ascii", "replace")[:200]
        if len(raw) <= 50:
            self.send(self.mav.statustext_encode(severity, raw))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)]
        if len(chunks[-1]) == 50:
            chunks.append(b"")   # a full last chunk would not say that the text ends
        for seq, chunk in enumerate(chunks):
            self.send(self.mav.statustext_encode(severity, chunk, self._statustext_id, seq))
