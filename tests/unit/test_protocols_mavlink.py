"""Unit tests of the project MAVLink dialect, its generated module, the tlog writer and signing.

References: pymavlink 2.4.50's mavgen (the generated module must equal a fresh
regeneration); the message ids of every dialect XML shipped with pymavlink
2.4.50 (ours must not collide); MAVLink 2 signing specification (timestamp in
10 us units since 2015-01-01 00:00:00 UTC = Unix 1420070400; signature = first
6 bytes of SHA-256(key + header + payload + CRC + link id + timestamp)).
"""
import hashlib
import re
from pathlib import Path

import pymavlink
import pytest
from pymavlink import mavutil

from protocols.mavlink import cubesat as dialect
from protocols.mavlink.generate import MODULE, XML, generate
from protocols.mavlink_link import (MavlinkEndpoint, TlogWriter, open_mavlink, signing_timestamp)


def test_generated_module_is_up_to_date(tmp_path):
    """Regenerating from cubesat.xml with the pinned mavgen gives the committed file."""
    out = generate(tmp_path / "cubesat.py")
    assert out.read_bytes() == MODULE.read_bytes()


def test_dialect_ids_are_free_in_shipped_dialects():
    ours = {int(i) for i in re.findall(r'<message id="(\d+)"', XML.read_text())}
    assert ours == set(range(54000, 54006))
    shipped = Path(pymavlink.__file__).parent / "dialects" / "v20"
    for xml in shipped.glob("*.xml"):
        if xml.name == "all.xml":
            continue
        theirs = {int(i) for i in re.findall(r'<message id="(\d+)"', xml.read_text())}
        assert not ours & theirs, xml.name


def test_orbit_state_carries_orbital_speed_exactly():
    """float64 fields: 7668.558 m/s and 6778137.0 m round-trip bit-exactly (an int16 cm/s
    field would overflow at 327.67 m/s)."""
    mav = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
    msg = mav.cubesat_orbit_state_encode(123456789, 6778137.0, -1.25e-3, 42.0, 0.001, 7668.558, -7.0,
                                         dialect.CUBESAT_FRAME_ECI_GCRF, dialect.CUBESAT_SOURCE_ORBIT_EKF)
    buf = msg.pack(mav)
    back = dialect.MAVLink(None).decode(bytearray(buf))
    assert back.get_type() == "CUBESAT_ORBIT_STATE" and back.get_msgId() == 54000
    assert (back.x, back.y, back.vy, back.time_us) == (6778137.0, -1.25e-3, 7668.558, 123456789)


def test_tlog_round_trip(tmp_path):
    """8-byte big-endian Unix us + packet, read back by mavutil (common and project dialect)."""
    path = tmp_path / "t.tlog"
    mav = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
    msgs = [mav.heartbeat_encode(45, 0, 0, 0, 4),
            mav.cubesat_wheels_encode(5, [1.0] * 6, [0.0] * 6, [1e-3] * 6, [1] * 6, 4)]
    for m in msgs:
        m.pack(mav)
    with TlogWriter(path) as w:
        w.write(msgs[0], unix_s=1_800_000_000.25)
        w.write(msgs[1], unix_s=1_800_000_000.5)
    raw = path.read_bytes()
    assert raw[:8] == int(1_800_000_000.25e6).to_bytes(8, "big")
    plain = mavutil.mavlink_connection(str(path))
    h = plain.recv_match()
    assert h.get_type() == "HEARTBEAT" and h.type == 45
    assert getattr(h, "_timestamp") == pytest.approx(1_800_000_000.25, abs=1e-6)
    ours = open_mavlink(str(path))
    kinds = [ours.recv_match().get_type(), ours.recv_match().get_type()]
    assert kinds == ["HEARTBEAT", "CUBESAT_WHEELS"]


def test_signing_timestamp_epoch():
    """0 at 2015-01-01; one day later = 86400 s * 1e5 units."""
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070400.0 + 86400.0) == 8_640_000_000


def test_check_signature_verdicts():
    """Unsigned, right key, replayed (same timestamp), wrong key, stale new stream."""
    key, other = bytes(range(32)), bytes(range(1, 33))
    ep = MavlinkEndpoint("udpout:127.0.0.1:9", secret_key=key, heartbeat_period_s=0)
    try:
        def packet(k, ts, link=3):
            tx = dialect.MAVLink(None, srcSystem=255, srcComponent=190)
            if k is not None:
                tx.signing.secret_key, tx.signing.sign_outgoing = k, True
                tx.signing.timestamp, tx.signing.link_id = ts, link
            m = tx.command_long_encode(1, 1, 176, 0, 1, 2, 0, 0, 0, 0, 0)
            buf = m.pack(tx)
            rx = dialect.MAVLink(None)
            rx.signing.secret_key = key
            rx.signing.allow_unsigned_callback = lambda mav, i: True
            return rx.decode(bytearray(buf)), buf
        now = signing_timestamp()
        m, _ = packet(None, 0)
        assert ep.check_signature(m) == "unsigned"
        m, buf = packet(key, now)
        # independent check of the signature layout
        assert hashlib.sha256(key + buf[:-6]).digest()[:6] == buf[-6:]
        assert ep.check_signature(m) == "ok"
        assert ep.check_signature(m) == "replay"
        m, _ = packet(other, now + 10)
        assert ep.check_signature(m) == "bad_signature"
        m, _ = packet(key, now + 20)
        assert ep.check_signature(m) == "ok"
        m, _ = packet(key, now - 7_000_000, link=9)     # new stream, 70 s old
        assert ep.check_signature(m) == "replay"
    finally:
        ep.close()
