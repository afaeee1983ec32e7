"""Minimal foreign flight software for CubeSat Bench: a B-dot detumble with the magnetorquers.

A separate program that knows only the CAN database (protocols/cubesat.dbc, read with
cantools) and the tick rule of docs/interface.md, the way flight code on a flight
computer would: it imports python-can, cantools and numpy, nothing of the bench.

    cubesat-bench run scenarios/quickstart.toml --fsw "python examples/minimal_fsw/bdot.py --can {can}"

Each tick: SYNC opens it, MAG carries the field (sensor frame, here aligned with the
body axes as on spacecraft/3u.toml), TICK_END closes it; the answer is one MTQ_CMD with
the B-dot dipole m = -k dB/dt (Stickler & Alfriend 1976), dB/dt from two successive
MAG samples, saturated as a vector, then TICK_ACK echoing SYNC.t_us. A repeated SYNC
of the tick already answered gets the same answer again without a new cycle.
"""

import argparse
import os
import time
from pathlib import Path

import can
import cantools
import numpy as np


def open_bus(spec: str) -> can.BusABC:
    """'remote:HOST:PORT', 'socketcan:vcan0', 'virtual:NAME', or any 'interface:channel'."""
    interface, _, channel = spec.partition(":")
    if interface == "remote":
        host, _, port = channel.rpartition(":")
        return can.Bus(interface="remote", channel=f"ws://{host or '127.0.0.1'}:{port or 54701}/")
    return can.Bus(interface=interface, channel=channel)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--can", default=os.environ.get("CUBESAT_BENCH_CAN"), help="transport, e.g. remote:127.0.0.1:54701")
    ap.add_argument("--dbc", default=os.environ.get("CUBESAT_BENCH_DBC",
                                                    Path(__file__).parents[2] / "protocols" / "cubesat.dbc"))
    ap.add_argument("--gain", type=float, default=3.0e5, help="k, A m^2 s / T")
    ap.add_argument("--max-dipole", type=float, default=0.2, help="A m^2, the torquers' limit")
    args = ap.parse_args()
    db = cantools.database.load_file(str(args.dbc))
    by_id = {m.frame_id: m for m in db.messages}
    bus = open_bus(args.can)

    def frame(name, signals, scaling=True):
        m = db.get_message_by_name(name)
        return can.Message(arbitration_id=m.frame_id, is_extended_id=False,
                           data=m.encode(signals, scaling=scaling))

    def heartbeat(uptime_s):  # the plant starts tick 0 on the first one
        bus.send(frame("FSW_HEARTBEAT", {"uptime_s": int(uptime_s), "frames_dropped": 0, "malformed": 0}))

    t_start = next_heartbeat = time.monotonic()
    sync = None              # raw SYNC signals of the open tick
    b_T = None               # this tick's field, body frame, T
    b_prev_T, t_prev_us = None, None
    answered_t_us, answer = None, []
    try:
        while True:
            now = time.monotonic()
            if now >= next_heartbeat:
                heartbeat(now - t_start)
                next_heartbeat = now + 1.0
            msg = bus.recv(0.5)
            m = by_id.get(msg.arbitration_id) if msg is not None else None
            if m is None or len(msg.data) != 8:
                continue  # unknown id or wrong length: drop, never crash
            raw = m.decode(msg.data, scaling=False, decode_choices=False)
            if m.name == "SYNC":
                if raw["t_us"] == answered_t_us:
                    for f in answer:  # the plant lost our answer: the same frames again
                        bus.send(f)
                    continue
                sync, b_T = raw, None
            elif m.name == "MAG" and sync is not None and raw["valid"]:
                s = m.decode(msg.data, decode_choices=False)
                b_T = np.array([s["bx"], s["by"], s["bz"]]) * 1e-9
            elif m.name == "TICK_END" and sync is not None and raw["tick_mod"] == sync["tick_mod"]:
                t_us = sync["t_us"]
                dipole = np.zeros(3)
                if b_T is not None and b_prev_T is not None:
                    b_dot = (b_T - b_prev_T) / ((t_us - t_prev_us) * 1e-6)
                    dipole = -args.gain * b_dot                       # Stickler & Alfriend 1976
                    norm = np.linalg.norm(dipole)
                    if norm > args.max_dipole:
                        dipole *= args.max_dipole / norm
                b_prev_T, t_prev_us = (b_T, t_us) if b_T is not None else (None, None)
                answer = [frame("MTQ_CMD", {"dipole_x": dipole[0], "dipole_y": dipole[1], "dipole_z": dipole[2],
                                            "tick_mod": sync["tick_mod"] % 256, "enable": 1}),
                          frame("TICK_ACK", {"t_us": t_us, "fsw_mode": 1, "degraded": 0, "n_cmds": 1},
                                scaling=False)]
                for f in answer:
                    bus.send(f)
                answered_t_us, sync = t_us, None
    except (KeyboardInterrupt, can.CanError):
        return 0  # stopped by the bench, or the bus went away with it
    finally:
        bus.shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
