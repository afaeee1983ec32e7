"""CAN codec: the only code that turns signal values into frame bytes and back.

It owns the loaded CAN database (``protocols/cubesat.dbc``, through cantools) and
everything built directly on it: encoding raw integer signals into ``can.Message``
frames, decoding frames back into raw integers without ever raising (bad frames
are counted by reason and dropped), the raw <-> physical conversion used by the
flight software, the assemblers that join the multi-frame samples (GPS group,
IMU pair, CSS pair), the optional CAN FD packing of several classic payloads
into one 64-byte FD frame, and the worst-case bus-load figure.

Raw integers are the contract: sensors quantise to device counts themselves and
the wire carries those counts losslessly, so the same raw ints always give the
same floats here (``raw * factor + offset`` with the DBC's factor and offset, in
that order) in every run mode.
"""
from __future__ import annotations

import math
import operator
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Iterable, Mapping, Sequence

import can
import cantools

DBC_PATH = Path(__file__).with_name("cubesat.dbc")

# Classic CAN 2.0A payload length of every message in the table.
CLASSIC_DLC = 8

# CAN FD packing mode (see docs/interface.md): one FD frame with this id carries
# up to six classic frames as records of [u16 little-endian arbitration id | 8
# payload bytes]; a record id of 0xFFFF (or fewer than 10 bytes left) ends the
# list and the rest is 0xFF padding.  The id sits below SYNC's so an FD tick
# batch wins arbitration like the frames it carries.
FD_PACK_ID = 0x00F
FD_RECORD_BYTES = 2 + CLASSIC_DLC
FD_MAX_RECORDS = 6
FD_END_ID = 0xFFFF
_FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


@dataclass(frozen=True, slots=True)
class DecodedFrame:
    """One decoded classic frame: raw integer signals as they were on the wire."""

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


def _raw_limits(sig) -> tuple[int, int]:
    # Limits of the bit field itself, tightened by the DBC's [min|max] where that
    # is narrower (e.g. GPS_TIME.fix 0..2 in a 2-bit field).
    if sig.is_signed:
        lo, hi = -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
    else:
        lo, hi = 0, (1 << sig.length) - 1
    scale, offset = float(sig.scale), float(sig.offset)
    if sig.minimum is not None:
        lo = max(lo, math.ceil((sig.minimum - offset) / scale - 1e-6))
    if sig.maximum is not None:
        hi = min(hi, math.floor((sig.maximum - offset) / scale + 1e-6))
    return lo, hi


def _round_half_away(x: float) -> int:
    # Round to nearest, ties away from zero (what a C flight computer's
    # lround() does), so both ends of a foreign link quantise alike.
    return int(math.floor(x + 0.5)) if x >= 0.0 else -int(math.floor(-x + 0.5))


class CanCodec:
    """Codec built once from the DBC; immutable apart from its drop counters.

    ``stats`` counts dropped frames by reason: ``unknown_id``, ``wrong_length``,
    ``out_of_range`` (a decoded raw value outside the DBC limits),
    ``undecodable`` (anything else cantools refused), ``extended_or_remote``;
    and ``decoded`` for frames accepted.
    """

    def __init__(self, dbc_path: str | Path = DBC_PATH):
        db = cantools.database.load_file(str(dbc_path), strict=True)
        self._db = db
        self._by_name = {m.name: m for m in db.messages}
        self._by_id = {m.frame_id: m for m in db.messages}
        specs = {}
        for m in db.messages:
            sigs = []
            for s in m.signals:
                lo, hi = _raw_limits(s)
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
        msg = self._by_name[name]
        limits = self._limits[name]
        data = {}
        for key, value in raw_signals.items():
            if key in limits:
                lo, hi = limits[key]
                try:
                    value = operator.index(value)  # ints and numpy ints; never floats
                except TypeError:
                    raise ValueError(f"{name}.{key}: raw value must be an integer, "
                                     f"got {value!r}") from None
                if not lo <= value <= hi:
                    raise ValueError(f"{name}.{key}={value} outside raw range [{lo}, {hi}]")
                data[key] = value
            elif key.startswith("spare") and raw_signals[key] == 0:
                continue
            else:
                raise ValueError(f"{name} has no signal {key!r}")
        if len(data) != len(limits):
            missing = sorted(set(limits) - set(data))
            raise ValueError(f"{name}: missing signals {missing}")
        payload = msg.encode(data, scaling=False, strict=False)
        return can.Message(arbitration_id=msg.frame_id, data=payload,
                           is_extended_id=False, timestamp=timestamp)

    # ------------------------------------------------------------------ decode
    def decode(self, frame: can.Message) -> DecodedFrame | None:
        """Decode a classic frame into raw ints; never raises.

        Returns None (and counts the reason in ``stats``) for extended or
        remote frames, unknown ids, wrong lengths, raw values outside the DBC
        limits, or anything cantools cannot decode.
        """
        try:
            if frame.is_extended_id or frame.is_remote_frame or frame.is_error_frame:
                self.stats["extended_or_remote"] += 1
                return None
            msg = self._by_id.get(frame.arbitration_id)
            if msg is None:
                self.stats["unknown_id"] += 1
                return None
            data = bytes(frame.data)
            if len(data) != msg.length:
                self.stats["wrong_length"] += 1
                return None
            raw = msg.decode(data, decode_choices=False, scaling=False)
            limits = self._limits[msg.name]
            for key, value in raw.items():
                lo, hi = limits[key]
                if not lo <= value <= hi:
                    self.stats["out_of_range"] += 1
                    return None
            self.stats["decoded"] += 1
            return DecodedFrame(msg.name, MappingProxyType(dict(raw)),
                                msg.frame_id, float(frame.timestamp or 0.0))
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
            raw = _round_half_away((x - offset) / factor)
            lo, hi = limits[key]
            if raw < lo or raw > hi:
                if not clamp:
                    raise ValueError(f"{name}.{key}={value} outside [{lo * factor + offset}, {hi * factor + offset}]")
                raw = lo if raw < lo else hi
            out[key] = raw
        return out


# --------------------------------------------------------------- assemblers
@dataclass(frozen=True, slots=True)
class GroupSpec:
    """A multi-frame sample: ``opener`` first, then ``members`` in the same tick.

    ``match_signal`` (if set) must carry the same value in every frame of the
    group (e.g. the IMU pair's ``seq``).
    """

    name: str
    opener: str
    members: tuple[str, ...]
    match_signal: str | None = None


GPS_GROUP = GroupSpec("GPS", "GPS_TIME", ("GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ"))
IMU_GROUP = GroupSpec("IMU", "GYRO", ("ACCEL",), match_signal="seq")
CSS_GROUP = GroupSpec("CSS", "CSS_A", ("CSS_B",), match_signal="seq")
GROUPS = (GPS_GROUP, IMU_GROUP, CSS_GROUP)


@dataclass(frozen=True, slots=True)
class GroupSample:
    """A completed group: frames by message name, in arrival order."""

    group: str
    frames: Mapping[str, DecodedFrame]

    def merged(self) -> dict[str, int]:
        """All raw signals of the group in one dict, keyed ``MESSAGE.signal``."""
        return {f"{n}.{k}": v for n, f in self.frames.items() for k, v in f.signals.items()}


@dataclass
class GroupAssembler:
    """Joins the frames of one ``GroupSpec`` arriving within one tick.

    Feed every decoded frame (and SYNC, which closes the tick) to ``push``;
    it returns a ``GroupSample`` when the group is complete.  ``stats``:
    ``complete``, ``incomplete`` (group opened but not completed before the
    next opener or SYNC), ``orphan`` (member frame with no open group),
    ``mismatch`` (member whose ``match_signal`` differs), ``duplicate``.
    """

    spec: GroupSpec
    stats: Counter = field(default_factory=Counter)
    _open: dict | None = field(default=None, init=False, repr=False)

    def push(self, frame: DecodedFrame) -> GroupSample | None:
        spec = self.spec
        if frame.name == "SYNC":
            self._close_incomplete()
            return None
        if frame.name == spec.opener:
            self._close_incomplete()
            self._open = {frame.name: frame}
        elif frame.name in spec.members:
            if self._open is None:
                self.stats["orphan"] += 1
                return None
            if frame.name in self._open:
                self.stats["duplicate"] += 1
                return None
            if spec.match_signal is not None and (
                    frame.signals.get(spec.match_signal)
                    != self._open[spec.opener].signals.get(spec.match_signal)):
                self.stats["mismatch"] += 1
                return None
            self._open[frame.name] = frame
        else:
            return None
        if len(self._open) == 1 + len(spec.members):
            done = GroupSample(spec.name, MappingProxyType(self._open))
            self._open = None
            self.stats["complete"] += 1
            return done
        return None

    def _close_incomplete(self) -> None:
        if self._open is not None:
            self.stats["incomplete"] += 1
            self._open = None


# ---------------------------------------------------------------- CAN FD packing
def fd_pack(frames: Sequence[can.Message]) -> list[can.Message]:
    """Pack classic 8-byte frames, in order, into as few FD frames as possible."""
    out = []
    for i in range(0, len(frames), FD_MAX_RECORDS):
        chunk = frames[i:i + FD_MAX_RECORDS]
        buf = bytearray()
        for f in chunk:
            data = bytes(f.data)
            if len(data) != CLASSIC_DLC or f.is_extended_id or f.arbitration_id > 0x7FF:
                raise ValueError("only classic 11-bit, 8-byte frames can be FD-packed")
            buf += f.arbitration_id.to_bytes(2, "little") + data
        size = next(n for n in _FD_LENGTHS if n >= len(buf))
        if size - len(buf) >= FD_RECORD_BYTES:
            buf += FD_END_ID.to_bytes(2, "little")
        buf += b"\xff" * (size - len(buf))
        out.append(can.Message(arbitration_id=FD_PACK_ID, data=bytes(buf), is_fd=True,
                               is_extended_id=False, timestamp=chunk[0].timestamp))
    return out


def fd_unpack(frame: can.Message) -> list[can.Message]:
    """Inverse of ``fd_pack``; a frame that is not an FD pack is returned as is."""
    if frame.arbitration_id != FD_PACK_ID or frame.is_extended_id:
        return [frame]
    data = bytes(frame.data)
    out = []
    for i in range(0, len(data) - FD_RECORD_BYTES + 1, FD_RECORD_BYTES):
        arb = int.from_bytes(data[i:i + 2], "little")
        if arb > 0x7FF:
            break
        out.append(can.Message(arbitration_id=arb, data=data[i + 2:i + FD_RECORD_BYTES],
                               is_extended_id=False, timestamp=frame.timestamp))
    return out


# ------------------------------------------------------------------ bus load
def classic_frame_bits_worst(n_bytes: int) -> int:
    """Worst-case bits on the wire of a classic 11-bit-id frame with n data bytes.

    8n + 44 + floor((34 + 8n - 1) / 4): 44 bits of frame overhead (SOF to end
    of frame) plus the worst-case stuff bits over the 34 + 8n stuffable bits
    (Tindell & Burns 1994; Davis et al. 2007, eq. 2, whose 47 adds the 3-bit
    interframe space, which this figure leaves out).  132 bits for 8 bytes.
    """
    return 8 * n_bytes + 44 + (34 + 8 * n_bytes - 1) // 4


def bus_load(frames_per_second_by_message: Mapping[str, float], bitrate: int = 1_000_000,
             n_bytes: int | Mapping[str, int] = CLASSIC_DLC) -> float:
    """Worst-case bus utilisation (0..1) for classic frames at the given rates."""
    bits = 0.0
    for name, fps in frames_per_second_by_message.items():
        n = n_bytes[name] if isinstance(n_bytes, Mapping) else n_bytes
        bits += fps * classic_frame_bits_worst(n)
    return bits / float(bitrate)


def iter_decoded(codec: CanCodec, frames: Iterable[can.Message]):
    """Decode frames (unpacking FD packs), skipping the ones the codec drops."""
    for f in frames:
        for c in fd_unpack(f):
            d = codec.decode(c)
            if d is not None:
                yield d
