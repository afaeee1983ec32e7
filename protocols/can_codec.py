"""CAN codec: the only code that turns signal values into frame bytes and back.

It owns the loaded CAN database (``protocols/cubesat.dbc``, through cantools) and
everything built directly on it: encoding raw integer signals into ``can.Message``
frames, decoding frames back into raw integers without ever raising (bad frames
are counted by reason and dropped), both through per-message packers compiled
once from the database (each signal's bit position, byte order, width and
signedness as a shift and a mask on the payload read as one integer: no
per-frame work in cantools), the raw <-> physical conversion used by the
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
import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Iterable, Mapping, NamedTuple, Sequence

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
_FD_RECORD = struct.Struct("<H8s")
_FD_END = FD_END_ID.to_bytes(2, "little")
# bytes of n records -> the FD frame length that holds them
_FD_SIZE = {FD_RECORD_BYTES * k: next(n for n in _FD_LENGTHS if n >= FD_RECORD_BYTES * k)
            for k in range(1, FD_MAX_RECORDS + 1)}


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


@dataclass(frozen=True, slots=True)
class _Field:
    """Where one DBC signal sits in its message's payload read as one integer.

    A little-endian (Intel) signal of ``length`` bits starting at DBC bit ``start``
    is ``(int.from_bytes(payload, "little") >> start) & mask``.  A big-endian
    (Motorola) signal's DBC start bit is its most significant bit in the DBC's
    sawtooth numbering; in network order (bit 0 = MSB of byte 0) that is bit
    m = 8 (start // 8) + 7 - start % 8, so in ``int.from_bytes(payload, "big")``
    its least significant bit is bit 8 n_bytes - m - length (the DBC format's
    numbering, as cantools implements it).  Signed signals are two's complement: a
    field above ``mask >> 1`` stands for ``field - (mask + 1)``.
    """

    name: str
    shift: int
    mask: int
    big_endian: bool
    signed: bool
    raw_min: int
    raw_max: int

    @property
    def narrower_than_field(self) -> bool:
        """True when the DBC's [min|max] excludes some values the bits can hold
        (e.g. GPS_TIME.fix 0..2 in 2 bits): only those need a check on decode."""
        field_lo = -((self.mask + 1) >> 1) if self.signed else 0
        field_hi = self.mask >> 1 if self.signed else self.mask
        return self.raw_min > field_lo or self.raw_max < field_hi


class _Packer:
    """One message's encoder and decoder, compiled once from the database.

    ``decode_word(data)`` returns the raw signals of a payload of the right
    length as a dict in the DBC's signal order (cantools's order), or None when a
    value is outside the DBC limits.  ``pack(raw)`` returns the payload of a
    complete mapping of plain ``int`` values inside their limits and None for
    anything else, which ``CanCodec`` then runs through its checking encoder for
    the exact error.  Both are straight-line Python generated from the fields
    (``source`` holds the text), as ``collections.namedtuple`` and ``dataclasses``
    build their methods: one shift and mask per signal, no loop, no lookup.
    """

    __slots__ = ("name", "frame_id", "length", "fields", "by_name", "source", "decode_word", "pack")

    def __init__(self, msg):
        if msg.is_multiplexed():
            raise ValueError(f"{msg.name}: multiplexed messages are not part of the wire contract")
        self.name, self.frame_id, self.length = msg.name, msg.frame_id, msg.length
        n_bits = 8 * msg.length
        fields = []
        for sig in msg.signals:
            if sig.is_float:
                raise ValueError(f"{msg.name}.{sig.name}: float signals are not part of the wire "
                                 f"contract (raw integers are)")
            big = sig.byte_order == "big_endian"
            if big:
                shift = n_bits - (8 * (sig.start // 8) + 7 - sig.start % 8) - sig.length
            else:
                shift = sig.start
            if shift < 0 or shift + sig.length > n_bits:
                raise ValueError(f"{msg.name}.{sig.name}: signal does not fit in {msg.length} bytes")
            lo, hi = _raw_limits(sig)
            fields.append(_Field(sig.name, shift, (1 << sig.length) - 1, big, bool(sig.is_signed), lo, hi))
        self.fields = tuple(fields)
        self.by_name = MappingProxyType({f.name: f for f in fields})
        self.source = self._decoder_source() + "\n" + self._packer_source()
        namespace: dict = {}
        exec(compile(self.source, f"<can_codec {msg.name}>", "exec"), namespace)
        self.decode_word, self.pack = namespace["decode_word"], namespace["pack"]

    def _decoder_source(self) -> str:
        lines = ["def decode_word(data):",
                 "    le = int.from_bytes(data, 'little')"]
        if any(f.big_endian for f in self.fields):
            lines.append("    be = int.from_bytes(data, 'big')")
        for i, f in enumerate(self.fields):
            word = "be" if f.big_endian else "le"
            lines.append(f"    v{i} = ({word} >> {f.shift}) & {f.mask:#x}" if f.shift else
                         f"    v{i} = {word} & {f.mask:#x}")
            if f.signed:
                lines.append(f"    if v{i} > {f.mask >> 1:#x}:")
                lines.append(f"        v{i} -= {f.mask + 1:#x}")
            if f.narrower_than_field:
                lines.append(f"    if v{i} < {f.raw_min} or v{i} > {f.raw_max}:")
                lines.append("        return None")
        lines.append("    return {" + ", ".join(f"{f.name!r}: v{i}" for i, f in enumerate(self.fields)) + "}")
        return "\n".join(lines) + "\n"

    def _packer_source(self) -> str:
        fs = self.fields
        v = [f"v{i}" for i in range(len(fs))]
        lines = ["def pack(raw):",
                 f"    if len(raw) != {len(fs)}:",
                 "        return None",
                 "    try:"]
        lines += [f"        {v[i]} = raw[{f.name!r}]" for i, f in enumerate(fs)]
        lines += ["    except KeyError:",
                  "        return None"]
        # plain ints only: numpy integers and bools take the checking path (a numpy
        # int16 shifted left would wrap silently)
        lines.append("    if not (" + " and ".join(f"type({x}) is int" for x in v) + "):")
        lines.append("        return None")
        lines.append("    if not (" + " and ".join(f"{f.raw_min} <= {v[i]} <= {f.raw_max}"
                                               for i, f in enumerate(fs)) + "):")
        lines.append("        return None")

        def word(big: bool) -> str:
            terms = [(f"({v[i]} & {f.mask:#x}) << {f.shift}" if f.shift else f"({v[i]} & {f.mask:#x})")
                     for i, f in enumerate(fs) if f.big_endian == big]
            return " | ".join(terms) if terms else "0"

        lines.append(f"    le = {word(False)}")
        if any(f.big_endian for f in fs):
            lines.append(f"    le |= int.from_bytes(({word(True)}).to_bytes({self.length}, 'big'), 'little')")
        lines.append(f"    return le.to_bytes({self.length}, 'little')")
        return "\n".join(lines) + "\n"


def quantise(x, factor, offset, lo, hi):
    """The raw count of physical value ``x``: ``(x - offset) / factor`` to the nearest
    integer, ties away from zero (what a C flight computer's lround() does, so both
    ends of a foreign link quantise alike), held within ``[lo, hi]`` (an actuator
    command saturates like the device would).

    The one rounding of every encoder: ``CanCodec.from_physical`` calls it, compiled
    loops call ``quantise_kernel``, this same function compiled with numba. Holding
    the quotient in the integer limits before rounding gives the rounding's result
    clamped (rounding is monotonic and the limits are integers) and keeps a compiled
    integer from overflowing; ``lo``/``hi`` may be infinite for no limit."""
    q = (x - offset) / factor
    if q < lo:
        q = lo
    elif q > hi:
        q = hi
    return math.floor(q + 0.5) if q >= 0.0 else -math.floor(-q + 0.5)


def __getattr__(name: str):
    # quantise_kernel is compiled on first use only: a foreign process that encodes
    # through CanCodec never imports numba
    if name == "quantise_kernel":
        from numba import njit
        kernel = globals()["quantise_kernel"] = njit(cache=True)(quantise)
        return kernel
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
        self._packers = {m.name: _Packer(m) for m in db.messages}
        self._packers_by_id = {p.frame_id: p for p in self._packers.values()}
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
    def _payload(p: _Packer, raw_signals: Mapping[str, int]) -> bytes:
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
    record = _FD_RECORD.pack
    for i in range(0, len(frames), FD_MAX_RECORDS):
        chunk = frames[i:i + FD_MAX_RECORDS]
        records = []
        for f in chunk:
            data = f.data
            if len(data) != CLASSIC_DLC or f.is_extended_id or f.arbitration_id > 0x7FF:
                raise ValueError("only classic 11-bit, 8-byte frames can be FD-packed")
            records.append(record(f.arbitration_id, data))
        n = FD_RECORD_BYTES * len(records)
        size = _FD_SIZE[n]
        if size - n >= FD_RECORD_BYTES:
            records.append(_FD_END)
            n += 2
        records.append(b"\xff" * (size - n))
        out.append(can.Message(arbitration_id=FD_PACK_ID, data=b"".join(records), is_fd=True,
                               is_extended_id=False, timestamp=chunk[0].timestamp))
    return out


def fd_unpack(frame: can.Message) -> list[can.Message]:
    """Inverse of ``fd_pack``; a frame that is not an FD pack is returned as is."""
    if frame.arbitration_id != FD_PACK_ID or frame.is_extended_id:
        return [frame]
    data = bytes(frame.data)
    ts = frame.timestamp
    out = []
    for i in range(0, len(data) - FD_RECORD_BYTES + 1, FD_RECORD_BYTES):
        arb = data[i] | data[i + 1] << 8   # u16 little-endian
        if arb > 0x7FF:
            break
        out.append(can.Message(arbitration_id=arb, data=data[i + 2:i + FD_RECORD_BYTES],
                               is_extended_id=False, timestamp=ts))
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
