"""Fuzzer of the flight software's MAVLink handlers: random and mutated datagrams,
signed and unsigned, through `MavlinkEndpoint.handle_datagram` and the bundled flight
software's parameter and command handlers (`firmware_sim.process.attach_mavlink`), with
flight-software cycles in between so that whatever was accepted is also flown.

`run(n_inputs, seed)` returns the figures: ``inputs``; each input classified once, by
what the endpoint's counters did: ``accepted`` (a write applied or queued), ``refused``
(a write refused and answered: unsigned, bad signature, replay, out of range, state),
``dropped`` (garbage, truncated: counted and dropped), ``ignored`` (read-only requests,
telemetry of other nodes, messages for other systems); ``exceptions_escaped`` (out of
``handle_datagram``: must be 0), ``handler_errors`` (caught inside the endpoint: a bug,
must be 0), ``crashes`` (a flight-software cycle that raised or left a non-finite state
or command: must be 0), ``cycles``, the refusal counts by reason, and the rate.
Inputs: valid messages of every kind the endpoint serves with extreme field values
(NaN, ±inf, ±REAL32 max, denormals, zero, range ends and just beyond, random), random
messages of the whole dialect, signed with the run's key, with a wrong key, unsigned
or replayed; bit flips, truncations, concatenations, random bytes up to a 65 507-byte
datagram. `python benchmarks/fuzz_mavlink.py -n 100000` prints them as JSON.
"""
from __future__ import annotations

import argparse
import json
import math
import random
import struct
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from firmware_sim import params as fsw_params  # noqa: E402
from firmware_sim.config import MODE_ID, FswConfig  # noqa: E402
from firmware_sim.core import FlightSoftware  # noqa: E402
from firmware_sim.orbit import ekf as orbit_ekf  # noqa: E402
from firmware_sim.process import MAV_CMD_BURN, MAV_CMD_DO_SET_MODE, attach_mavlink  # noqa: E402
from protocols.mavlink import cubesat as D  # noqa: E402
from protocols.mavlink_link import key_from_passphrase, signing_timestamp  # noqa: E402

KEY = key_from_passphrase("fuzz run key")
WRONG_KEY = key_from_passphrase("not the run key")
TICK_US = 100_000
CYCLE_EVERY = 20          # inputs between two flight-software cycles
RESET_EVERY = 5000        # inputs between two fresh flight softwares (a burn can block the next for days)
F32_MAX = 3.4028234663852886e38
EXTREMES = (0.0, -0.0, 1.0, -1.0, math.nan, math.inf, -math.inf, F32_MAX, -F32_MAX, 1.4e-45, 1.2e-38,
            1e-12, 1e12, 2.5, 7.0, 31010.0, 176.0)
ACCEPTED_KEYS = ("cmd_accepted", "param_set", "set_mode_accepted")
DROPPED_KEYS = ("bad_data", "truncated")


def _value(rng: random.Random, lo: float | None = None, hi: float | None = None) -> float:
    r = rng.random()
    if lo is not None and r < 0.3:
        end = rng.choice((lo, hi))
        return rng.choice((end, np.nextafter(end, math.inf), np.nextafter(end, -math.inf), end * 1.0001))
    if lo is not None and r < 0.5:
        return rng.uniform(lo, hi)
    if r < 0.8:
        return rng.choice(EXTREMES)
    return rng.choice((1, -1)) * 10.0 ** rng.uniform(-45, 38)


def _f32(x: float) -> float:
    """What a REAL32 field can carry (pymavlink packs with struct 'f')."""
    x = float(x)
    if math.isfinite(x) and abs(x) > F32_MAX:
        return math.copysign(math.inf, x)
    return struct.unpack("<f", struct.pack("<f", x))[0]


class Sender:
    """A ground station's packers: right key, wrong key, unsigned."""

    def __init__(self):
        self.tx = {}
        for name, key in (("signed", KEY), ("wrong", WRONG_KEY), ("unsigned", None)):
            t = D.MAVLink(None, srcSystem=255, srcComponent=190)
            if key is not None:
                t.signing.secret_key, t.signing.sign_outgoing = key, True
                t.signing.timestamp, t.signing.link_id = signing_timestamp(), 1
            self.tx[name] = t

    def pack(self, how: str, build) -> bytes:
        t = self.tx[how]
        if t.signing.secret_key is not None:
            # a ground station's clock: never behind the wall clock, so a stream the
            # endpoint meets anew (after a reset) is fresh however slow the machine
            t.signing.timestamp = max(t.signing.timestamp, signing_timestamp())
        return bytes(build(t).pack(t))


def _message_builders(rng: random.Random, ranges: dict):
    names = [p for p, _ in fsw_params.PARAMS]

    def param_set(t):
        name = rng.choice(names + ["NO_SUCH_PARAM", "", "X" * 16])
        lo, hi = ranges.get(name, (None, None))
        return t.param_set_encode(rng.choice((1, 1, 1, 0, 2)), rng.choice((1, 0)), name.encode(),
                                  _f32(_value(rng, lo, hi)), rng.randrange(0, 12))

    def command(t, cls="long"):
        cmd = rng.choice((MAV_CMD_BURN, MAV_CMD_BURN, MAV_CMD_DO_SET_MODE, MAV_CMD_DO_SET_MODE,
                          D.MAV_CMD_REQUEST_MESSAGE, rng.randrange(0, 65536)))
        limits = fsw_params.burn_field_ranges(FswConfig())
        if cmd == MAV_CMD_BURN and rng.random() < 0.5:   # plausible burns too, so some are flown
            p = [_value(rng, *limits["duration_s"]), _value(rng, *limits["thrust_N"]),
                 float(rng.randrange(-1, 5)), float(rng.randrange(-1, 4)), _value(rng, *limits["delay_s"])]
        elif cmd == MAV_CMD_DO_SET_MODE and rng.random() < 0.5:
            p = [1.0, float(rng.randrange(-1, 7)), 0.0, 0.0, 0.0]
        else:
            p = [_value(rng) for _ in range(5)]
        p = [_f32(v) for v in p] + [_f32(_value(rng)), _f32(_value(rng))]
        target = rng.choice((1, 1, 1, 0, 7))
        if cls == "int":
            x = rng.choice((0, 1, -1, 2**31 - 1, -2**31, int(p[4]) if math.isfinite(p[4]) and abs(p[4]) < 2**31 else 0))
            return t.command_int_encode(target, 1, 0, cmd, 0, 0, *p[:4], x, rng.randrange(-2**31, 2**31), p[6])
        return t.command_long_encode(target, 1, cmd, rng.randrange(0, 256), *p)

    return [
        param_set, param_set, param_set,
        command, command, command,
        lambda t: command(t, "int"),
        lambda t: t.set_mode_encode(1, rng.randrange(0, 256), rng.choice((0, 1, 2, 3, 4, 5, 2**32 - 1))),
        lambda t: t.param_request_list_encode(1, 1),
        lambda t: t.param_request_read_encode(1, 1, rng.choice(names).encode(), rng.randrange(-1, 40)),
        lambda t: t.param_ext_set_encode(1, 1, rng.choice(names).encode(), b"nan", rng.randrange(0, 12)),
        lambda t: t.mission_count_encode(1, 1, rng.randrange(0, 65536), rng.randrange(0, 256)),
        lambda t: t.mission_item_int_encode(1, 1, 0, 0, 16, 0, 1, *(_f32(_value(rng)) for _ in range(4)),
                                            rng.randrange(-2**31, 2**31), 0, _f32(_value(rng)), 0),
        lambda t: t.mission_clear_all_encode(1, 1, 0),
        lambda t: t.mission_request_list_encode(1, 1, 0),
        lambda t: t.heartbeat_encode(6, 8, 0, 0, 4),
        lambda t: _random_dialect_message(t, rng),
    ]


_ALL = sorted(D.mavlink_map.values(), key=lambda c: c.id)


def _random_dialect_message(t, rng: random.Random):
    """Any message of the dialect, every field random for its type."""
    cls = rng.choice(_ALL)
    args = []
    for name, ftype, length in zip(cls.fieldnames, [cls.fieldtypes[cls.ordered_fieldnames.index(n)]
                                                    for n in cls.fieldnames],
                                   [cls.array_lengths[cls.ordered_fieldnames.index(n)] for n in cls.fieldnames]):
        def one():
            if ftype in ("float", "double"):
                return _f32(_value(rng)) if ftype == "float" else _value(rng)
            if ftype == "char":
                return bytes(rng.randrange(32, 127) for _ in range(max(1, length)))
            bits = int("".join(c for c in ftype if c.isdigit()) or 8)
            if ftype.startswith("u"):
                return rng.randrange(0, 2 ** bits)
            return rng.randrange(-2 ** (bits - 1), 2 ** (bits - 1))
        if ftype == "char":
            args.append(one())
        elif length:
            args.append([one() for _ in range(length)])
        else:
            args.append(one())
    if "target_system" in cls.fieldnames and rng.random() < 0.7:
        args[cls.fieldnames.index("target_system")] = 1
    return cls(*args)


def _mutate(rng: random.Random, buf: bytes, other: bytes) -> bytes:
    r = rng.random()
    b = bytearray(buf)
    if r < 0.35 and b:
        for _ in range(rng.randrange(1, 4)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b)
    if r < 0.6:
        return bytes(b[:rng.randrange(0, max(1, len(b)))])
    if r < 0.75:
        return buf + other
    if r < 0.85:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300)))
    if r < 0.9:
        return rng.randbytes(rng.choice((1024, 8192, 65_507)))
    return bytes([0xFD]) + bytes(b[1:]) if b else b"\xfd"


def _fresh(cfg: FswConfig, rng: random.Random):
    fsw = FlightSoftware(cfg)
    fsw.cycle(0, 0, [])
    if rng.random() < 0.8:   # with an orbit estimate and pointing, so burns can be accepted and flown
        fsw.ekf = orbit_ekf.OrbitEkfState.initial(0.0, np.array([6.8e6, 1.0e5, 2.0e5]),
                                                  np.array([-100.0, 7.5e3, 1.0e3]), 10.0, 0.1)
        fsw.mode = MODE_ID["nominal"]
    mav = attach_mavlink(fsw, "udpout:127.0.0.1:9", None, KEY)
    # replies are packed (their encoding is exercised) and counted instead of sent
    mav.replies = 0

    def send(msg, mav=mav):
        msg.pack(mav.mav)
        mav.replies += 1
    mav.send = send
    return fsw, mav


def _finite_state(fsw, cmds) -> bool:
    if any(not math.isfinite(v) for _, raw in cmds for v in raw.values()):
        return False
    if fsw.ekf is not None and not np.all(np.isfinite(fsw.ekf.x)):
        return False
    return all(math.isfinite(float(getattr(fsw.cfg, f))) for f in fsw_params.FIELD_OF.values())


def run(n_inputs: int, seed: int = 0) -> dict:
    rng = random.Random(seed)
    cfg = FswConfig()
    ranges = fsw_params.ranges(cfg)
    sender = Sender()
    builders = _message_builders(rng, ranges)
    fig = dict.fromkeys(("inputs", "accepted", "refused", "dropped", "ignored", "exceptions_escaped",
                         "handler_errors", "crashes", "cycles", "replies"), 0)
    reasons: dict[str, int] = {}
    fsw, mav = _fresh(cfg, rng)
    history: list[bytes] = [sender.pack("signed", builders[0])]
    cycle = 1
    t0 = time.perf_counter()
    for i in range(n_inputs):
        if i and i % RESET_EVERY == 0:
            _collect(mav, fig, reasons)
            mav.close()
            fsw, mav = _fresh(cfg, rng)
            cycle = 1
        how = rng.choices(("signed", "wrong", "unsigned", "replay", "mutated"), (40, 10, 20, 5, 25))[0]
        try:
            if how == "replay":
                data = rng.choice(history)
            else:
                data = sender.pack("signed" if how == "mutated" else how, rng.choice(builders))
                history = (history + [data])[-64:]
                if how == "mutated":
                    data = _mutate(rng, data, rng.choice(history))
        except Exception:   # a message the generator itself cannot pack (e.g. a field out of its type)
            data = rng.randbytes(rng.randrange(1, 280))
        before = {k: mav.stats[k] for k in ("refused", *ACCEPTED_KEYS, *DROPPED_KEYS)}
        try:
            mav.handle_datagram(data)
        except Exception:
            fig["exceptions_escaped"] += 1
        fig["inputs"] += 1
        if sum(mav.stats[k] - before[k] for k in ACCEPTED_KEYS):
            fig["accepted"] += 1
        elif mav.stats["refused"] > before["refused"]:
            fig["refused"] += 1
        elif sum(mav.stats[k] - before[k] for k in DROPPED_KEYS):
            fig["dropped"] += 1
        else:
            fig["ignored"] += 1
        if (i + 1) % CYCLE_EVERY == 0:
            try:
                cmds = fsw.cycle(cycle * TICK_US, cycle % 256, [])
                ok = _finite_state(fsw, cmds)
            except Exception:
                ok = False
            fig["cycles"] += 1
            cycle += 1
            if not ok:
                fig["crashes"] += 1
                _collect(mav, fig, reasons)
                mav.close()
                fsw, mav = _fresh(cfg, rng)
                cycle = 1
    _collect(mav, fig, reasons)
    mav.close()
    wall = time.perf_counter() - t0
    fig["refused_by_reason"] = dict(sorted(reasons.items()))
    fig["inputs_per_s"] = round(fig["inputs"] / wall, 1) if wall > 0 else None
    fig["seed"] = seed
    return fig


def _collect(mav, fig: dict, reasons: dict) -> None:
    fig["handler_errors"] += mav.stats["handler_error"]
    fig["replies"] += mav.replies
    for k, v in mav.stats.items():
        if k.startswith("refused_"):
            reasons[k[len("refused_"):]] = reasons.get(k[len("refused_"):], 0) + v


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", "--inputs", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(json.dumps(run(args.inputs, args.seed), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
