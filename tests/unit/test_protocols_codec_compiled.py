"""The compiled packers of protocols/can_codec.py against cantools, bit for bit.

Reference: cantools 45.1.0 (an independent implementation of the DBC format):
``Message.encode(raw, scaling=False, strict=False)`` for the payload bytes and
``Message.decode(payload, decode_choices=False, scaling=False)`` for the raw
signals, on every message of protocols/cubesat.dbc and on a test database with
big-endian (Motorola) signals, which cubesat.dbc does not use.  The receive
contract of docs/interface.md ("Receivers must drop, never crash on, frames with
an unknown id, a length other than 8 or a value outside the DBC range") is the
reference for the drop reasons: a reference decoder built on cantools plus the
DBC [min|max] check must agree with ``CanCodec.decode`` on arbitrary frames.
"""
import can
import cantools
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from protocols.can_codec import DBC_PATH, CanCodec

DB = cantools.database.load_file(str(DBC_PATH), strict=True)
CODEC = CanCodec()
NAMES = sorted(m.name for m in DB.messages)

# Big-endian and mixed-order signals, signed and unsigned, crossing byte
# boundaries, with a narrowed [min|max]: the layouts the cubesat DBC does not have.
MOTOROLA_DBC = '''VERSION ""
BU_: A B
BO_ 100 BE_MIX: 8 A
 SG_ s12 : 7|12@0- (1,0) [-2048|2047] "" B
 SG_ u20 : 11|20@0+ (1,0) [0|1048575] "" B
 SG_ le9 : 32|9@1- (1,0) [-256|255] "" B
 SG_ u3 : 41|3@1+ (1,0) [0|5] "" B
 SG_ be10 : 55|10@0+ (0.5,0) [0|511.5] "" B
BO_ 101 BE_FULL: 8 A
 SG_ w64 : 7|64@0+ (1,0) [0|18446744073709551615] "" B
BO_ 102 SHORT: 3 A
 SG_ a : 7|5@0+ (1,0) [0|31] "" B
 SG_ b : 2|11@0- (1,0) [-1024|1023] "" B
 SG_ c : 16|8@1+ (1,0) [0|255] "" B
'''


@pytest.fixture(scope="module")
def motorola(tmp_path_factory):
    path = tmp_path_factory.mktemp("dbc") / "motorola.dbc"
    path.write_text(MOTOROLA_DBC)
    return CanCodec(path), cantools.database.load_file(str(path), strict=True)


def _raw_strategy(codec, name):
    sigs = codec.messages[name].signals
    return st.fixed_dictionaries({
        s.name: st.one_of(st.sampled_from([s.raw_min, s.raw_max]), st.integers(s.raw_min, s.raw_max))
        for s in sigs})


def _reference_decode(db, codec, arbitration_id, data):
    """(reason, raw): cantools decode plus the DBC range check, as the contract reads."""
    try:
        msg = db.get_message_by_frame_id(arbitration_id)
    except KeyError:
        return "unknown_id", None
    if len(data) != msg.length:
        return "wrong_length", None
    raw = msg.decode(bytes(data), decode_choices=False, scaling=False)
    for s in codec.messages[msg.name].signals:
        if not s.raw_min <= raw[s.name] <= s.raw_max:
            return "out_of_range", None
    return "decoded", raw


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_encode_and_decode_match_cantools_on_every_message(name, data):
    """Random valid raw values (biased to the limits): same bytes as cantools's encoder,
    and decoding them gives cantools's raw dict, in the same key order."""
    raw = data.draw(_raw_strategy(CODEC, name))
    msg = DB.get_message_by_name(name)
    expected = msg.encode(raw, scaling=False, strict=False)
    frame = CODEC.encode(name, raw)
    assert bytes(frame.data) == expected
    assert frame.arbitration_id == msg.frame_id and not frame.is_extended_id
    assert CODEC.encode_payload(name, raw) == expected
    d = CODEC.decode(frame)
    ref = msg.decode(expected, decode_choices=False, scaling=False)
    assert d is not None and list(d.signals.items()) == list(ref.items())


@settings(max_examples=400, deadline=None)
@given(arbitration_id=st.one_of(st.sampled_from(sorted(m.frame_id for m in DB.messages)),
                                st.integers(0, 0x7FF)),
       data=st.one_of(st.binary(min_size=8, max_size=8), st.binary(min_size=0, max_size=12)))
def test_arbitrary_frames_decode_or_drop_like_the_reference(arbitration_id, data):
    """Any id and payload: decoded to cantools's raw values, or dropped and counted
    under the reason the reference decoder gives; never raised."""
    before = dict(CODEC.stats)
    reason, raw = _reference_decode(DB, CODEC, arbitration_id, data)
    d = CODEC.decode(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))
    after = dict(CODEC.stats)
    assert {k: n - before.get(k, 0) for k, n in after.items() if n != before.get(k, 0)} == {reason: 1}
    if raw is None:
        assert d is None
    else:
        assert list(d.signals.items()) == list(raw.items())
        assert d.name == DB.get_message_by_frame_id(arbitration_id).name


def test_every_narrowed_signal_out_of_range_is_dropped():
    """The only cubesat.dbc signal whose [min|max] is narrower than its bits is
    GPS_TIME.fix (0..2 in 2 bits, docs/interface.md): fix = 3 is dropped as
    out_of_range, fix = 2 decodes."""
    narrowed = [(p.name, f.name) for p in CODEC._packers.values() for f in p.fields if f.narrower_than_field]
    assert narrowed == [("GPS_TIME", "fix")]
    good = CODEC.encode("GPS_TIME", {"week": 1, "tow_ms": 2, "epoch_mod": 3, "seq": 4, "valid": 1,
                                     "fix": 2, "fault": 0})
    codec = CanCodec()
    bad = bytearray(good.data)
    bad[7] |= 0x60                                  # bits 61-62: fix = 3
    assert codec.decode(good).signals["fix"] == 2
    assert codec.decode(can.Message(arbitration_id=0x100, data=bad, is_extended_id=False)) is None
    assert codec.stats["out_of_range"] == 1 and codec.stats["decoded"] == 1


@pytest.mark.parametrize("name", ["BE_MIX", "BE_FULL", "SHORT"])
@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_big_endian_and_short_messages_match_cantools(motorola, name, data):
    """Motorola signals (sawtooth start bit = MSB), mixed with Intel ones, a 64-bit
    field, a 3-byte message: same bytes as cantools, same decoded values, and
    arbitrary payloads decode or drop as the reference does."""
    codec, db = motorola
    msg = db.get_message_by_name(name)
    raw = data.draw(_raw_strategy(codec, name))
    expected = msg.encode(raw, scaling=False, strict=False)
    assert codec.encode_payload(name, raw) == expected
    d = codec.decode(codec.encode(name, raw))
    assert list(d.signals.items()) == list(msg.decode(expected, decode_choices=False, scaling=False).items())
    payload = data.draw(st.binary(min_size=msg.length, max_size=msg.length))
    before = dict(codec.stats)
    reason, ref = _reference_decode(db, codec, msg.frame_id, payload)
    got = codec.decode(can.Message(arbitration_id=msg.frame_id, data=payload, is_extended_id=False))
    assert codec.stats[reason] == before.get(reason, 0) + 1
    assert (got is None) == (ref is None)
    if ref is not None:
        assert list(got.signals.items()) == list(ref.items())


def test_encoder_checks_are_those_of_the_contract():
    """The checking path behind the compiled packer: numpy ints and bools are integers,
    spare keys must be 0, floats, missing, extra and out-of-range values raise
    ValueError, an unknown message KeyError (protocols/can_codec.py, encode)."""
    raw = {"wx": 1, "wy": -1, "wz": 12345, "epoch_mod": 33, "seq": 0, "valid": 1, "saturated": 0, "fault": 1}
    golden = bytes.fromhex("0100ffff39302190")        # tests/unit/test_protocols_dbc.py GOLDEN["GYRO"]
    assert CODEC.encode_payload("GYRO", raw) == golden
    as_numpy = {k: np.int16(v) if k.startswith("w") else np.uint8(v) for k, v in raw.items()}
    assert CODEC.encode_payload("GYRO", as_numpy) == golden
    assert CODEC.encode_payload("GYRO", {**raw, "valid": True, "fault": True}) == golden
    assert CODEC.encode_payload("GYRO", {**raw, "spare": 0}) == golden
    for bad in ({**raw, "spare": 1}, {**raw, "wx": 1.0}, {**raw, "wx": 32768}, {**raw, "seq": -1},
                {k: v for k, v in raw.items() if k != "seq"}, {**raw, "bogus": 0}, {**raw, "wx": "1"}):
        with pytest.raises(ValueError):
            CODEC.encode("GYRO", bad)
    with pytest.raises(KeyError):
        CODEC.encode("NO_SUCH_MESSAGE", raw)


def test_frames_that_are_not_data_frames_are_dropped_and_counted():
    """Extended, remote and error frames, and objects that are no frame at all, are
    counted and dropped, never raised (docs/interface.md, receive contract)."""
    codec = CanCodec()
    payload = bytes(8)
    for kw in ({"is_extended_id": True}, {"is_remote_frame": True, "is_extended_id": False},
               {"is_error_frame": True, "is_extended_id": False}):
        assert codec.decode(can.Message(arbitration_id=0x010, data=payload, **kw)) is None
    assert codec.decode(None) is None
    assert codec.decode_payload(0x010, None) is None          # no payload at all
    assert codec.stats == {"extended_or_remote": 3, "undecodable": 2}
