"""CAN codec: the only code that turns signal values into frame bytes and back.

It owns the loaded CAN database (``protocols/cubesat.dbc``, through cantools) and
the ``CanCodec`` built on it: encoding raw integer signals into ``can.Message``
frames, decoding frames back into raw integers without ever raising (bad frames
are counted by reason and dropped), both through the per-message packers of
``protocols.can_packer`` compiled once from the database (no per-frame work in
cantools), the raw <-> physical conversion used by the flight software (through
``quantise``, the one rounding), the frozen signal and message specs, and the
decoding of a frame stream with its FD packs unpacked.

Raw integers are the contract: sensors quantise to device counts themselves and
the wire carries those counts losslessly, so the same raw ints always give the
same floats here (``raw * factor + offset`` with the DBC's factor and offset, in
that order) in every run mode.

The codec's other parts live beside it and are importable from here as before:
``protocols.can_packer`` (payload layout, compiled packers, ``quantise`` and its
compiled ``quantise_kernel``), ``protocols.can_groups`` (the multi-frame sample
assemblers) and ``protocols.can_fd`` (CAN FD packing and the bus-load figure).
"""
from __future__ import annotations

import math
import operator
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Iterable, Mapping, NamedTuple

import can
import cantools

from protocols import can_packer
from protocols.can_fd import (CLASSIC_DLC, FD_END_ID, FD_MAX_RECORDS, FD_PACK_ID, FD_RECORD_BYTES,
                              bus_load, classic_frame_bits_worst, fd_pack, fd_unpack)
from protocols.can_groups import (CSS_GROUP, GPS_GROUP, GROUPS, IMU_GROUP, GroupAssembler,
                                  GroupSample, GroupSpec)
from protocols.can_packer import MessagePacker, quantise, raw_limits

__all__ = [
    "DBC_PATH", "CanCodec", "DecodedFrame", "MessageSpec", "SignalSpec", "iter_decoded",
    # from the modules beside this one, importable from here as they always were
    "CLASSIC_DLC", "FD_END_ID", "FD_MAX_RECORDS", "FD_PACK_ID", "FD_RECORD_BYTES",
    "bus_load", "classic_frame_bits_worst", "fd_pack", "fd_unpack",
    "CSS_GROUP", "GPS_GROUP", "GROUPS", "IMU_GROUP", "GroupAssembler", "GroupSample", "GroupSpec",
    "quantise",   # and quantise_kernel, compiled on first use (module __getattr__)
]

DBC_PATH = Path(__file__).with_name("cubesat.dbc")


class DecodedFrame(NamedTuple):
    """One decoded classic frame: raw integer signals as they were on the wire.

    An immutable record like the frozen dataclasses here, but a named tuple: every
    received frame makes one, and a tuple is built several times faster."""

    name: str
    signals: Mapping[str, int]
    arbitration_id: int
    timestamp: float


@dataclass(frozen=True, slots=True)
class SignalSpec:
    """Frozen description of one DBC signal (raw limits as integers)."""

    name: str
    start_bit: int
    length: int
    is_signed: bool
    factor: float
    offset: float
    raw_min: int
    raw_max: int
    unit: str


@dataclass(frozen=True, slots=True)
class MessageSpec:
    """Frozen description of one DBC message."""

    name: str
    frame_id: int
    length: int
    senders: tuple[str, ...]
    cycle_time_ms: int | None
    signals: tuple[SignalSpec, ...]
    comment: str


def __getattr__(name: str):
    # quantise_kernel stays compiled on first use only (see protocols.can_packer)
    if name == "quantise_kernel":
        return can_packer.quantise_kernel
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class CanCodec:
    """Codec built once from the DBC; immutable apart from its drop counters.

    ``stats`` counts dropped frames by reason: ``unknown_id``, ``wrong_length``,
    ``out_of_range`` (a decoded raw value outside the DBC limits),
    ``undecodable`` (anything else cantools refused), ``extended_or_remote``;
    and ``decoded`` for frames accepted.
    """

    def __init__(self, dbc_path: str | Path = DBC_PATH):
        db = cantools.database.load_file(str(dbc_path), strict=True)
        self._packers = {m.name: MessagePacker(m) for m in db.messages}
        self._packers_by_id = {p.frame_id: p for p in self._packers.values()}
        specs = {}
        for m in db.messages:
            sigs = []
            for s in m.signals:
                lo, hi = raw_limits(s)
                sigs.append(SignalSpec(s.name, s.start, s.length, s.is_signed,
                                       float(s.scale), float(s.offset), lo, hi,
                                       s.unit or ""))
            specs[m.name] = MessageSpec(m.name, m.frame_id, m.length,
                                        tuple(m.senders), m.cycle_time,
                                        tuple(sigs), str(m.comment or ""))
        self.messages: Mapping[str, MessageSpec] = MappingProxyType(specs)
        self.ids: Mapping[str, int] = MappingProxyType(
            {n: s.frame_id for n, s in specs.items()})
        self.names_by_id: Mapping[int, str] = MappingProxyType(
            {s.frame_id: n for n, s in specs.items()})
        self._limits = {n: {s.name: (s.raw_min, s.raw_max) for s in spec.signals}
                        for n, spec in specs.items()}
        self._conv = {n: {s.name: (s.factor, s.offset) for s in spec.signals}
                      for n, spec in specs.items()}
        self.stats: Counter = Counter()

    # ----------------------------------------------------------------- queries
    def ids_sent_by(self, node: str) -> frozenset[int]:
        """Arbitration ids whose DBC sender is ``node`` (PLANT, FSW or BENCH)."""
        return frozenset(s.frame_id for s in self.messages.values() if node in s.senders)

    def signal_names(self, name: str) -> tuple[str, ...]:
        return tuple(s.name for s in self.messages[name].signals)

    def signal(self, name: str, signal: str) -> SignalSpec:
        """The spec of one signal (factor, offset, raw limits): what a compiled loop
        needs to call ``quantise_kernel`` as ``from_physical`` calls ``quantise``."""
        for s in self.messages[name].signals:
            if s.name == signal:
                return s
        raise KeyError(f"{name} has no signal {signal!r} (signals: {', '.join(self.signal_names(name))})")

    # ------------------------------------------------------------------ encode
    def encode(self, name: str, raw_signals: Mapping[str, int],
               timestamp: float = 0.0) -> can.Message:
        """Encode raw integer signals (no scaling) into a classic frame.

        Every signal of the message must be given, as an int inside its DBC
        raw limits; keys naming spare bits (``spare*``) are accepted only with
        value 0 and ignored.  Raises ``KeyError`` for an unknown message and
        ``ValueError`` for a missing, extra or out-of-range signal: encoding is
        the producer's side and a bad value there is a programming error.
        """
        p = self._packers[name]
        return can.Message(arbitration_id=p.frame_id, data=self._payload(p, raw_signals),
                           is_extended_id=False, timestamp=timestamp)

    def encode_payload(self, name: str, raw_signals: Mapping[str, int]) -> bytes:
        """The payload bytes ``encode`` would put in the frame (same checks, same errors)."""
        return self._payload(self._packers[name], raw_signals)

    @staticmethod
    def _payload(p: MessagePacker, raw_signals: Mapping[str, int]) -> bytes:
        payload = p.pack(raw_signals)
        if payload is not None:
            return payload
        # Not a complete mapping of plain ints inside the limits: check each value
        # (numpy ints and bools are integers; spare keys must be 0) and say what is wrong.
        fields = p.by_name
        exact = {}
        for key, value in raw_signals.items():
            f = fields.get(key)
            if f is None:
                if key.startswith("spare") and value == 0:
                    continue
                raise ValueError(f"{p.name} has no signal {key!r}")
            try:
                value = operator.index(value)  # ints and numpy ints; never floats
            except TypeError:
                raise ValueError(f"{p.name}.{key}: raw value must be an integer, "
                                 f"got {value!r}") from None
            if not f.raw_min <= value <= f.raw_max:
                raise ValueError(f"{p.name}.{key}={value} outside raw range [{f.raw_min}, {f.raw_max}]")
            exact[key] = value
        if len(exact) != len(fields):
            missing = sorted(set(fields) - set(exact))
            raise ValueError(f"{p.name}: missing signals {missing}")
        return p.pack(exact)

    # ------------------------------------------------------------------ decode
    def decode(self, frame: can.Message) -> DecodedFrame | None:
        """Decode a classic frame into raw ints; never raises.

        Returns None (and counts the reason in ``stats``) for extended or
        remote frames, unknown ids, wrong lengths, raw values outside the DBC
        limits, or anything else that is not a frame of the database.
        """
        try:
            if frame.is_extended_id or frame.is_remote_frame or frame.is_error_frame:
                self.stats["extended_or_remote"] += 1
                return None
            return self.decode_payload(frame.arbitration_id, frame.data, frame.timestamp)
        except Exception:  # the contract: a receiver never dies on a bad frame
            self.stats["undecodable"] += 1
            return None

    def decode_payload(self, arbitration_id: int, data: bytes,
                       timestamp: float | None = 0.0) -> DecodedFrame | None:
        """``decode`` of a classic 11-bit data frame given as id and payload bytes."""
        try:
            p = self._packers_by_id.get(arbitration_id)
            if p is None:
                self.stats["unknown_id"] += 1
                return None
            if len(data) != p.length:
                self.stats["wrong_length"] += 1
                return None
            raw = p.decode_word(data)
            if raw is None:
                self.stats["out_of_range"] += 1
                return None
            self.stats["decoded"] += 1
            return DecodedFrame(p.name, MappingProxyType(raw), p.frame_id, float(timestamp or 0.0))
        except Exception:  # the contract: a receiver never dies on a bad frame
            self.stats["undecodable"] += 1
            return None

    # ------------------------------------------------------- raw <-> physical
    def to_physical(self, name: str, raw: Mapping[str, int]) -> dict[str, float]:
        """physical = raw * factor + offset, per DBC signal (deterministic)."""
        conv = self._conv[name]
        out = {}
        for key, value in raw.items():
            factor, offset = conv[key]
            out[key] = float(value) * factor + offset
        return out

    def from_physical(self, name: str, phys: Mapping[str, float], *,
                      clamp: bool = True) -> dict[str, int]:
        """raw = round((physical - offset) / factor), ties away from zero.

        With ``clamp=True`` (default) values beyond the signal's range are
        clamped to its raw limits (an actuator command saturates like the
        device would); with ``clamp=False`` they raise ``ValueError``.  NaN and
        infinities always raise ``ValueError``.
        """
        conv = self._conv[name]
        limits = self._limits[name]
        out = {}
        for key, value in phys.items():
            factor, offset = conv[key]
            x = float(value)
            if not math.isfinite(x):
                raise ValueError(f"{name}.{key}: non-finite physical value {value!r}")
            lo, hi = limits[key]
            if clamp:
                out[key] = quantise(x, factor, offset, lo, hi)
                continue
            raw = quantise(x, factor, offset, -math.inf, math.inf)
            if raw < lo or raw > hi:
                raise ValueError(f"{name}.{key}={value} outside [{lo * factor + offset}, {hi * factor + offset}]")
            out[key] = raw
        return out


def iter_decoded(codec: CanCodec, frames: Iterable[can.Message]):
    """Decode frames (unpacking FD packs), skipping the ones the codec drops."""
    for f in frames:
        for c in fd_unpack(f):
            d = codec.decode(c)
            if d is not None:
                yield d
