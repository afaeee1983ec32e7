"""Faults of the emulated devices: what each sensor and actuator fault does, and its parameters.

This module owns the device side of a fault plan: the catalogue of the fault types a
device implements (`SENSOR_FAULTS` for every sensor, `ACTUATOR_FAULTS` per actuator
device class), each with its parameters (`FaultParam`: default, range, unit), and the
frame-level behaviour of the sensor faults (`apply_sensor_faults`). The taxonomy is
PX4's ``FAILURE_TYPE`` of ``MAV_CMD_INJECT_FAILURE`` where it fits (off, stuck,
garbage, wrong, slow, delayed, intermittent) and Basilisk's where it is richer
(per-axis stuck and spiking magnetometer, coarse sun sensor stuck at its maximum or at
a random value); bias step, noise × k and a wrong-sign axis complete it. A sensor fault
works on the integer signals the device puts on the wire (its data channels, named in
`DATA_CHANNELS`), after the device has drawn its own noise, so a fault never shifts
the device's random stream; the random faults (garbage, intermittent, spiking,
stuck_random) draw from a stream of their own (`fault_rng`), seeded by the run seed,
the device and the fault's index in the plan. The actuator faults live in the devices
(`sensors.wheel_drive`, `sensors.thruster_unit`, `sensors.mtq_driver`), which apply
them on the way to the plant.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from protocols.can_codec import CanCodec

# Signals a faulty sensor keeps updating: its counters still run, only its data is wrong.
LIVE_SIGNALS = frozenset({"epoch_mod", "seq", "fault"})

# Each sensor's data channels on the wire, in channel order (the `axes` of a fault).
DATA_CHANNELS: dict[str, tuple[tuple[str, str], ...]] = {
    "gps": (("GPS_POS_XY", "x"), ("GPS_POS_XY", "y"), ("GPS_POS_Z_VX", "z"), ("GPS_POS_Z_VX", "vx"),
            ("GPS_VEL_YZ", "vy"), ("GPS_VEL_YZ", "vz")),
    "mag": (("MAG", "bx"), ("MAG", "by"), ("MAG", "bz")),
    "css": (("CSS_A", "css_0"), ("CSS_A", "css_1"), ("CSS_A", "css_2"), ("CSS_A", "css_3"), ("CSS_B", "css_4"),
            ("CSS_B", "css_5")),
    "fss": (("FSS", "alpha"), ("FSS", "beta")),
    "imu": (("GYRO", "wx"), ("GYRO", "wy"), ("GYRO", "wz"), ("ACCEL", "ax"), ("ACCEL", "ay"), ("ACCEL", "az")),
    "tach": (("TACH_0", "w_0"), ("TACH_0", "w_1"), ("TACH_0", "w_2"), ("TACH_1", "w_3"), ("TACH_1", "w_4"),
             ("TACH_1", "w_5")),
}

# The messages each sensor sends (a node on the bus, for a bus-off fault).
SENSOR_MESSAGES: dict[str, tuple[str, ...]] = {
    "gps": ("GPS_TIME", "GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ"), "mag": ("MAG",), "css": ("CSS_A", "CSS_B"),
    "fss": ("FSS",), "imu": ("GYRO", "ACCEL"), "tach": ("TACH_0", "TACH_1"),
}

# Each sensor's error-model channel sets (a bias_step's `channels`) and their sizes.
ERROR_CHANNELS: dict[str, dict[str, int]] = {
    "gps": {"pv": 6}, "mag": {"field": 3}, "css": {"counts": 6}, "fss": {"angles": 2},
    "imu": {"gyro": 3, "accel": 3}, "tach": {"speed": 6},
}


@dataclass(frozen=True)
class FaultParam:
    """One parameter of a fault type. ``kind``: float, int, bool, str, axes (a list of
    channel indices), floats (a number or a list of numbers); ``default`` None with
    ``required`` means it must be given; ``choices`` the strings a str may be."""
    kind: str
    default: Any = None
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    doc: str = ""
    required: bool = False
    choices: tuple = ()


_AXES = FaultParam("axes", None, doc="data channels hit (indices, see DATA_CHANNELS); all if absent")
_REPORT = FaultParam("bool", False, doc="the device sets its fault bit while faulty")

SENSOR_FAULTS: dict[str, dict[str, FaultParam]] = {
    "off": {},
    "stuck": {"axes": _AXES},
    "garbage": {"axes": _AXES},
    "wrong": {"axes": _AXES, "scale": FaultParam("float", 1.5, -100.0, 100.0, "", "reading × scale (a plausible "
                                                                                   "but wrong value)")},
    "slow": {"factor": FaultParam("int", 4, 2, 1000, "", "one sample in `factor` is sent")},
    "delayed": {"delay_s": FaultParam("float", None, 0.0, 60.0, "s", "samples leave this much later "
                                      "(whole plant ticks, rounded up)", required=True)},
    "intermittent": {"probability": FaultParam("float", 0.5, 0.0, 1.0, "", "each sample lost with it")},
    "bias_step": {"bias": FaultParam("floats", None, -1e12, 1e12, "SI unit of the channel set",
                                     "added to the channel set", required=True),
                  "channels": FaultParam("str", None, doc="error channel set (see ERROR_CHANNELS); the first "
                                                          "if absent")},
    "noise_scale": {"k": FaultParam("float", None, 0.0, 1e4, "", "white noise × k", required=True)},
    "wrong_sign": {"axes": FaultParam("axes", [0], doc="channels whose sign is flipped")},
    "spiking": {"axes": _AXES, "probability": FaultParam("float", 0.05, 0.0, 1.0, "", "chance a sample spikes"),
                "factor": FaultParam("float", 10.0, -1e6, 1e6, "", "a spike multiplies the reading")},
    "stuck_max": {"axes": _AXES},
    "stuck_random": {"axes": _AXES},
}
for _params in SENSOR_FAULTS.values():
    _params["report"] = _REPORT

ACTUATOR_FAULTS: dict[str, dict[str, dict[str, FaultParam]]] = {
    "wheel_drive": {
        "off": {"wheel": FaultParam("int", None, 0, 5, "", "wheel index", required=True)},
        "stiction": {"wheel": FaultParam("int", None, 0, 5, "", "wheel index", required=True),
                     "torque_Nm": FaultParam("float", None, 0.0, 10.0, "N m", "breakaway torque: a rotor at "
                                             "rest does not start below it", required=True)},
        "friction": {"wheel": FaultParam("int", None, 0, 5, "", "wheel index", required=True),
                     "k": FaultParam("float", None, 0.0, 1e6, "", "bearing friction × k", required=True)},
        "power_limited": {"wheel": FaultParam("int", None, 0, 5, "", "wheel index", required=True),
                          "power_W": FaultParam("float", None, 0.0, 1e3, "W", "motor power: |torque × speed| "
                                                "<= power_W", required=True)},
    },
    "thruster_unit": {
        "stuck_on": {"thruster": FaultParam("int", 0, 0, 63, "", "thruster index"),
                     "level_N": FaultParam("float", None, 0.0, 10.0, "N", "thrust it is stuck at; its "
                                           "thrust_max_N if absent")},
        "stuck_off": {"thruster": FaultParam("int", 0, 0, 63, "", "thruster index")},
        "degraded": {"thruster": FaultParam("int", 0, 0, 63, "", "thruster index"),
                     "factor": FaultParam("float", None, 0.0, 1.0, "", "delivered thrust × factor",
                                          required=True)},
        "misaligned": {"thruster": FaultParam("int", 0, 0, 63, "", "thruster index"),
                       "angle_deg": FaultParam("float", None, 0.0, 90.0, "deg", "tilt of the force direction",
                                               required=True),
                       "azimuth_deg": FaultParam("float", 0.0, -360.0, 360.0, "deg", "direction of the tilt")},
    },
    "mtq_driver": {
        "off": {"axes": FaultParam("axes", None, doc="rods (0 x, 1 y, 2 z) that deliver no dipole; all if "
                                                     "absent")},
        "reversed": {"axes": FaultParam("axes", None, doc="rods wired the wrong way round; all if absent")},
    },
}


def checked_fault_params(device: str, kind: str, params: dict | None,
                         catalogue: dict[str, dict[str, FaultParam]]) -> dict:
    """A copy of one fault's parameters for a device whose fault types are `catalogue`
    (`SENSOR_FAULTS`, or an `ACTUATOR_FAULTS` entry); refused by name when the device
    has no such type or the type no such parameter (a misspelt key would do nothing)."""
    if kind not in catalogue:
        raise ValueError(f"{device}: no fault type {kind!r}; implemented: {sorted(catalogue)}")
    params = dict(params or {})
    unknown = set(params) - set(catalogue[kind])
    if unknown:
        raise ValueError(f"{device}: fault {kind} has no parameters {sorted(unknown)}; "
                         f"known: {sorted(catalogue[kind])}")
    return params


@lru_cache(maxsize=1)
def _codec() -> CanCodec:
    return CanCodec()


@lru_cache(maxsize=None)
def signal_limits(message: str, signal: str) -> tuple[int, int]:
    """Raw range of a signal in the wire contract (the DBC), for clamping a faulty reading."""
    for s in _codec().messages[message].signals:
        if s.name == signal:
            return s.raw_min, s.raw_max
    raise KeyError(f"{message}.{signal}")


def fault_rng(run_seed: int, device: str, fault_index: int) -> np.random.Generator:
    """The stream of one planned fault on one device: SeedSequence(run_seed, spawn_key=
    (crc32(device), crc32("fault"), index)); independent of the device's own streams."""
    from .base import stable_hash
    key = (stable_hash(device), stable_hash("fault"), int(fault_index) & 0xFFFFFFFF)
    ss = np.random.SeedSequence(run_seed, spawn_key=key)
    return np.random.Generator(np.random.PCG64(ss))


@dataclass
class ArmedFault:
    """One fault armed on a device: its plan index, type, checked parameters and the
    state it keeps while it lasts (held values, a delay queue, its stream)."""
    index: int
    kind: str
    params: dict
    rng: np.random.Generator | None = None
    held: dict | None = None              # stuck: message -> signals frozen
    values: dict | None = None            # stuck_random: (message, signal) -> count
    queue: list = field(default_factory=list)   # delayed: (due tick, frames)
    samples: int = 0                      # slow: samples seen
    affected: int = 0                     # samples (or commands) the fault changed or removed


def _clamp(message: str, signal: str, value: float) -> int:
    lo, hi = signal_limits(message, signal)
    c = int(round(value))
    return lo if c < lo else hi if c > hi else c


def channels_of(device_class: str, axes) -> tuple[tuple[str, str], ...]:
    table = DATA_CHANNELS[device_class]
    return table if axes is None else tuple(table[i] for i in axes if i < len(table))


def apply_sensor_faults(device_class: str, faults: list[ArmedFault], tick: int, frames: list,
                        tick_us: int) -> list:
    """The frames a faulty sensor sends at `tick`, from those it would send (possibly
    none: a delayed fault may release old ones), fault after fault in arming order."""
    for f in faults:
        kind = f.kind
        if kind == "delayed":
            if frames:
                delay_ticks = -(-int(round(f.params["delay_s"] * 1e6)) // tick_us)
                f.queue.append((tick + delay_ticks, frames))
                f.affected += 1
            out = []
            while f.queue and f.queue[0][0] <= tick:
                out.extend(f.queue.pop(0)[1])
            frames = out
            continue
        if not frames or kind in ("bias_step", "noise_scale"):
            continue   # the error-model faults act in the device's error state
        if kind == "off":
            f.affected += 1
            frames = []
        elif kind == "slow":
            f.samples += 1
            if (f.samples - 1) % f.params["factor"]:
                f.affected += 1
                frames = []
        elif kind == "intermittent":
            if f.rng.random() < f.params["probability"]:
                f.affected += 1
                frames = []
        elif kind == "stuck":
            frames = _stuck(device_class, f, frames)
        else:
            frames = _per_channel(device_class, f, frames)
    return frames


def _stuck(device_class: str, f: ArmedFault, frames: list) -> list:
    if f.held is None:   # no sample before the fault: frozen at the first one under it
        f.held = {msg: dict(sig) for msg, sig in frames}
    f.affected += 1
    axes = f.params.get("axes")
    if axes is None:     # the whole data content, status flags included
        return [(msg, {**f.held.get(msg, new), **{k: v for k, v in new.items() if k in LIVE_SIGNALS}})
                for msg, new in frames]
    frozen = channels_of(device_class, axes)
    out = []
    for msg, sig in frames:
        sig = dict(sig)
        for m, s in frozen:
            if m == msg and msg in f.held:
                sig[s] = f.held[msg][s]
        out.append((msg, sig))
    return out


def _per_channel(device_class: str, f: ArmedFault, frames: list) -> list:
    kind, p = f.kind, f.params
    hit = channels_of(device_class, p.get("axes"))
    if kind == "spiking":
        hit = tuple(c for c in hit if f.rng.random() < p["probability"])
    out = []
    changed = False
    for msg, sig in frames:
        sig = dict(sig)
        for m, s in hit:
            if m != msg or s not in sig:
                continue
            lo, hi = signal_limits(m, s)
            v = sig[s]
            if kind == "garbage":
                v = int(f.rng.integers(lo, hi + 1))
            elif kind == "wrong":
                v = _clamp(m, s, v * p["scale"])
            elif kind == "wrong_sign":
                v = _clamp(m, s, -v)
            elif kind == "spiking":
                v = _clamp(m, s, v * p["factor"])
            elif kind == "stuck_max":
                v = hi
            elif kind == "stuck_random":
                if f.values is None:
                    f.values = {}
                if (m, s) not in f.values:
                    f.values[(m, s)] = int(f.rng.integers(lo, hi + 1))
                v = f.values[(m, s)]
            changed = changed or v != sig[s]
            sig[s] = v
        out.append((msg, sig))
    if changed:
        f.affected += 1
    return out
