"""Unit tests of the multi-frame sample assemblers and the CAN FD packing mode.

References: the CAN message table (GPS sample = GPS_TIME then GPS_POS_XY,
GPS_POS_Z_VX, GPS_VEL_YZ in the same tick; IMU sample = GYRO then ACCEL with
the same seq); the FD packing layout of docs/interface.md (records of u16 LE id
+ 8 bytes, end marker 0xFFFF, 0xFF padding, FD lengths of ISO 11898-1:2015).
"""
import can
import numpy as np
import pytest

from protocols.can_codec import (CanCodec, FD_PACK_ID, GPS_GROUP, IMU_GROUP, GroupAssembler,
                                 fd_pack, fd_unpack, iter_decoded)
from protocols.traffic import random_raw

CODEC = CanCodec()
RNG = np.random.default_rng(20261213)


def frame(name, **over):
    raw = random_raw(CODEC, name, RNG)
    raw.update(over)
    return CODEC.decode(CODEC.encode(name, raw))


def test_gps_group_complete_and_incomplete():
    """Four frames in order give one sample; a missing member before the next SYNC or
    GPS_TIME counts as incomplete; a member without GPS_TIME is an orphan."""
    asm = GroupAssembler(GPS_GROUP)
    t = frame("GPS_TIME")
    parts = [frame("GPS_POS_XY"), frame("GPS_POS_Z_VX"), frame("GPS_VEL_YZ")]
    assert asm.push(t) is None
    assert asm.push(parts[0]) is None and asm.push(parts[1]) is None
    sample = asm.push(parts[2])
    assert sample is not None and list(sample.frames) == ["GPS_TIME", "GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ"]
    assert sample.merged()["GPS_POS_XY.x"] == parts[0].signals["x"]
    assert sample.merged()["GPS_TIME.tow_ms"] == t.signals["tow_ms"]
    # incomplete: SYNC arrives with the group open
    asm.push(frame("GPS_TIME")); asm.push(frame("GPS_POS_XY"))
    asm.push(frame("SYNC"))
    # orphan: member with no open group
    assert asm.push(frame("GPS_POS_Z_VX")) is None
    # incomplete: a new GPS_TIME re-opens
    asm.push(frame("GPS_TIME")); asm.push(frame("GPS_TIME"))
    for p in parts:
        out = asm.push(p)
    assert out is not None
    assert dict(asm.stats) == {"complete": 2, "incomplete": 2, "orphan": 1}


def test_imu_pair_requires_same_seq():
    """ACCEL pairs with the GYRO of the same seq only."""
    asm = GroupAssembler(IMU_GROUP)
    asm.push(frame("GYRO", seq=5))
    assert asm.push(frame("ACCEL", seq=6)) is None
    s = asm.push(frame("ACCEL", seq=5))
    assert s is not None and s.frames["ACCEL"].signals["seq"] == s.frames["GYRO"].signals["seq"] == 5
    assert dict(asm.stats) == {"mismatch": 1, "complete": 1}


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 7, 13, 14])
def test_fd_pack_round_trip(n):
    """n classic frames -> ceil(n/6) FD frames of valid FD lengths -> the same frames in order."""
    names = list(CODEC.messages)
    frames = [CODEC.encode(names[i % len(names)], random_raw(CODEC, names[i % len(names)], RNG))
              for i in range(n)]
    packed = fd_pack(frames)
    assert len(packed) == -(-n // 6)
    for p in packed:
        assert p.is_fd and p.arbitration_id == FD_PACK_ID
        assert len(p.data) in (8, 12, 16, 20, 24, 32, 48, 64)
    out = [f for p in packed for f in fd_unpack(p)]
    assert [(f.arbitration_id, bytes(f.data)) for f in out] == \
        [(f.arbitration_id, bytes(f.data)) for f in frames]
    assert [d.name for d in iter_decoded(CODEC, packed)] == [names[i % len(names)] for i in range(n)]


def test_fd_pack_layout_literal():
    """Hand-built layout: MAG (0x110) + GYRO (0x130) -> 20 bytes, FD length 20, no marker."""
    a = can.Message(arbitration_id=0x110, data=bytes(range(8)), is_extended_id=False)
    b = can.Message(arbitration_id=0x130, data=bytes(range(8, 16)), is_extended_id=False)
    (p,) = fd_pack([a, b])
    assert bytes(p.data) == bytes.fromhex("1001 0001020304050607 3001 08090a0b0c0d0e0f")
    # five records = 50 bytes -> FD length 64 with the 0xFFFF end marker then 0xFF padding
    (q,) = fd_pack([a] * 5)
    assert len(q.data) == 64 and bytes(q.data[50:52]) == b"\xff\xff"
    assert len(fd_unpack(q)) == 5
