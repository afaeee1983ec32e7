"""A plain pymavlink ground station against the flight software's MavlinkEndpoint over UDP loopback.

References: MAVLink common.xml (HEARTBEAT, ATTITUDE_QUATERNION, PARAM_*
protocol, COMMAND_LONG / COMMAND_ACK, MAV_TYPE_SPACECRAFT_ORBITER = 45,
MAV_RESULT_ACCEPTED = 0, MAV_RESULT_DENIED = 2) and the MAVLink 2 message
signing specification (SHA-256 signature over key + packet, per-stream
strictly increasing 48-bit timestamps), as implemented by pymavlink 2.4.50.
"""
import threading
import time

import pytest
from pymavlink import mavutil

from protocols.mavlink_link import MavlinkEndpoint, ParamTable, TlogWriter, key_from_passphrase

KEY = key_from_passphrase("cubesat-bench run 42")
WRONG_KEY = key_from_passphrase("not the run key")
MAV_CMD_DO_SET_MODE = 176


@pytest.fixture
def link(tmp_path):
    """Ground station (udpin) + endpoint (udpout to it) polled by a thread; always closed."""
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    set_calls = []
    params = ParamTable({"ATT_KP": 0.5, "ATT_KD": 2.0, "ORB_Q_POS": 1e-3})
    params.add("WHL_TMAX", 3e-3, on_set=lambda n, v: set_calls.append((n, v)))
    tlog = TlogWriter(tmp_path / "mavlink.tlog")
    ep = MavlinkEndpoint(f"udpout:127.0.0.1:{port}", secret_key=KEY, params=params, tlog=tlog,
                         heartbeat_period_s=0.2)
    mode_calls = []

    def set_mode(msg):
        mode_calls.append((msg.param1, msg.param2))
        ep.custom_mode = int(msg.param2)
        return mavutil.mavlink.MAV_RESULT_ACCEPTED

    ep.register_command(MAV_CMD_DO_SET_MODE, set_mode)
    stop = threading.Event()

    def loop():
        k = 0
        while not stop.is_set():
            ep.poll()
            if k % 5 == 0:
                ep.send_attitude([0.5, 0.5, -0.5, 0.5], [0.01, -0.02, 0.03])
                ep.send(ep.mav.cubesat_orbit_state_encode(int(k * 1e5), 6778137.0, 1.5, -2.5,
                                                          0.1, 7668.558, 0.0, 0, 0))
            k += 1
            time.sleep(0.005)

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    try:
        yield gcs, ep, mode_calls, set_calls, tmp_path / "mavlink.tlog"
    finally:
        stop.set()
        th.join(5)
        ep.close()
        gcs.close()


def _ack(gcs, timeout=3.0):
    m = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout)
    assert m is not None, "no COMMAND_ACK"
    return m


def test_ground_station_session(link):
    gcs, ep, mode_calls, set_calls, tlog_path = link
    # HEARTBEAT as a spacecraft orbiter
    hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert hb is not None and hb.type == mavutil.mavlink.MAV_TYPE_SPACECRAFT_ORBITER == 45
    assert hb.get_srcSystem() == 1
    q = gcs.recv_match(type="ATTITUDE_QUATERNION", blocking=True, timeout=5)
    assert (q.q1, q.q2, q.q3, q.q4) == pytest.approx((0.5, 0.5, -0.5, 0.5), abs=1e-7)
    assert (q.rollspeed, q.pitchspeed, q.yawspeed) == pytest.approx((0.01, -0.02, 0.03), rel=1e-6)

    # parameter list
    gcs.mav.param_request_list_send(1, 1)
    got = {}
    deadline = time.monotonic() + 5
    while len(got) < 4 and time.monotonic() < deadline:
        m = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if m is not None:
            got[m.param_id] = (m.param_value, m.param_index, m.param_count)
    assert set(got) == {"ATT_KP", "ATT_KD", "ORB_Q_POS", "WHL_TMAX"}
    assert got["ATT_KD"][0] == pytest.approx(2.0) and got["ORB_Q_POS"][0] == pytest.approx(1e-3, rel=1e-6)
    assert all(v[2] == 4 for v in got.values())

    # unsigned PARAM_SET: refused (PARAM_ERROR, then the unchanged value), nothing called
    gcs.mav.param_set_send(1, 1, b"WHL_TMAX", 2.5e-3, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    e = gcs.recv_match(type="PARAM_ERROR", blocking=True, timeout=3)
    assert e is not None and e.error == mavutil.mavlink.MAV_PARAM_ERROR_PERMISSION_DENIED == 3
    m = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=3,
                       condition="PARAM_VALUE.param_id=='WHL_TMAX'")
    assert m.param_value == pytest.approx(3e-3, rel=1e-6)
    assert ep.params.get("WHL_TMAX") == pytest.approx(3e-3, rel=1e-6) and set_calls == []
    assert ep.stats["param_set_unsigned"] == 1

    # unsigned command: refused
    gcs.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)
    a = _ack(gcs)
    assert a.command == MAV_CMD_DO_SET_MODE and a.result == mavutil.mavlink.MAV_RESULT_DENIED == 2
    assert mode_calls == [] and ep.stats["cmd_unsigned"] == 1

    # signed with the run's key: accepted
    gcs.setup_signing(KEY, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True,
                      link_id=7)
    signed = gcs.mav.command_long_encode(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
    gcs.mav.send(signed)
    a = _ack(gcs)
    assert a.result == mavutil.mavlink.MAV_RESULT_ACCEPTED == 0
    assert mode_calls == [(1.0, 4.0)] and ep.stats["cmd_accepted"] == 1

    # signed PARAM_SET: applied, with its callback, the new value read back
    gcs.mav.param_set_send(1, 1, b"WHL_TMAX", 2.5e-3, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    m = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=3,
                       condition="PARAM_VALUE.param_id=='WHL_TMAX'")
    assert m.param_value == pytest.approx(2.5e-3, rel=1e-6)
    assert ep.params.get("WHL_TMAX") == pytest.approx(2.5e-3, rel=1e-6)
    assert set_calls and set_calls[-1][0] == "WHL_TMAX" and ep.stats["param_set"] == 1

    # replay of the same signed packet (old timestamp): refused
    gcs.write(bytes(signed.get_msgbuf()))
    a = _ack(gcs)
    assert a.result == mavutil.mavlink.MAV_RESULT_DENIED and ep.stats["cmd_replay"] == 1

    # signed with a wrong key: refused
    gcs.setup_signing(WRONG_KEY, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True,
                      link_id=7)
    gcs.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0)
    a = _ack(gcs)
    assert a.result == mavutil.mavlink.MAV_RESULT_DENIED and ep.stats["cmd_bad_signature"] == 1

    # the right key still works after the wrongly signed packet (no lock-out)
    gcs.setup_signing(KEY, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True,
                      link_id=7)
    gcs.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
    assert _ack(gcs).result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert mode_calls[-1] == (1.0, 6.0)
    assert ep.stats["cmd_refused"] == 3

    # the tlog written by the endpoint reads back with a plain mavutil reader
    time.sleep(0.1)
    log = mavutil.mavlink_connection(str(tlog_path))
    kinds = []
    while (m := log.recv_match()) is not None:
        kinds.append(m.get_type())
    assert {"HEARTBEAT", "ATTITUDE_QUATERNION", "PARAM_VALUE", "COMMAND_ACK", "COMMAND_LONG",
            "PARAM_SET", "PARAM_REQUEST_LIST"} <= set(kinds)
