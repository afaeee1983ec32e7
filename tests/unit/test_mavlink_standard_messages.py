"""The standard messages a stock ground station reads, encoded by `MavlinkEndpoint` and
decoded by stock pymavlink: GPS_RAW_INT and GLOBAL_POSITION_INT of a receiver fix,
ATTITUDE beside ATTITUDE_QUATERNION, the modes by name (AVAILABLE_MODES and
CURRENT_MODE of the standard modes protocol on MAV_CMD_REQUEST_MESSAGE; pymavlink's
custom_mode_map.json), and the tlog writer on a clock that starts unknown.

References: MAVLink common.xml (GPS_RAW_INT: lat/lon degE7, alt mm MSL, alt_ellipsoid mm,
vel cm/s, cog cdeg, UINT16_MAX unknown; GLOBAL_POSITION_INT: vx/vy/vz cm/s north, east,
down, int16; ATTITUDE: roll, pitch, yaw of the Z-Y-X sequence), development.xml
(AVAILABLE_MODES 435, CURRENT_MODE 436, MAV_MODE_PROPERTY), the WGS-84 ellipsoid (NIMA
TR8350.2: a = 6378137 m, 1/f = 298.257223563) with the closed-form geodetic-to-ECEF
formula (Hofmann-Wellenhof et al., GNSS, eq. 10.1), pymavlink 2.4.50's
quaternion.Quaternion.euler and mavutil.mode_string_v10 (which reads
~/.pymavlink/custom_mode_map.json).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from pymavlink.quaternion import Quaternion

from firmware_sim.config import MODE_ID, MODES
from protocols.mavlink import cubesat as D
from protocols.mavlink_link import (CUSTOM_MODE_MAP_FILE, MavlinkEndpoint, TlogWriter, custom_mode_map_text,
                                    mode_names)

A_M, INV_F = 6378137.0, 298.257223563          # WGS-84
E2 = (2.0 - 1.0 / INV_F) / INV_F


def ecef_of_geodetic(lat_deg, lon_deg, h_m):
    """Hofmann-Wellenhof eq. 10.1: the reference the encoder's ERFA gc2gd is checked against."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = A_M / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
    return np.array([(n + h_m) * math.cos(lat) * math.cos(lon), (n + h_m) * math.cos(lat) * math.sin(lon),
                     (n * (1.0 - E2) + h_m) * math.sin(lat)])


def ned_axes(lat_deg, lon_deg):
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    north = np.array([-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)])
    east = np.array([-math.sin(lon), math.cos(lon), 0.0])
    return north, east, np.cross(north, east)


@pytest.fixture
def ep():
    e = MavlinkEndpoint("udpout:127.0.0.1:9", heartbeat_period_s=0)
    e.sent = []
    e.send = e.sent.append
    try:
        yield e
    finally:
        e.close()


def decoded(ep):
    """What a stock pymavlink parser makes of the bytes sent."""
    rx = D.MAVLink(None)
    out = []
    for m in ep.sent:
        buf = m.pack(ep.mav)
        out.append(rx.decode(bytearray(buf)))
    return out


def one(msgs, kind):
    found = [m for m in msgs if m.get_type() == kind]
    assert len(found) == 1, f"{kind}: {len(found)} messages"
    return found[0]


def test_position_is_geodetic_on_wgs84(ep):
    lat, lon, h = 52.123456789, -4.3210987, 512_345.678
    north, east, down = ned_axes(lat, lon)
    v = 100.0 * north + 50.0 * east - 10.0 * down          # climbing at 10 m/s
    ep.send_gps(ecef_of_geodetic(lat, lon, h), v, time_usec=1_800_000_000_000_000, time_boot_ms=4321,
                sigma_r_m=7.13, sigma_v_mps=0.089)
    msgs = decoded(ep)
    raw, pos = one(msgs, "GPS_RAW_INT"), one(msgs, "GLOBAL_POSITION_INT")
    for m in (raw, pos):
        assert m.lat == pytest.approx(lat * 1e7, abs=1) and m.lon == pytest.approx(lon * 1e7, abs=1)
        assert m.alt == pytest.approx(h * 1e3, abs=1)       # mm; MSL taken as the ellipsoid (no geoid)
    assert raw.alt_ellipsoid == pytest.approx(h * 1e3, abs=1)
    assert raw.fix_type == D.GPS_FIX_TYPE_3D_FIX and raw.time_usec == 1_800_000_000_000_000
    assert (raw.h_acc, raw.v_acc, raw.vel_acc) == (7130, 7130, 89)
    assert raw.vel == round(math.hypot(100.0, 50.0) * 100) == 11180
    assert raw.cog == round(math.degrees(math.atan2(50.0, 100.0)) * 100) == 2657
    assert raw.eph == raw.epv == 65535 and raw.satellites_visible == 255    # unknown
    assert (pos.vx, pos.vy, pos.vz) == (10000, 5000, -1000)               # cm/s north, east, down
    assert pos.relative_alt == pos.alt and pos.time_boot_ms == 4321 and pos.hdg == 65535


def test_orbital_speed_saturates_the_standard_fields(ep):
    """7.6 km/s east at the equator: vy at int16's limit, vel at uint16's last known value."""
    north, east, down = ned_axes(0.0, 90.0)
    ep.send_gps(ecef_of_geodetic(0.0, 90.0, 400e3), 7600.0 * east + 3.0 * down, time_usec=1, time_boot_ms=0)
    msgs = decoded(ep)
    raw, pos = one(msgs, "GPS_RAW_INT"), one(msgs, "GLOBAL_POSITION_INT")
    assert (pos.vx, pos.vy, pos.vz) == (0, 32767, 300)
    assert raw.vel == 65534 and raw.cog == 9000
    assert raw.lon == 900_000_000 and raw.lat == 0


def test_no_fix_sends_no_position(ep):
    ep.send_gps(None, None, time_usec=5, time_boot_ms=0)
    msgs = decoded(ep)
    raw = one(msgs, "GPS_RAW_INT")
    assert raw.fix_type == D.GPS_FIX_TYPE_NO_FIX and (raw.lat, raw.lon, raw.vel, raw.cog) == (0, 0, 65535, 65535)
    assert not [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]


@pytest.mark.parametrize("q", [[1.0, 0.0, 0.0, 0.0], [0.9, 0.1, -0.2, 0.3], [0.2, -0.7, 0.1, 0.6],
                               [0.5, 0.5, 0.5, 0.5], [0.0, 0.0, 0.0, 1.0]])
def test_attitude_euler_agrees_with_pymavlink_quaternion(ep, q):
    q = np.asarray(q) / np.linalg.norm(q)
    ep.send_attitude(q, [0.01, -0.02, 0.03], time_boot_ms=777)
    msgs = decoded(ep)
    att, aq = one(msgs, "ATTITUDE"), one(msgs, "ATTITUDE_QUATERNION")
    roll, pitch, yaw = Quaternion([aq.q1, aq.q2, aq.q3, aq.q4]).euler   # the ground station's own conversion
    # float32 on the wire: 1e-6 rad; yaw and roll wrap at ±pi
    for got, ref in ((att.roll, roll), (att.pitch, pitch), (att.yaw, yaw)):
        assert math.remainder(got - ref, 2 * math.pi) == pytest.approx(0.0, abs=2e-6)
    assert (att.time_boot_ms, aq.time_boot_ms) == (777, 777)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((0.01, -0.02, 0.03), abs=1e-7)


def _request(ep, msg_id, index=0.0):
    station = D.MAVLink(None, srcSystem=255, srcComponent=190)
    req = station.command_long_encode(1, 1, D.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, index, 0, 0, 0, 0, 0)
    ep.sent.clear()
    ep.handle_datagram(bytes(req.pack(station)))   # unsigned: a request only reads
    return decoded(ep)


def test_available_modes_by_name_after_the_ack(ep):
    ep.custom_mode = 1
    msgs = _request(ep, D.MAVLINK_MSG_ID_AVAILABLE_MODES)
    assert msgs[0].get_type() == "COMMAND_ACK" and msgs[0].result == D.MAV_RESULT_ACCEPTED
    modes = [m for m in msgs if m.get_type() == "AVAILABLE_MODES"]
    assert [(m.mode_index, m.number_modes, m.custom_mode, m.mode_name) for m in modes] == [
        (1, 5, 0, "SAFE"), (2, 5, 1, "DETUMBLE"), (3, 5, 2, "SUN_ACQ"), (4, 5, 3, "NOMINAL"), (5, 5, 4, "MANOEUVRE")]
    assert all(m.standard_mode == D.MAV_STANDARD_MODE_NON_STANDARD for m in modes)
    one_mode = [m for m in _request(ep, D.MAVLINK_MSG_ID_AVAILABLE_MODES, 3) if m.get_type() == "AVAILABLE_MODES"]
    assert [(m.mode_index, m.mode_name) for m in one_mode] == [(3, "SUN_ACQ")]
    assert _request(ep, D.MAVLINK_MSG_ID_AVAILABLE_MODES, 6)[0].result == D.MAV_RESULT_DENIED
    cur = _request(ep, D.MAVLINK_MSG_ID_CURRENT_MODE)
    assert cur[0].result == D.MAV_RESULT_ACCEPTED
    assert (cur[1].get_type(), cur[1].custom_mode, cur[1].intended_custom_mode) == ("CURRENT_MODE", 1, 1)
    assert _request(ep, D.MAVLINK_MSG_ID_HOME_POSITION)[0].result == D.MAV_RESULT_UNSUPPORTED
    assert ep.stats["cmd_accepted"] == 3


def test_shipped_custom_mode_map_names_the_modes_for_stock_pymavlink(tmp_path):
    """The shipped file is the dialect's CUBESAT_MODE; stock pymavlink, given it in
    ~/.pymavlink, names a spacecraft heartbeat's mode (what MAVProxy shows)."""
    assert CUSTOM_MODE_MAP_FILE.read_text() == custom_mode_map_text()
    assert json.loads(CUSTOM_MODE_MAP_FILE.read_text()) == {"45": {"0": "SAFE", "1": "DETUMBLE", "2": "SUN_ACQ",
                                                                   "3": "NOMINAL", "4": "MANOEUVRE"}}
    (tmp_path / ".pymavlink").mkdir()
    (tmp_path / ".pymavlink" / "custom_mode_map.json").write_text(CUSTOM_MODE_MAP_FILE.read_text())
    probe = ("from pymavlink import mavutil\n"
             "m = mavutil.mavlink\n"
             "for mode in (1, 2, 3, 9):\n"
             "    hb = m.MAVLink_heartbeat_message(45, 0, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, 4, 3)\n"
             "    print(mavutil.mode_string_v10(hb))\n")
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK_DIALECT"}
    for home, expected in ((tmp_path, ["DETUMBLE", "SUN_ACQ", "NOMINAL", "Mode(9)"]),
                           (tmp_path / "none", ["Mode(1)", "Mode(2)", "Mode(3)", "Mode(9)"])):
        r = subprocess.run([sys.executable, "-c", probe], env=dict(env, HOME=str(home)), capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert r.stdout.split() == expected


def test_mode_names_come_from_the_dialect_and_name_the_flight_software_modes():
    """CUBESAT_MODE's values are the flight software's mode indices (HEARTBEAT.custom_mode)."""
    assert mode_names() == {0: "SAFE", 1: "DETUMBLE", 2: "SUN_ACQ", 3: "NOMINAL", 4: "MANOEUVRE"}
    wire = {"safe": "SAFE", "detumble": "DETUMBLE", "sun_point": "SUN_ACQ", "nominal": "NOMINAL",
            "manoeuvre": "MANOEUVRE"}
    assert [mode_names()[MODE_ID[m]] for m in MODES] == [wire[m] for m in MODES]


def test_tlog_holds_messages_until_the_clock_is_known(tmp_path):
    """Messages before the mission clock is known get its first instant; stamps never go back."""
    clock = {"t": None}
    mav = D.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.heartbeat_encode(45, 0, 0, 0, 4)
    hb.pack(mav)
    path = tmp_path / "m.tlog"
    with TlogWriter(path, clock=lambda: clock["t"]) as w:
        w.write(hb)
        w.write(hb)
        assert w.count == 0
        clock["t"] = 1_893_456_000.25          # 2030-01-01T00:00:00.25Z
        w.write(hb)
        clock["t"] = 1_893_456_000.0           # a clock that stepped back
        w.write(hb)
        clock["t"] = 1_893_456_003.5
        w.write(hb)
    raw = path.read_bytes()
    n = len(hb.get_msgbuf())
    stamps = [int.from_bytes(raw[i:i + 8], "big") for i in range(0, len(raw), 8 + n)]
    assert stamps == [1_893_456_000_250_000] * 4 + [1_893_456_003_500_000]


def test_tlog_never_given_a_clock_keeps_the_wall_time(tmp_path):
    mav = D.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.heartbeat_encode(45, 0, 0, 0, 4)
    hb.pack(mav)
    t0 = time.time()
    with TlogWriter(tmp_path / "w.tlog", clock=lambda: None) as w:
        w.write(hb)
    stamp = int.from_bytes((tmp_path / "w.tlog").read_bytes()[:8], "big") * 1e-6
    assert t0 - 1.0 <= stamp <= time.time() + 1.0
