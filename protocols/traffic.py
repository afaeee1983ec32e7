"""The default CAN traffic: which messages flow at which rate, shared by tests and benchmarks.

It owns ``DEFAULT_TRAFFIC`` (frames per second by message for the default
sensor set at default rates with a 10 Hz plant tick), the per-tick schedule
derived from it, and a seeded generator of valid raw signal values used to fill
frames in tests and benchmarks.  The order of the table is the order frames
are sent within a tick (GPS_TIME first, GYRO before ACCEL, CSS_A before CSS_B).
"""
from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

import numpy as np

from protocols.can_codec import CanCodec

DEFAULT_TICK_HZ = 10.0

DEFAULT_TRAFFIC: Mapping[str, float] = MappingProxyType({
    # plant -> fsw
    "SYNC": 10.0,
    "GPS_TIME": 1.0, "GPS_POS_XY": 1.0, "GPS_POS_Z_VX": 1.0, "GPS_VEL_YZ": 1.0,
    "MAG": 10.0,
    "CSS_A": 10.0, "CSS_B": 10.0,
    "FSS": 10.0,
    "GYRO": 10.0, "ACCEL": 10.0,
    "TACH_0": 10.0, "TACH_1": 10.0,
    "PLANT_HEARTBEAT": 1.0,
    "BENCH_CONFIG": 0.1, "BENCH_EPOCH": 0.1,
    "TICK_END": 10.0,
    # fsw -> plant
    "WHEEL_TORQUE_CMD_0": 10.0, "WHEEL_TORQUE_CMD_1": 10.0,
    "THRUST_CMD": 10.0,
    "MTQ_CMD": 10.0,
    "FSW_HEARTBEAT": 1.0, "FSW_HEALTH": 1.0,
    "TICK_ACK": 10.0,
})

# Frames the lockstep itself sends (protocols/lockstep.py), not the schedule.
HANDSHAKE = frozenset({"SYNC", "TICK_END", "TICK_ACK", "BENCH_CONFIG", "BENCH_EPOCH"})


def with_rate(traffic: Mapping[str, float], names, hz: float) -> dict[str, float]:
    """A copy of ``traffic`` with the given messages at ``hz`` (e.g. 100 Hz IMU)."""
    out = dict(traffic)
    for n in names:
        out[n] = hz
    return out


def due_at(tick: int, sender: str, codec: CanCodec, traffic: Mapping[str, float] = DEFAULT_TRAFFIC,
           tick_hz: float = DEFAULT_TICK_HZ) -> list[str]:
    """Messages of ``sender`` due at plant tick ``tick``, in send order.

    A message at rate r is due every round(tick_hz / r) ticks (at least every
    tick), starting at tick 0; handshake frames are excluded.
    """
    out = []
    for name, hz in traffic.items():
        if name in HANDSHAKE or sender not in codec.messages[name].senders:
            continue
        every = max(1, round(tick_hz / hz))
        if tick % every == 0:
            out.append(name)
    return out


def random_raw(codec: CanCodec, name: str, rng: np.random.Generator) -> dict[str, int]:
    """Uniformly random valid raw values for every signal of ``name``."""
    return {s.name: int(rng.integers(s.raw_min, s.raw_max, endpoint=True))
            for s in codec.messages[name].signals}
