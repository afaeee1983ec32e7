"""Speed figures of the wire contract: codec cost per frame, CAN frame throughput and lockstep tick rate per transport.

``run()`` returns flat figures (unit in the name) for ``make bench-perf``:
the cost of encoding (raw signals to a ``can.Message``) and decoding (a frame
to a ``DecodedFrame``) one frame with the codec's compiled packers, and the same
through cantools's own per-frame encode/decode (what the codec did before), over
every message of the default traffic with random valid raw values;
frames/s one way between two processes over python-can-remote's server
("remote"), over protocols.can_hub ("hub", same client protocol) and over
SocketCAN vcan0 when present, and between two threads on python-can's
in-process virtual bus; lockstep ticks/s with the default traffic (two
processes, classic and CAN FD packed, with the relay's and the fsw's CPU per
tick; two threads over virtual); the worst-case bus load of the default traffic.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from protocols.can_codec import bus_load  # noqa: E402
from protocols.loopback import run_blast, run_fsw, run_plant  # noqa: E402
from protocols.traffic import DEFAULT_TRAFFIC, with_rate  # noqa: E402
from protocols.transport import RemoteServer, vcan_available  # noqa: E402

N_FRAMES = 20_000
N_TICKS = 2_000


def _peer(args, tmp):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "protocols.loopback", *args], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _cpu_s(pid: int | None) -> float:
    """User + system CPU seconds of a process (Linux /proc; NaN elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, TypeError):
        return float("nan")


def _two_process(spec: str, first: list, second: list, tmp: Path, timeout_s: float = 180.0,
                 watch_pid: int | None = None, cpu: dict | None = None):
    """Run peer ``first`` (waits for the other), then ``second``; optionally record
    CPU seconds used meanwhile by ``first`` and by process ``watch_pid``."""
    ready = tmp / "ready"
    if ready.exists():
        ready.unlink()
    a = _peer([*first, "--spec", spec, "--ready-file", str(ready), "--out", str(tmp / "a.json")], tmp)
    b = None
    try:
        t_end = time.monotonic() + 30
        while not ready.exists():
            if a.poll() is not None or time.monotonic() > t_end:
                raise RuntimeError("peer did not start")
            time.sleep(0.05)
        c0 = (_cpu_s(a.pid), _cpu_s(watch_pid))
        b = _peer([*second, "--spec", spec, "--out", str(tmp / "b.json")], tmp)
        c1 = c0
        while b.poll() is None:  # sample until the second peer ends
            c1 = (_cpu_s(a.pid), _cpu_s(watch_pid))
            time.sleep(0.02)
        b.wait(timeout_s)
        a.wait(timeout_s)
        if cpu is not None:
            cpu["first_s"], cpu["watched_s"] = c1[0] - c0[0], c1[1] - c0[1]
        return json.loads((tmp / "a.json").read_text()), json.loads((tmp / "b.json").read_text())
    finally:
        for p in (a, b):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(5)


def _fps(spec, tmp):
    rx, _ = _two_process(spec, ["rx", "--ticks", str(N_FRAMES)], ["tx", "--ticks", str(N_FRAMES)], tmp)
    return rx["frames_per_s"] if rx["in_order"] and rx["frames"] == N_FRAMES else float("nan")


def _tps(spec, tmp, fd=False, server_pid=None, cpu=None):
    extra = ["--fd-pack"] if fd else []
    _, plant = _two_process(spec, ["fsw", "--ticks", str(N_TICKS), *extra],
                            ["plant", "--ticks", str(N_TICKS), *extra], tmp,
                            watch_pid=server_pid, cpu=cpu)
    return plant["ticks_per_s"] if plant["acked"] == N_TICKS else float("nan")


def _virtual_pair(fn_a, fn_b):
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("a", fn_a()))
    th.start()
    time.sleep(0.2)
    out["b"] = fn_b()
    th.join(60)
    return out["a"], out["b"]


def _codec_us_per_frame(repeats: int = 5, n: int = 2000) -> dict:
    """Best of ``repeats`` (other load on a shared machine only slows a loop down)."""
    import timeit
    from types import MappingProxyType

    import can
    import cantools
    import numpy as np

    from protocols.can_codec import DBC_PATH, CanCodec, DecodedFrame
    from protocols.traffic import random_raw

    codec = CanCodec()
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    rng = np.random.default_rng(1)
    samples = [(name, random_raw(codec, name, rng)) for name in DEFAULT_TRAFFIC]
    frames = [codec.encode(name, raw) for name, raw in samples]
    by_name = {m.name: m for m in db.messages}
    by_id = {m.frame_id: m for m in db.messages}

    def cantools_encode():
        for name, raw in samples:
            m = by_name[name]
            can.Message(arbitration_id=m.frame_id, data=m.encode(raw, scaling=False, strict=False),
                        is_extended_id=False)

    def cantools_decode():
        for f in frames:
            m = by_id[f.arbitration_id]
            raw = m.decode(bytes(f.data), decode_choices=False, scaling=False)
            DecodedFrame(m.name, MappingProxyType(dict(raw)), m.frame_id, 0.0)

    def best(fn):
        return min(timeit.repeat(fn, number=n, repeat=repeats)) / n / len(samples) * 1e6

    return {"codec_encode_us_per_frame": best(lambda: [codec.encode(name, raw) for name, raw in samples]),
            "codec_decode_us_per_frame": best(lambda: [codec.decode(f) for f in frames]),
            "cantools_encode_us_per_frame": best(cantools_encode),
            "cantools_decode_us_per_frame": best(cantools_decode)}


def run() -> dict:
    res = _codec_us_per_frame()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        # python-can-remote's own server ("remote") and protocols.can_hub ("hub").
        for name, impl in (("remote", "can_remote"), ("hub", "hub")):
            with RemoteServer(impl=impl) as srv:
                res[f"can_fps_{name}"] = _fps(srv.spec, tmp)
                # Where the time goes: CPU per tick of the relay server and of the
                # fsw process (the plant's share is the rest of the wall time).
                for key, fd in ((name, False), (f"{name}_fd", True)):
                    cpu = {}
                    res[f"lockstep_tps_{key}"] = _tps(srv.spec, tmp, fd=fd, server_pid=srv.proc.pid, cpu=cpu)
                    res[f"lockstep_{key}_server_cpu_us_per_tick"] = 1e6 * cpu["watched_s"] / N_TICKS
                    res[f"lockstep_{key}_fsw_cpu_us_per_tick"] = 1e6 * cpu["first_s"] / N_TICKS
        if vcan_available("vcan0"):
            res["can_fps_socketcan"] = _fps("socketcan:vcan0", tmp)
            res["lockstep_tps_socketcan"] = _tps("socketcan:vcan0", tmp)
    # python-can's virtual bus exists inside one process: two threads.
    rx, _ = _virtual_pair(lambda: run_blast("virtual:bench-fps", "rx", N_FRAMES),
                          lambda: run_blast("virtual:bench-fps", "tx", N_FRAMES))
    res["can_fps_virtual"] = rx["frames_per_s"]
    _, plant = _virtual_pair(lambda: run_fsw("virtual:bench-ls", N_TICKS, idle_timeout_s=5),
                             lambda: run_plant("virtual:bench-ls", N_TICKS))
    res["lockstep_tps_virtual"] = plant["ticks_per_s"]
    res["can_bus_load_default_pct"] = 100.0 * bus_load(DEFAULT_TRAFFIC)
    res["can_bus_load_imu100hz_pct"] = 100.0 * bus_load(with_rate(DEFAULT_TRAFFIC, ["GYRO", "ACCEL"], 100.0))
    return res


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
