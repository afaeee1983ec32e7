"""Frames on the wire beyond one classic frame: CAN FD packing and the bus load.

It owns the optional CAN FD packing mode (several classic 8-byte payloads as
records in one 64-byte FD frame, and back) and the worst-case bus-load figure of
classic frames at given rates.  Both depend only on frame sizes and ids, not on
the database.
"""
from __future__ import annotations

import struct
from typing import Mapping, Sequence

import can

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
