"""Unit tests of transport selection and the frame pipe (protocols/transport.py).

References: python-can's interface/channel configuration (python-can 4.6
docs, "Bus" and "Virtual" interface pages); python-can-remote's URL form
``ws://HOST:PORT/`` (can_remote/client.py); Linux SocketCAN needs
``socket.AF_CAN`` and an interface under /sys/class/net (kernel
Documentation/networking/can.rst).
"""
import socket

import can
import pytest

from protocols.can_codec import CanCodec
from protocols.transport import (FramePipe, best_transport, open_bus, parse_spec, vcan_available)

CODEC = CanCodec()


@pytest.mark.parametrize("spec, expected", [
    ("virtual", {"interface": "virtual", "channel": "cubesat"}),
    ("virtual:bench7", {"interface": "virtual", "channel": "bench7"}),
    ("remote", {"interface": "remote", "channel": "ws://127.0.0.1:54701/"}),
    ("remote:127.0.0.1:6000", {"interface": "remote", "channel": "ws://127.0.0.1:6000/"}),
    ("remote:6001", {"interface": "remote", "channel": "ws://127.0.0.1:6001/"}),
    ("remote:ws://127.0.0.1:7/", {"interface": "remote", "channel": "ws://127.0.0.1:7/"}),
    ("socketcan:vcan0", {"interface": "socketcan", "channel": "vcan0"}),
    ("udp_multicast:239.74.163.2", {"interface": "udp_multicast", "channel": "239.74.163.2"}),
    ("pcan:PCAN_USBBUS1", {"interface": "pcan", "channel": "PCAN_USBBUS1"}),
    ({"interface": "kvaser", "channel": 0, "bitrate": 1000000},
     {"interface": "kvaser", "channel": 0, "bitrate": 1000000}),
    ({"spec": "virtual:x", "receive_own_messages": True},
     {"interface": "virtual", "channel": "x", "receive_own_messages": True}),
])
def test_parse_spec(spec, expected):
    assert parse_spec(spec) == expected


def test_parse_spec_rejects_missing_channel():
    with pytest.raises(ValueError):
        parse_spec("pcan")


def test_vcan_and_best_transport_agree_with_the_kernel():
    """On a kernel without SocketCAN both say so; with vcan0 up, socketcan is chosen."""
    spec, reason = best_transport()
    if vcan_available("vcan0"):
        assert spec == "socketcan:vcan0"
    else:
        assert spec == "remote:127.0.0.1:54701"
        assert "python-can-remote" in reason and reason[0].isupper()
        if getattr(socket, "AF_CAN", None) is None:
            assert "AF_CAN" in reason
        else:
            try:
                socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
                assert "vcan0 does not exist" in reason
            except OSError:
                assert "kernel has no SocketCAN support" in reason
    assert vcan_available("no_such_if0") is False


def test_pipe_drops_own_echo_and_counts_it():
    """A transport that echoes (virtual with receive_own_messages, like udp_multicast):
    the node's own ids are ignored, the peer's frames pass, in order."""
    a = open_bus("virtual:pipe-echo", receive_own_messages=True)
    b = open_bus("virtual:pipe-echo")
    try:
        pipe = FramePipe(a, CODEC.ids_sent_by("PLANT"))
        sync = CODEC.encode("SYNC", {"t_us": 1, "tick_mod": 1})
        ack = CODEC.encode("TICK_ACK", {"t_us": 1, "fsw_mode": 0, "degraded": 0, "n_cmds": 0})
        pipe.send([sync])
        b.send(ack)
        got = pipe.recv(0.5)
        assert got.arbitration_id == 0x011
        assert pipe.recv(0.05) is None
        assert pipe.stats["own_echo"] == 1 and pipe.stats["received"] == 1
    finally:
        a.shutdown(); b.shutdown()


def test_pipe_fd_packing_end_to_end_on_virtual():
    """A 14-frame batch with fd_pack goes out as 3 FD frames and arrives as the 14 frames."""
    a, b = open_bus("virtual:pipe-fd"), open_bus("virtual:pipe-fd")
    try:
        tx, rx = FramePipe(a, fd_pack=True), FramePipe(b)
        frames = [CODEC.encode("SYNC", {"t_us": i, "tick_mod": i}) for i in range(14)]
        tx.send(frames)
        got = []
        while (m := rx.recv(0.2)) is not None:
            got.append(CODEC.decode(m).signals["t_us"])
        assert got == list(range(14))
        assert tx.stats["bus_writes"] == 3 and tx.stats["sent"] == 14
    finally:
        a.shutdown(); b.shutdown()


def test_open_pipe_selects_fd_packing_by_configuration():
    """{"spec": ..., "fd_pack": true} gives a packing pipe; a plain spec does not."""
    from protocols.transport import open_pipe
    p = open_pipe({"spec": "virtual:pipe-cfg", "fd_pack": True})
    q = open_pipe("virtual:pipe-cfg")
    try:
        assert p.fd_pack is True and q.fd_pack is False
        batch = [CODEC.encode("SYNC", {"t_us": 9, "tick_mod": 9})] * 3
        p.send(batch)
        m = q.bus.recv(0.5)
        assert m.is_fd and len(m.data) == 32   # 3 records x 10 bytes -> FD length 32
        p.send(batch)
        assert [q.recv(0.5).arbitration_id for _ in range(3)] == [0x010] * 3
    finally:
        p.bus.shutdown(); q.bus.shutdown()


def test_pipe_answers_packed_only_once_the_peer_packs():
    """fd_pack_like_peer: classic frames until the peer is seen sending CAN FD packs
    (docs/interface.md, "CAN FD packing": receivers always accept packed frames), then
    each multi-frame batch as one pack of records [u16 id | 8 bytes];
    a single frame stays classic.  The frames unpack to the ones sent, in order."""
    a, b = open_bus("virtual:pipe-like-peer"), open_bus("virtual:pipe-like-peer")
    try:
        plant, fsw = FramePipe(a, fd_pack=True), FramePipe(b, fd_pack_like_peer=True)
        answer = [CODEC.encode("MTQ_CMD", {"dipole_x": 1, "dipole_y": -2, "dipole_z": 3, "tick_mod": 4,
                                           "enable": 1}),
                  CODEC.encode("TICK_ACK", {"t_us": 5, "fsw_mode": 1, "degraded": 0, "n_cmds": 1})]
        fsw.send(answer)
        got = [a.recv(0.5) for _ in answer]
        assert [(m.arbitration_id, m.is_fd) for m in got] == [(0x085, False), (0x011, False)]
        assert fsw.peer_packs is False
        plant.send([CODEC.encode("SYNC", {"t_us": 5, "tick_mod": 5}),
                    CODEC.encode("TICK_END", {"tick_mod": 5, "n_frames": 0, "t_lo_us": 5})])
        assert [fsw.recv(0.5).arbitration_id for _ in range(2)] == [0x010, 0x014]
        assert fsw.peer_packs is True
        fsw.send(answer)
        packed = a.recv(0.5)
        # two 10-byte records fill the FD length 20 exactly: no end mark, no padding
        assert packed.is_fd and packed.arbitration_id == 0x00F and len(packed.data) == 20
        assert bytes(packed.data) == b"\x85\x00" + bytes(answer[0].data) + b"\x11\x00" + bytes(answer[1].data)
        assert a.recv(0.05) is None
        fsw.send(answer[1:])
        single = a.recv(0.5)
        assert not single.is_fd and single.arbitration_id == 0x011
        rx = FramePipe(a)
        fsw.send(answer)
        assert [(m.arbitration_id, bytes(m.data)) for m in (rx.recv(0.5), rx.recv(0.5))] == \
            [(f.arbitration_id, bytes(f.data)) for f in answer]
        assert fsw.stats["sent"] == 7 and fsw.stats["bus_writes"] == 5
    finally:
        a.shutdown(); b.shutdown()
