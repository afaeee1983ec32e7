"""Two and three processes on one CAN bus: python-can-remote here, SocketCAN vcan0 where present.

Every remote test runs twice: on python-can-remote's own server and on
protocols.can_hub (same protocol, faster relay).

References: the lockstep rule and default traffic of docs/interface.md; the
python-can-remote server (can_remote/server.py) gives each client its own
``virtual`` bus on one channel, so frames of one client reach every other
client in order, and not the sender itself (``receive_own_messages=False``);
a receiver that knows nothing but ``protocols/cubesat.dbc`` (plain python-can +
cantools.database.load_file) must decode every frame.  Expected counts are the
exact bookkeeping of the default schedule (protocols/traffic.py).
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from protocols.can_codec import DBC_PATH, CanCodec
from protocols.traffic import due_at
from protocols.transport import RemoteServer, best_transport, open_bus, vcan_available

pytestmark = pytest.mark.bus
ROOT = Path(__file__).resolve().parents[2]
CODEC = CanCodec()
N_TICKS = 200
VCAN_REASON = "vcan0 is not available here. " + best_transport()[1]


@pytest.fixture(params=["can_remote", "hub"])
def remote_server(request):
    """python-can-remote's own server, and protocols.can_hub speaking the same protocol."""
    srv = RemoteServer(start_timeout_s=15, impl=request.param)
    try:
        srv.start()
        yield srv
    finally:
        srv.stop()


def _popen(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def _end(proc, timeout=10):
    """Wait for a process, killing it if it overruns; returns its output."""
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate(timeout=5)
    return out.decode(), err.decode()


def _wait_file(path, proc, timeout=20):
    deadline = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"peer did not become ready: {_end(proc, 1)}")
        time.sleep(0.05)


# A third process that knows nothing but the DBC file: plain python-can + cantools.
LISTENER = r'''
import json, sys, can, cantools
spec, dbc, n_expected = sys.argv[1], sys.argv[2], int(sys.argv[3])
db = cantools.database.load_file(dbc)
bus = can.Bus(interface=spec.split(":", 1)[0], channel=spec.split(":", 1)[1])
open(sys.argv[4], "w").write("ready")
names, bad = [], 0
try:
    while len(names) + bad < n_expected:
        m = bus.recv(10.0)
        if m is None:
            break
        try:
            db.decode_message(m.arbitration_id, m.data)
            names.append(db.get_message_by_frame_id(m.arbitration_id).name)
        except Exception:
            bad += 1
finally:
    bus.shutdown()
print(json.dumps({"names": names, "bad": bad}))
'''


def expected_names(n_ticks):
    """Per tick: SYNC, (BENCH_CONFIG, BENCH_EPOCH at t = 0 s, 10 s, ...), plant samples,
    TICK_END, then the fsw's command frames and TICK_ACK (no loss)."""
    out = []
    for k in range(n_ticks):
        out.append("SYNC")
        if k % 100 == 0:   # every 10 s of sim time at 10 Hz
            out += ["BENCH_CONFIG", "BENCH_EPOCH"]
        out += due_at(k, "PLANT", CODEC)
        out.append("TICK_END")
        out += [n for n in due_at(k, "FSW", CODEC) if "tick_mod" in CODEC.signal_names(n)]
        out.append("TICK_ACK")
    return out


def _exchange(spec, tmp_path, n_ticks=N_TICKS, fd_pack=False, loss=0.0, listener=False):
    extra = ["--fd-pack"] if fd_pack else []
    procs = []
    try:
        lst = None
        if listener:
            lst_ready = tmp_path / "listener.ready"
            n = len(expected_names(n_ticks))
            lst = _popen(["-c", LISTENER, spec.replace("remote:", "remote:ws://", 1) + "/"
                          if spec.startswith("remote:") else spec, str(DBC_PATH), str(n), str(lst_ready)])
            procs.append(lst)
            _wait_file(lst_ready, lst)
        ready = tmp_path / "fsw.ready"
        fsw = _popen(["-m", "protocols.loopback", "fsw", "--spec", spec, "--ticks", str(n_ticks),
                      "--loss", str(loss), "--ready-file", str(ready), "--out", str(tmp_path / "fsw.json"), *extra])
        procs.append(fsw)
        _wait_file(ready, fsw)
        plant = _popen(["-m", "protocols.loopback", "plant", "--spec", spec, "--ticks", str(n_ticks),
                        "--loss", str(loss), "--timeout-s", "0.05" if loss else "0.5",
                        "--out", str(tmp_path / "plant.json"), *extra])
        procs.append(plant)
        out_p = _end(plant, 60)
        out_f = _end(fsw, 30)
        assert plant.returncode == 0, out_p
        assert fsw.returncode == 0, out_f
        res = (json.loads((tmp_path / "plant.json").read_text()),
               json.loads((tmp_path / "fsw.json").read_text()))
        if lst is not None:
            out_l, err_l = _end(lst, 30)
            res = res + (json.loads(out_l.strip().splitlines()[-1]),)
        return res
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(5)


def _check_lossless(plant, fsw, n_ticks=N_TICKS):
    # every frame received, in order: the digests of what one side sent and the
    # other received are equal (SHA-256 over id + payload, in arrival order)
    assert plant["sent"] == fsw["received"]
    assert fsw["sent"] == plant["received"]
    names = expected_names(n_ticks)
    n_plant = sum(1 for n in names if "PLANT" in CODEC.messages[n].senders)
    assert plant["sent"]["count"] == n_plant
    assert fsw["sent"]["count"] == len(names) - n_plant
    assert plant["acked"] == n_ticks and plant["stats"].get("retries", 0) == 0
    assert fsw["ticks"] == n_ticks and fsw["in_order"]
    assert fsw["stats"].get("sample_frames_lost", 0) == 0
    # no own echo on these transports
    assert plant["pipe"].get("own_echo", 0) == 0 and fsw["pipe"].get("own_echo", 0) == 0


def test_remote_two_processes_full_traffic_and_dbc_only_listener(remote_server, tmp_path):
    """Plant and fsw processes exchange the default traffic for 200 ticks over
    python-can-remote: every frame arrives, in order; a third process with only
    the DBC decodes every frame on the bus, in the expected order."""
    plant, fsw, listener = _exchange(remote_server.spec, tmp_path, listener=True)
    _check_lossless(plant, fsw)
    assert listener["bad"] == 0
    assert listener["names"] == expected_names(N_TICKS)


def test_remote_two_processes_fd_packed(remote_server, tmp_path):
    """Same exchange with CAN FD packing on: the unpacked frames are identical."""
    plant, fsw = _exchange(remote_server.spec, tmp_path, fd_pack=True)
    _check_lossless(plant, fsw)
    # 6 classic frames per FD frame: far fewer bus writes than frames
    assert plant["pipe"]["bus_writes"] < plant["pipe"]["sent"] / 2


def test_remote_lockstep_survives_5pct_sync_and_ack_loss(remote_server, tmp_path):
    """5 % of SYNC (plant side) and TICK_ACK (fsw side) dropped over python-can-remote:
    all ticks acked, the fsw steps once per tick, every drop accounted as a failed attempt."""
    plant, fsw = _exchange(remote_server.spec, tmp_path, n_ticks=200, loss=0.05)
    drops = plant["loss"]["dropped"] + fsw["loss"]["dropped"]
    assert drops > 5
    assert plant["acked"] == 200 and plant["stats"].get("timeouts", 0) == 0
    assert fsw["ticks"] == 200 and fsw["in_order"]
    failed = plant["stats"].get("retries", 0)
    assert drops <= failed <= drops + plant["stats"].get("stale_acks", 0)
    assert fsw["stats"]["duplicate_syncs"] >= fsw["loss"]["dropped"]


def test_remote_client_does_not_receive_its_own_frames(remote_server):
    """Measured python-can-remote behaviour: a sender gets no echo; a peer gets 500 of 500
    in order; an unmodified can_remote.RemoteBus client (interface='remote') interoperates."""
    import can
    plain = can.Bus(interface="remote", channel=f"ws://127.0.0.1:{remote_server.port}/")
    try:
        a, b = open_bus(remote_server.spec), open_bus(remote_server.spec)
    except Exception:
        plain.shutdown()
        raise
    try:
        plain.send(CODEC.encode("SYNC", {"t_us": 77, "tick_mod": 77}))
        assert CODEC.decode(a.recv(5.0)).signals["t_us"] == 77
        assert CODEC.decode(b.recv(5.0)).signals["t_us"] == 77
        frames = [CODEC.encode("SYNC", {"t_us": i, "tick_mod": i}) for i in range(500)]
        a.send_batch(frames[:250])
        for f in frames[250:]:
            a.send(f)
        got = []
        while len(got) < 500 and (m := b.recv(5.0)) is not None:
            got.append(CODEC.decode(m).signals["t_us"])
        assert got == list(range(500))
        assert a.recv(0.3) is None
        plain_got = [plain.recv(5.0) for _ in range(500)]
        assert [CODEC.decode(m).signals["t_us"] for m in plain_got] == list(range(500))
        assert plain.recv(0.2) is None   # nothing from its own frame either
    finally:
        a.shutdown(); b.shutdown(); plain.shutdown()


def test_remote_bursts_across_tcp_segments_keep_every_frame_and_flag(remote_server):
    """One 3000-frame batch (classic, extended-id, CAN FD 64-byte with bit-rate switch)
    spans many TCP segments: a FastRemoteBus reader (one recv per burst, frames parsed
    from a buffer across segment boundaries) and python-can-remote's own RemoteBus
    client (the reference decoder of the protocol) get the same 3000 frames, in
    order, with the same ids, payloads and flags."""
    import can
    plain = can.Bus(interface="remote", channel=f"ws://127.0.0.1:{remote_server.port}/")
    try:
        a, b = open_bus(remote_server.spec), open_bus(remote_server.spec)
    except Exception:
        plain.shutdown()
        raise
    try:
        frames = []
        for i in range(3000):
            kind = i % 3
            if kind == 0:
                frames.append(can.Message(arbitration_id=i % 0x800, data=i.to_bytes(8, "little"),
                                          is_extended_id=False))
            elif kind == 1:
                frames.append(can.Message(arbitration_id=0x1ABC0000 + i, data=bytes([i % 256] * 3),
                                          is_extended_id=True))
            else:
                frames.append(can.Message(arbitration_id=0x00F, data=bytes(range(64)), is_fd=True,
                                          bitrate_switch=True, is_extended_id=False))

        def key(m):
            return (m.arbitration_id, bytes(m.data), m.is_extended_id, m.is_fd, m.bitrate_switch)

        a.send_batch(frames)
        got = []
        while len(got) < len(frames):
            burst = b.recv_batch(5.0)
            assert burst, f"stalled after {len(got)} frames"
            got += burst
        assert [key(m) for m in got] == [key(m) for m in frames]
        plain_got = [plain.recv(5.0) for _ in frames]
        assert [key(m) for m in plain_got] == [key(m) for m in frames]
        assert b.recv_batch(0.2) == [] and a.recv(0.05) is None
    finally:
        a.shutdown(); b.shutdown(); plain.shutdown()


@pytest.mark.skipif(not vcan_available("vcan0"), reason=VCAN_REASON)
def test_socketcan_two_processes_full_traffic_and_dbc_only_listener(tmp_path):
    """The same exchange over SocketCAN vcan0 (kernel CAN stack)."""
    plant, fsw, listener = _exchange("socketcan:vcan0", tmp_path, listener=True)
    _check_lossless(plant, fsw)
    assert listener["bad"] == 0 and listener["names"] == expected_names(N_TICKS)


@pytest.mark.skipif(not vcan_available("vcan0"), reason=VCAN_REASON)
def test_socketcan_lockstep_survives_5pct_loss(tmp_path):
    plant, fsw = _exchange("socketcan:vcan0", tmp_path, n_ticks=200, loss=0.05)
    drops = plant["loss"]["dropped"] + fsw["loss"]["dropped"]
    assert plant["acked"] == 200 and fsw["ticks"] == 200 and fsw["in_order"]
    assert drops <= plant["stats"].get("retries", 0) <= drops + plant["stats"].get("stale_acks", 0)
