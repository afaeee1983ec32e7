"""Compiled CAN packers and the codec's one rounding.

It owns how one DBC message's signals sit in its payload (``FieldLayout``: a shift
and a mask on the payload read as one integer, either byte order, two's complement),
the straight-line encoder and decoder generated once per message from those
fields (``MessagePacker``), each signal's raw limits (``raw_limits``), and
``quantise``, the rounding of a physical value to a raw count that every encoder
uses, with its numba twin ``quantise_kernel`` compiled on first use.  It knows
nothing of files or of python-can: ``protocols.can_codec`` loads the database and
builds a ``MessagePacker`` per message.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType


def raw_limits(sig) -> tuple[int, int]:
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
class FieldLayout:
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


class MessagePacker:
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
            lo, hi = raw_limits(sig)
            fields.append(FieldLayout(sig.name, shift, (1 << sig.length) - 1, big, bool(sig.is_signed), lo, hi))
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

