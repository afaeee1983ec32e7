"""Bus fuzzing figures: random input against the CAN decoders, both lockstep ends and the flight software.

``run(n_inputs, seed)`` sends ``n_inputs`` random inputs to each class and returns,
per class, the inputs tried, those refused, exceptions that escaped (must be 0),
flight-software crashes (must be 0) and cycles that ended with a non-finite
estimate (must be 0), plus the class's own book-keeping:

- ``decoder``: random frames (a DBC id or any 11- or 29-bit id, 0..64 bytes,
  remote/FD flags) into ``CanCodec.decode``; refused = returned None; every
  decoded value must lie inside its DBC limits (``values_outside_dbc``).
- ``lockstep``: half the inputs to the flight software's end (the plant's ticks
  with losses and duplicates, interleaved with foreign SYNCs, TICK_ENDs, frames on
  its own ids and garbage), half to the plant's end (an answering flight software
  with losses and late answers, and foreign commands, TICK_ACKs, SYNCs and
  garbage); refused = contract violations + malformed frames; ``unbooked`` = frames
  received that no fate counter took (must be 0).
- ``fsw_flood``: a clean quick-start run (600 ticks of real sensor frames) replayed
  into fresh flight software with random payloads on the plant's ids (single frames
  and whole GPS / IMU / CSS groups) inserted; inputs = random frames; refused =
  frames the input guard refused (by reason in ``refused_by_reason``) plus those
  the decoder dropped; ``software_errors`` must be 0.

``python -m benchmarks.fuzz_can [N]`` prints the figures as JSON (N = 100000 by default).
"""
from __future__ import annotations

import json
import math
import random
import sys
import time
from collections import Counter, deque

import can
import numpy as np

TICK_US = 100_000
CLIENT_FATES = ("malformed", "syncs", "duplicate_syncs", "syncs_flooded", "syncs_conflicting",
                "duplicate_syncs_open", "syncs_out_of_order", "orphan_tick_ends", "ticks", "own_id_frames", "frames")
SERVER_FATES = ("malformed", "commands_received", "duplicate_commands", "commands_repeated", "late_frames",
                "acked", "acks_refused", "own_id_frames", "other_frames")


class _Pipe:
    """A scripted FramePipe: frames sent go to `respond`, whose frames queue for recv."""

    def __init__(self, codec, respond=lambda d: []):
        self.codec, self.respond = codec, respond
        self.inbox: deque = deque()
        self.received = 0

    def send(self, frames):
        for f in frames:
            self.inbox.extend(self.respond(self.codec.decode(f)))

    def recv(self, timeout=0.0):
        if self.inbox:
            self.received += 1
            return self.inbox.popleft()
        return None


def _blank(n: int, template: dict) -> dict:
    return {"inputs": n, "rejected": 0, "exceptions_escaped": 0, "fsw_crashes": 0, "nonfinite_state": 0,
            **template}


def fuzz_decoder(n: int, seed: int) -> dict:
    from protocols.can_codec import CanCodec
    codec = CanCodec()
    rng = random.Random(seed)
    ids = sorted(codec.names_by_id)
    limits = {m: {s.name: (s.raw_min, s.raw_max) for s in spec.signals} for m, spec in codec.messages.items()}
    out = _blank(n, {"values_outside_dbc": 0})
    for _ in range(n):
        kind = rng.random()
        ext = kind >= 0.75
        arb = rng.choice(ids) if kind < 0.5 else rng.randrange(1 << (29 if ext else 11))
        size = 8 if rng.random() < 0.5 else rng.randrange(65)
        fd = rng.random() < 0.1
        msg = can.Message(arbitration_id=arb, data=rng.randbytes(size), is_extended_id=ext,
                          is_remote_frame=not fd and rng.random() < 0.05, is_fd=fd)
        try:
            d = codec.decode(msg)
        except Exception:  # noqa: BLE001 - the figure: must stay 0
            out["exceptions_escaped"] += 1
            continue
        if d is None:
            out["rejected"] += 1
            continue
        for k, v in d.signals.items():
            lo, hi = limits[d.name][k]
            if not lo <= v <= hi:
                out["values_outside_dbc"] += 1
    out["drop_reasons"] = {k: v for k, v in codec.stats.items() if k != "decoded"}
    return out


def _ticks(codec, k, t_us=None):
    t_us = k * TICK_US if t_us is None else t_us
    return [codec.encode("SYNC", {"t_us": t_us, "tick_mod": k % 65536}),
            codec.encode("TICK_END", {"tick_mod": k % 65536, "n_frames": 0, "t_lo_us": t_us % (1 << 32)})]


def _foreign(codec, rng, ids, t8=None, t_us=None):
    """One frame a third node might put on the bus."""
    tick = rng.randrange(65536)
    t8 = rng.randrange(256) if t8 is None or rng.random() < 0.5 else t8
    t_us = rng.choice([tick * TICK_US, rng.randrange(1 << 48)]) if t_us is None or rng.random() < 0.5 else t_us
    c = rng.randrange(6)
    if c == 0:
        return codec.encode("SYNC", {"t_us": t_us, "tick_mod": tick})
    if c == 1:
        return codec.encode("TICK_END", {"tick_mod": tick, "n_frames": rng.randrange(256), "t_lo_us": t_us % (1 << 32)})
    if c == 2:
        return codec.encode("TICK_ACK", {"t_us": t_us, "fsw_mode": 0, "degraded": 0, "n_cmds": rng.randrange(4)})
    if c == 3:
        return codec.encode("WHEEL_SPEED_CMD_0", {"speed_0": 12000, "speed_1": 0, "speed_2": 0, "tick_mod": t8,
                                                  "enable_mask": 7})
    if c == 4:
        return codec.encode("MAG", {"bx": rng.randrange(-30000, 30000), "by": 0, "bz": 0, "epoch_mod": t8, "seq": 0,
                                    "valid": 1, "saturated": 0, "fault": 0})
    return can.Message(arbitration_id=rng.choice(ids), data=rng.randbytes(rng.randrange(9)), is_extended_id=False)


def _fuzz_client(n: int, rng, codec, out: Counter) -> None:
    from protocols.lockstep import LockstepClient
    ids = sorted(codec.names_by_id)
    pipe = _Pipe(codec)
    last = []
    client = LockstepClient(pipe, codec, lambda ti: last.append(ti.t_us) or [])
    k = fed = 0
    while fed < n:
        r = rng.random()
        if r < 0.45:
            frames = _ticks(codec, k)
            k += 1
            if rng.random() < 0.05:
                frames = frames[rng.randrange(2):][:1]    # SYNC or TICK_END lost
        elif r < 0.5:
            frames = _ticks(codec, max(k - 1, 0))[:1]      # a resent SYNC
        else:
            frames = [_foreign(codec, rng, ids)]
        fed += len(frames)
        pipe.inbox.extend(frames)
        try:
            while pipe.inbox:
                client.poll(0.0)
        except Exception:  # noqa: BLE001 - the figure: must stay 0
            out["exceptions_escaped"] += 1
            pipe.inbox.clear()
    st = client.stats
    out["inputs"] += fed
    out["rejected"] += st["contract_violations"] + st["malformed"]
    out["contract_violations"] += st["contract_violations"]
    out["unbooked"] += pipe.received - sum(st[key] for key in CLIENT_FATES)
    out["out_of_order_cycles"] += sum(1 for a, b in zip(last, last[1:]) if b <= a)
    out["fsw_ticks"] += st["ticks"]


def _fuzz_server(n: int, rng, codec, out: Counter) -> None:
    from protocols.lockstep import LockstepServer
    ids = sorted(codec.names_by_id)
    answers: dict = {}
    late: list = []

    def fsw(d):
        nonlocal late
        if d is None or d.name != "SYNC":
            return []
        t8, t_us = d.signals["tick_mod"] % 256, d.signals["t_us"]
        if t_us not in answers:
            cmds = [codec.encode("WHEEL_TORQUE_CMD_0", {"torque_0": rng.randrange(-999, 999), "torque_1": 0,
                                                        "torque_2": 0, "tick_mod": t8, "enable_mask": 7})]
            answers.clear()
            answers[t_us] = cmds + [codec.encode("TICK_ACK", {"t_us": t_us, "fsw_mode": 0, "degraded": 0,
                                                              "n_cmds": len(cmds)})]
        frames, late = late, []
        answer = [f for f in answers[t_us] if rng.random() > 0.05]
        if rng.random() < 0.05:
            late = answer
        else:
            frames += answer
        for _ in range(rng.randrange(4)):
            frames.insert(rng.randrange(len(frames) + 1), _foreign(codec, rng, ids, t8, t_us))
        return frames

    pipe = _Pipe(codec, fsw)
    server = LockstepServer(pipe, codec, tick_us=TICK_US, timeout_s=0.001, max_retries=3)
    k = 0
    while pipe.received < n:
        try:
            server.step(k, k * TICK_US)
        except Exception:  # noqa: BLE001 - the figure: must stay 0
            out["exceptions_escaped"] += 1
        k += 1
    st = server.stats
    out["inputs"] += pipe.received
    out["rejected"] += st["contract_violations"] + st["malformed"]
    out["contract_violations"] += st["contract_violations"]
    out["unbooked"] += pipe.received - sum(st[key] for key in SERVER_FATES)
    out["plant_ticks"] += k
    out["plant_acked"] += st["acked"]


def fuzz_lockstep(n: int, seed: int) -> dict:
    from protocols.can_codec import CanCodec
    codec = CanCodec()
    rng = random.Random(seed)
    c: Counter = Counter()
    _fuzz_client(n // 2, rng, codec, c)
    _fuzz_server(n - n // 2, rng, codec, c)
    out = _blank(0, {})
    out.update({k: int(v) for k, v in c.items()})
    out.setdefault("unbooked", 0)
    return out


def fuzz_fsw_flood(n: int, seed: int, n_ticks: int = 600, per_cycle: int = 50) -> dict:
    from benchmarks.bench_fsw_cycle import _frames
    from firmware_sim.core import FlightSoftware
    cfg, codec, ticks = _frames(n_ticks)
    rng = np.random.default_rng(seed)
    plant_ids = sorted(codec.ids_sent_by("PLANT") - {codec.ids["SYNC"], codec.ids["TICK_END"]})
    groups = (("GPS_TIME", "GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ"), ("GYRO", "ACCEL"), ("CSS_A", "CSS_B"))
    out = _blank(0, {"cycles": 0, "runs": 0, "dropped_by_decoder": 0, "estimator_faults": 0, "software_errors": 0})
    refused: Counter = Counter()
    injected = 0
    while injected < n:
        fsw = FlightSoftware(cfg, codec)
        out["runs"] += 1
        for t_us, k, frames in ticks:
            if injected >= n:
                break
            frames = list(frames)
            budget = min(per_cycle, n - injected)
            while budget > 0:
                names = groups[int(rng.integers(3))] if rng.random() < 0.3 else \
                    (codec.names_by_id[int(rng.choice(plant_ids))],)
                names = names[:budget]
                pos = int(rng.integers(len(frames) + 1))
                for name in names:
                    d = codec.decode_payload(codec.ids[name], rng.bytes(8))
                    if d is None:
                        out["dropped_by_decoder"] += 1
                    else:
                        frames.insert(pos, d)
                        pos += 1
                budget -= len(names)
                injected += len(names)
            try:
                fsw.cycle(t_us, k % 65536, frames)
            except Exception:  # noqa: BLE001 - the figure: must stay 0
                out["fsw_crashes"] += 1
                fsw = FlightSoftware(cfg, codec)
            out["cycles"] += 1
            states = [s for s in ((fsw.ekf.x, fsw.ekf.P) if fsw.ekf else ()) + ((fsw.att.q_ib, fsw.att.P)
                                                                                  if fsw.att else ())]
            if not all(np.isfinite(s).all() for s in states):
                out["nonfinite_state"] += 1
        refused.update(fsw.rejected)
        out["estimator_faults"] += fsw.counters["estimator_faults"]
        out["software_errors"] += fsw.counters["software_errors"]
    out["inputs"] = injected
    out["rejected"] = sum(refused.values()) + out["dropped_by_decoder"]
    out["refused_by_reason"] = dict(refused.most_common())
    out["exceptions_escaped"] = out["fsw_crashes"]
    return out


def run(n_inputs: int, seed: int = 0) -> dict:
    """Figures per class: decoder, lockstep, fsw_flood (see the module docstring)."""
    res = {}
    for name, fn in (("decoder", fuzz_decoder), ("lockstep", fuzz_lockstep), ("fsw_flood", fuzz_fsw_flood)):
        t0 = time.perf_counter()
        res[name] = fn(n_inputs, seed)
        res[name]["wall_s"] = round(time.perf_counter() - t0, 2)
    return res


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    print(json.dumps(run(n), indent=2, sort_keys=True))
