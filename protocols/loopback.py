"""Reference peers of the wire contract: a plant-side and a flight-software-side lockstep driver.

It owns two small programs that speak the contract with the default traffic
(``protocols.traffic.DEFAULT_TRAFFIC``, random valid raw values from a seeded
generator) over any transport spec: ``plant`` runs N lockstep ticks, ``fsw``
answers them with the default command frames.  Each records a digest of every
frame it sent and received, so two processes can prove that every frame
arrived, in order.  Integration tests, ``benchmarks/bench_protocols.py`` and
authors of foreign flight software (as a minimal working counterpart) use it:

    python -m protocols.loopback fsw   --spec remote:127.0.0.1:PORT --out fsw.json
    python -m protocols.loopback plant --spec remote:127.0.0.1:PORT --ticks 1000 --out plant.json

(``tx``/``rx`` roles: raw one-way throughput, ``--ticks`` = number of frames.)
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

import numpy as np

from protocols.can_codec import CanCodec
from protocols.lockstep import LockstepClient, LockstepServer, LossyBus
from protocols.traffic import DEFAULT_TICK_HZ, due_at, random_raw
from protocols.transport import FramePipe, open_bus


class _Digest:
    """Running SHA-256 over (id, payload) of frames, plus a count."""

    def __init__(self):
        self.h = hashlib.sha256()
        self.n = 0

    def add(self, arbitration_id: int, data: bytes) -> None:
        self.h.update(arbitration_id.to_bytes(2, "little") + bytes(data))
        self.n += 1

    def result(self) -> dict:
        return {"count": self.n, "sha256": self.h.hexdigest()}


class _RecordingPipe(FramePipe):
    """FramePipe that digests the classic frames it sends and delivers."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.sent_digest, self.recv_digest = _Digest(), _Digest()

    def send(self, frames):
        for f in frames:
            self.sent_digest.add(f.arbitration_id, f.data)
        super().send(frames)

    def recv(self, timeout=0.0):
        f = super().recv(timeout)
        if f is not None:
            self.recv_digest.add(f.arbitration_id, f.data)
        return f


def _bus(spec, drop_name, loss, rng, codec):
    bus = open_bus(spec)
    if loss > 0.0:
        bus = LossyBus(bus, [codec.ids[drop_name]], loss, rng)
    return bus


def run_plant(spec: str, n_ticks: int, seed: int = 0, loss: float = 0.0, fd_pack: bool = False,
              timeout_s: float = 0.2, max_retries: int = 10) -> dict:
    codec = CanCodec()
    r_traffic, r_loss = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    bus = _bus(spec, "SYNC", loss, r_loss, codec)
    pipe = _RecordingPipe(bus, codec.ids_sent_by("PLANT"), fd_pack=fd_pack)
    tick_us = int(round(1e6 / DEFAULT_TICK_HZ))
    server = LockstepServer(pipe, codec, tick_us=tick_us, timeout_s=timeout_s, max_retries=max_retries,
                            epoch_mjd_day=60676, run_id=seed % (1 << 24))
    # Pre-encode so the figure measures the link, not the random generator.
    plans = [[codec.encode(n, random_raw(codec, n, r_traffic)) for n in due_at(k, "PLANT", codec)]
             for k in range(n_ticks)]
    try:
        t0 = time.perf_counter()
        acked = 0
        for k in range(n_ticks):
            acked += server.step(k, k * tick_us, plans[k]).acked
        wall = time.perf_counter() - t0
    finally:
        bus.shutdown()
    return {"role": "plant", "ticks": n_ticks, "acked": acked, "wall_s": wall,
            "ticks_per_s": n_ticks / wall if wall > 0 else float("inf"),
            "stats": dict(server.stats), "pipe": dict(pipe.stats),
            "loss": dict((str(k), v) for k, v in getattr(bus, "stats", {}).items()),
            "sent": pipe.sent_digest.result(), "received": pipe.recv_digest.result()}


def run_fsw(spec: str, n_ticks: int, seed: int = 1, loss: float = 0.0, fd_pack: bool = False,
            idle_timeout_s: float = 10.0, ready_file: str | None = None) -> dict:
    codec = CanCodec()
    r_cmd, r_loss = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    bus = _bus(spec, "TICK_ACK", loss, r_loss, codec)
    pipe = _RecordingPipe(bus, codec.ids_sent_by("FSW"), fd_pack=fd_pack)
    ticks = []
    # A pool of pre-drawn command values keeps the cycle cost out of the link figures.
    names = [n for n in due_at(0, "FSW", codec) if "tick_mod" in codec.signal_names(n)]
    pool = [[(n, random_raw(codec, n, r_cmd)) for n in names] for _ in range(64)]

    def on_tick(ti):
        ticks.append(ti.tick_mod)
        return [codec.encode(n, {**raw, "tick_mod": ti.tick_mod % 256})
                for n, raw in pool[ti.tick_mod % 64]]

    client = LockstepClient(pipe, codec, on_tick)
    if ready_file:
        open(ready_file, "w").write("ready")
    try:
        last = time.monotonic()
        while len(ticks) < n_ticks and time.monotonic() - last < idle_timeout_s:
            if client.poll(0.05):
                last = time.monotonic()
        # Answer the plant's resends of the last tick if its ACK was lost.
        end = time.monotonic() + (1.0 if loss > 0 else 0.0)
        while time.monotonic() < end:
            client.poll(0.05)
    finally:
        bus.shutdown()
    return {"role": "fsw", "ticks": len(ticks), "in_order": ticks == [k % 65536 for k in range(len(ticks))],
            "stats": dict(client.stats), "pipe": dict(pipe.stats),
            "loss": dict((str(k), v) for k, v in getattr(bus, "stats", {}).items()),
            "sent": pipe.sent_digest.result(), "received": pipe.recv_digest.result()}


def run_blast(spec: str, role: str, n_frames: int, batch: int = 15,
              ready_file: str | None = None, timeout_s: float = 30.0) -> dict:
    """Raw throughput: ``tx`` sends n frames in batches, ``rx`` receives them and
    reports frames/s from first to last frame and whether all arrived in order."""
    codec = CanCodec()
    bus = open_bus(spec)
    pipe = FramePipe(bus)
    try:
        if role == "tx":
            frames = [codec.encode("SYNC", {"t_us": i, "tick_mod": i % 65536}) for i in range(n_frames)]
            t0 = time.perf_counter()
            for i in range(0, n_frames, batch):
                pipe.send(frames[i:i + batch])
            return {"role": "tx", "frames": n_frames, "wall_s": time.perf_counter() - t0}
        if ready_file:
            open(ready_file, "w").write("ready")
        got, t_first, t_last = [], None, None
        while len(got) < n_frames:
            m = pipe.recv(timeout_s if not got else 5.0)
            if m is None:
                break
            t_last = time.perf_counter()
            t_first = t_first or t_last
            got.append(int.from_bytes(bytes(m.data[:6]), "little"))
        wall = (t_last - t_first) if got else 0.0
        return {"role": "rx", "frames": len(got), "in_order": got == list(range(len(got))),
                "frames_per_s": (len(got) - 1) / wall if wall > 0 else 0.0}
    finally:
        bus.shutdown()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m protocols.loopback")
    ap.add_argument("role", choices=["plant", "fsw", "tx", "rx"])
    ap.add_argument("--spec", required=True)
    ap.add_argument("--ticks", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--fd-pack", action="store_true")
    ap.add_argument("--timeout-s", type=float, default=0.2, help="plant: wait for each TICK_ACK")
    ap.add_argument("--ready-file")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    if a.role in ("tx", "rx"):
        res = run_blast(a.spec, a.role, a.ticks, ready_file=a.ready_file)
    elif a.role == "plant":
        res = run_plant(a.spec, a.ticks, a.seed, a.loss, a.fd_pack, timeout_s=a.timeout_s)
    else:
        res = run_fsw(a.spec, a.ticks, a.seed + 1, a.loss, a.fd_pack, ready_file=a.ready_file)
    text = json.dumps(res)
    if a.out:
        open(a.out, "w").write(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
