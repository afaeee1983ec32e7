"""The ground link's hardening, message by message, without a network in between
(datagrams handed to `MavlinkEndpoint.handle_datagram`, replies captured), plus the
socket-level cases (bind address, a garbage datagram before a command, a foreign sender).

References: MAVLink common.xml (COMMAND_ACK with MAV_RESULT_ACCEPTED = 0,
MAV_RESULT_DENIED = 2; PARAM_ERROR with MAV_PARAM_ERROR_PERMISSION_DENIED = 3 and
MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE = 2; MISSION_ACK with MAV_MISSION_DENIED = 14 and
MAV_MISSION_UNSUPPORTED = 3; PARAM_EXT_ACK with PARAM_ACK_FAILED = 2; SET_MODE = message
11; STATUSTEXT chunks by id / chunk_seq), the MAVLink 2 signing specification, FIPS
180-2 appendix B.1 (SHA-256("abc")), MAVProxy's mavproxy_signing.passphrase_to_key
(SHA-256 of the ASCII passphrase).
"""
from __future__ import annotations

import math
import os
import socket
import stat
import time

import pytest

from protocols.mavlink import cubesat as D
from protocols.mavlink_link import (MavlinkEndpoint, ParamTable, SigningKeyError, key_from_passphrase,
                                    load_signing_key, parse_mavlink_url, signing_timestamp, write_private_file)

KEY = key_from_passphrase("ground-link-test")
WRONG = key_from_passphrase("someone else")


class Station:
    """A ground station's packer: unsigned, or signed with one key and a rising timestamp."""

    def __init__(self, key: bytes | None = None, link_id: int = 1):
        self.tx = D.MAVLink(None, srcSystem=255, srcComponent=190)
        if key is not None:
            self.tx.signing.secret_key, self.tx.signing.sign_outgoing = key, True
            self.tx.signing.timestamp, self.tx.signing.link_id = signing_timestamp(), link_id

    def pack(self, build) -> bytes:
        return bytes(build(self.tx).pack(self.tx))


@pytest.fixture
def ep():
    """An endpoint with two ranged parameters and one spacecraft-changing command; its
    replies are captured in ep.sent instead of going out."""
    calls = {"cmd": [], "param": []}
    params = ParamTable()
    params.add("GAIN", 2.0, lambda n, v: calls["param"].append((n, v)), lo=0.0, hi=10.0)
    params.add("LIMIT", 1.75e-4, lambda n, v: calls["param"].append((n, v)), lo=1e-9, hi=5.25e-4)
    e = MavlinkEndpoint("udpout:127.0.0.1:9", secret_key=KEY, params=params, heartbeat_period_s=0)
    e.sent = []
    e.send = e.sent.append
    e.calls = calls

    def handler(cmd):
        calls["cmd"].append(cmd)
        return D.MAV_RESULT_ACCEPTED
    e.register_command(D.MAV_CMD_DO_SET_MODE, handler)
    try:
        yield e
    finally:
        e.close()


def _of(ep, kind):
    return [m for m in ep.sent if m.get_type() == kind]


WRITES = {
    "PARAM_SET": lambda t: t.param_set_encode(1, 1, b"GAIN", 3.0, D.MAV_PARAM_TYPE_REAL32),
    "COMMAND_LONG": lambda t: t.command_long_encode(1, 1, D.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0),
    "COMMAND_INT": lambda t: t.command_int_encode(1, 1, 0, D.MAV_CMD_DO_SET_MODE, 0, 0, 1, 3, 0, 0, 7, 0, 0.0),
    "SET_MODE": lambda t: t.set_mode_encode(1, 1, 3),
    "MISSION_COUNT": lambda t: t.mission_count_encode(1, 1, 3, 0),
    "MISSION_ITEM_INT": lambda t: t.mission_item_int_encode(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 1, 2, 3.0, 0),
    "MISSION_CLEAR_ALL": lambda t: t.mission_clear_all_encode(1, 1, 0),
    "PARAM_EXT_SET": lambda t: t.param_ext_set_encode(1, 1, b"GAIN", b"3", D.MAV_PARAM_EXT_TYPE_REAL32),
}


@pytest.mark.parametrize("key, reason", [(None, "unsigned"), (WRONG, "bad_signature")])
def test_writes_without_the_run_key_are_refused_answered_and_counted(ep, key, reason):
    st = Station(key)
    for build in WRITES.values():
        ep.handle_datagram(st.pack(build))
    assert ep.calls == {"cmd": [], "param": []} and ep.params.get("GAIN") == 2.0
    assert ep.stats[f"refused_{reason}"] == len(WRITES) == ep.stats["refused"]
    assert ep.stats[f"param_set_{reason}"] == 1 and ep.stats[f"cmd_{reason}"] == 2
    assert ep.stats[f"mission_{reason}"] == 3 and ep.stats[f"set_mode_{reason}"] == 1
    acks = _of(ep, "COMMAND_ACK")
    assert [(a.command, a.result) for a in acks] == [(176, 2), (176, 2), (11, 2)]
    assert [e.error for e in _of(ep, "PARAM_ERROR")] == [D.MAV_PARAM_ERROR_PERMISSION_DENIED]
    assert [m.param_value for m in _of(ep, "PARAM_VALUE")] == [2.0]          # the unchanged value
    assert [m.type for m in _of(ep, "MISSION_ACK")] == [D.MAV_MISSION_DENIED] * 3
    assert [m.param_result for m in _of(ep, "PARAM_EXT_ACK")] == [D.PARAM_ACK_FAILED]
    texts = [m.text for m in _of(ep, "STATUSTEXT") if m.chunk_seq == 0]   # one text each, maybe chunked
    assert len(texts) == len(WRITES) and all("refused" in t for t in texts)


def test_signed_writes_are_served_as_their_protocol_has_it(ep):
    st = Station(KEY)
    ep.handle_datagram(st.pack(WRITES["PARAM_SET"]))
    assert ep.calls["param"] == [("GAIN", 3.0)] and ep.stats["param_set"] == 1
    assert _of(ep, "PARAM_VALUE")[-1].param_value == 3.0
    ep.handle_datagram(st.pack(WRITES["COMMAND_INT"]))   # x = 7 arrives as param5
    ep.handle_datagram(st.pack(WRITES["SET_MODE"]))      # custom_mode 3 as DO_SET_MODE param2
    cmd_int, set_mode = ep.calls["cmd"]
    assert (cmd_int.source, cmd_int.param2, cmd_int.param5) == ("COMMAND_INT", 3.0, 7.0)
    assert (set_mode.source, set_mode.command, set_mode.param1, set_mode.param2) == ("SET_MODE", 176, 1.0, 3.0)
    assert [(a.command, a.result) for a in _of(ep, "COMMAND_ACK")] == [(176, 0), (11, 0)]
    ep.handle_datagram(st.pack(WRITES["MISSION_COUNT"]))   # no mission storage: unsupported, not denied
    assert _of(ep, "MISSION_ACK")[-1].type == D.MAV_MISSION_UNSUPPORTED
    assert ep.stats["refused_unsupported"] == 1 and ep.stats["refused"] == 1


def test_read_only_requests_stay_unsigned(ep):
    st = Station()
    ep.handle_datagram(st.pack(lambda t: t.param_request_read_encode(1, 1, b"LIMIT", -1)))
    ep.handle_datagram(st.pack(lambda t: t.mission_request_list_encode(1, 1, 0)))
    v, = _of(ep, "PARAM_VALUE")
    assert v.param_id == "LIMIT" and v.param_value == pytest.approx(1.75e-4, rel=1e-7) and v.param_index == 1
    assert _of(ep, "MISSION_COUNT")[0].count == 0
    assert ep.stats["refused"] == 0


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, -1e-3, 10.5, 1e38])
def test_out_of_range_parameter_is_refused_naming_it_and_its_range(ep, value):
    ep.handle_datagram(Station(KEY).pack(lambda t: t.param_set_encode(1, 1, b"GAIN", value, 9)))
    assert ep.params.get("GAIN") == 2.0 and ep.calls["param"] == []
    assert ep.stats["param_set_range"] == 1 and ep.stats["refused_range"] == 1
    assert _of(ep, "PARAM_ERROR")[0].error == D.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    text = "".join(m.text for m in _of(ep, "STATUSTEXT"))
    assert "GAIN" in text and "[0, 10]" in text


def test_range_ends_are_accepted_as_real32(ep):
    """The wire carries REAL32: the float32 nearest the maximum 5.25e-4 is above it in
    float64 and must still be accepted."""
    st = Station(KEY)
    for v in (5.25e-4, 1e-9):
        ep.handle_datagram(st.pack(lambda t, v=v: t.param_set_encode(1, 1, b"LIMIT", v, 9)))
    assert [n for n, _ in ep.calls["param"]] == ["LIMIT", "LIMIT"] and ep.stats["refused"] == 0


def test_unknown_parameter_is_refused(ep):
    ep.handle_datagram(Station(KEY).pack(lambda t: t.param_set_encode(1, 1, b"NO_SUCH", 1.0, 9)))
    assert ep.stats["param_set_unknown"] == 1
    assert _of(ep, "PARAM_ERROR")[0].error == D.MAV_PARAM_ERROR_DOES_NOT_EXIST


def test_long_statustext_is_chunked(ep):
    text = "x" * 50 + "y" * 30
    ep.send_statustext(text)
    chunks = _of(ep, "STATUSTEXT")
    assert [c.chunk_seq for c in chunks] == [0, 1] and len({c.id for c in chunks}) == 1 and chunks[0].id != 0
    assert "".join(c.text for c in chunks) == text


def test_garbage_and_truncated_datagrams_are_counted_and_do_not_hide_the_next(ep):
    st = Station(KEY)
    good = st.pack(WRITES["COMMAND_LONG"])
    ep.handle_datagram(os.urandom(65_507))        # the largest UDP datagram, random
    ep.handle_datagram(b"\xfd" + bytes(300))      # a header promising more than it has
    ep.handle_datagram(good[:-7])                 # a signed packet cut short
    assert ep.calls["cmd"] == []
    ep.handle_datagram(good)
    assert len(ep.calls["cmd"]) == 1 and _of(ep, "COMMAND_ACK")[-1].result == D.MAV_RESULT_ACCEPTED
    assert ep.stats["bad_data"] >= 2 and ep.stats["truncated"] >= 1 and ep.stats["handler_error"] == 0


# ------------------------------------------------------------------ sockets

def _gcs_socket():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(3.0)
    return s


def test_outgoing_socket_binds_loopback_unless_asked():
    gcs = _gcs_socket()
    eps = []
    try:
        port = gcs.getsockname()[1]
        eps.append(MavlinkEndpoint(f"udpout:127.0.0.1:{port}", secret_key=KEY, heartbeat_period_s=0))
        eps.append(MavlinkEndpoint(f"udpout:127.0.0.1:{port}", secret_key=KEY, heartbeat_period_s=0,
                                   bind_address="0.0.0.0"))
        assert eps[0].local_address()[0] == "127.0.0.1"
        assert eps[1].local_address()[0] == "0.0.0.0"
        assert "127.0.0.1" in eps[0].describe() and "system 1" in eps[0].describe()
    finally:
        for e in eps:
            e.close()
        gcs.close()


def test_garbage_datagram_then_signed_command_over_udp():
    """The case of issue 13: a 65 KB garbage datagram, then a valid signed command in
    the next datagram: the command is executed in the same poll."""
    gcs = _gcs_socket()
    ep = None
    try:
        ep = MavlinkEndpoint(f"udpout:127.0.0.1:{gcs.getsockname()[1]}", secret_key=KEY, heartbeat_period_s=0)
        calls = []
        ep.register_command(D.MAV_CMD_DO_SET_MODE, lambda c: calls.append(c) or D.MAV_RESULT_ACCEPTED)
        ep.send_heartbeat()
        _, fsw_addr = gcs.recvfrom(65535)     # the flight software's address, as a ground station learns it
        gcs.sendto(os.urandom(65_000), fsw_addr)
        gcs.sendto(Station(KEY).pack(WRITES["COMMAND_LONG"]), fsw_addr)
        deadline = time.monotonic() + 3.0
        while not calls and time.monotonic() < deadline:
            ep.poll()
            time.sleep(0.01)
        assert len(calls) == 1 and calls[0].param2 == 3.0
        assert ep.stats["bad_data"] >= 1 and ep.stats["cmd_accepted"] == 1
    finally:
        if ep is not None:
            ep.close()
        gcs.close()


def test_datagrams_from_another_address_are_dropped():
    gcs, other = _gcs_socket(), _gcs_socket()
    ep = None
    try:
        ep = MavlinkEndpoint(f"udpout:127.0.0.1:{gcs.getsockname()[1]}", secret_key=KEY, heartbeat_period_s=0)
        calls = []
        ep.register_command(D.MAV_CMD_DO_SET_MODE, lambda c: calls.append(c) or D.MAV_RESULT_ACCEPTED)
        ep.send_heartbeat()
        _, fsw_addr = gcs.recvfrom(65535)
        other.sendto(Station(KEY).pack(WRITES["COMMAND_LONG"]), fsw_addr)
        deadline = time.monotonic() + 2.0
        while ep.stats["foreign_source"] == 0 and time.monotonic() < deadline:
            ep.poll()
            time.sleep(0.01)
        assert calls == [] and ep.stats["foreign_source"] == 1
    finally:
        if ep is not None:
            ep.close()
        gcs.close()
        other.close()


# ------------------------------------------------------------------ keys and URLs

def test_passphrase_derivation_is_mavproxys():
    """MAVProxy: key = SHA-256(passphrase.encode('ascii')); FIPS 180-2 B.1: SHA-256("abc")."""
    assert key_from_passphrase("abc") == bytes.fromhex(
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad")


def test_private_file_is_created_0600_and_never_reused(tmp_path):
    old = os.umask(0)   # even with a permissive umask
    try:
        path = write_private_file(tmp_path / "k", "secret\n")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    with pytest.raises(FileExistsError):
        write_private_file(path, "other\n")


def test_key_files_readable_by_others_are_refused(tmp_path):
    key_file = write_private_file(tmp_path / "key.hex", KEY.hex() + "\n")
    assert load_signing_key(key_file) == KEY
    phrase = write_private_file(tmp_path / "phrase", "ground-link-test\n")
    assert load_signing_key(phrase, passphrase=True) == KEY
    os.chmod(key_file, 0o644)
    with pytest.raises(SigningKeyError, match=r"mode 0644.*chmod 600"):
        load_signing_key(key_file)
    bad = write_private_file(tmp_path / "short.hex", "abcd\n")
    with pytest.raises(SigningKeyError, match="64 hex digits"):
        load_signing_key(bad)
    with pytest.raises(SigningKeyError, match="cannot open"):
        load_signing_key(tmp_path / "missing")


@pytest.mark.parametrize("url", ["udp:127.0.0.1:99999", "udp:garbage", "udpout::14550", "bogus:1.2.3.4:5", ""])
def test_bad_mavlink_urls_are_refused_with_the_expected_form(url):
    with pytest.raises(ValueError, match="expected"):
        parse_mavlink_url(url)


def test_good_mavlink_urls():
    assert parse_mavlink_url("udp:127.0.0.1:14550").scheme == "udpin"
    assert parse_mavlink_url("udpout:localhost:14560").port == 14560
    assert parse_mavlink_url("/dev/ttyUSB0,57600").scheme == "serial"
