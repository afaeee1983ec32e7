"""Fuzzing of the MAVLink handlers with a reduced count (the 1e5-input run is
benchmarks/fuzz_mavlink.py): no exception escapes the endpoint, none is caught inside
it either (that would be a handler bug), nothing accepted leaves the flight software
with a non-finite value, and every input is accounted for.

References: the invariants of issue 13 ("no exception escapes, every bad input
counted"); hypothesis for the property tests; MAVLink 2 framing (0xFD, 10-byte
header, 2-byte CRC, 13-byte signature).
"""
from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmarks import fuzz_mavlink
from firmware_sim import params as fsw_params
from firmware_sim.config import FswConfig
from firmware_sim.core import FlightSoftware
from firmware_sim.process import MAV_CMD_BURN, MAV_CMD_DO_SET_MODE, attach_mavlink
from protocols.mavlink import cubesat as D
from protocols.mavlink_link import MavlinkEndpoint, ParamTable

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=32)


@pytest.fixture(scope="module")
def link():
    fsw = FlightSoftware(FswConfig())
    fsw.cycle(0, 0, [])
    mav = attach_mavlink(fsw, "udpout:127.0.0.1:9", None, fuzz_mavlink.KEY)
    mav.send = lambda msg: msg.pack(mav.mav)
    try:
        yield fsw, mav
    finally:
        mav.close()


@pytest.fixture(scope="module")
def sender():
    return fuzz_mavlink.Sender()


@SETTINGS
@given(data=st.binary(max_size=2048))
def test_random_bytes_never_raise(link, data):
    fsw, mav = link
    mav.handle_datagram(data)
    assert mav.stats["handler_error"] == 0


@SETTINGS
@given(how=st.sampled_from(["signed", "wrong", "unsigned"]),
       name=st.sampled_from([p for p, _ in fsw_params.PARAMS] + ["NOPE"]), value=ANY_FLOAT)
def test_param_set_applies_only_signed_values_in_range(link, sender, how, name, value):
    fsw, mav = link
    before = dict(mav.stats)
    mav.handle_datagram(sender.pack(how, lambda t: t.param_set_encode(1, 1, name.encode(), value, 9)))
    applied = mav.stats["param_set"] - before.get("param_set", 0)
    lo, hi = fsw_params.ranges(FswConfig()).get(name, (0.0, -1.0))
    if applied:
        assert how == "signed" and math.isfinite(value) and lo <= value <= hi * (1 + 1e-7)
    else:
        assert mav.stats["refused"] == before.get("refused", 0) + 1
    fsw.pending.clear()   # the table's values are checked, not flown, here


@SETTINGS
@given(how=st.sampled_from(["signed", "wrong", "unsigned"]), command=st.sampled_from([MAV_CMD_BURN, MAV_CMD_DO_SET_MODE]),
       p=st.lists(ANY_FLOAT, min_size=7, max_size=7))
def test_commands_are_answered_once_and_queue_only_finite_values(link, sender, how, command, p):
    fsw, mav = link
    acks = []
    mav.send = lambda msg: acks.append(msg) if msg.get_type() == "COMMAND_ACK" else None
    try:
        mav.handle_datagram(sender.pack(how, lambda t: t.command_long_encode(1, 1, command, 0, *p)))
    finally:
        mav.send = lambda msg: msg.pack(mav.mav)
    assert len(acks) == 1
    if acks[0].result == D.MAV_RESULT_ACCEPTED:
        assert how == "signed"
        kind, *args = fsw.pending[-1]
        if kind == "burn":
            b = args[0]
            assert all(math.isfinite(v) for v in (b.duration_s, b.thrust_N, b.start_s))
            assert 0 < b.thrust_N <= fsw.cfg.thrust_max_N
    else:
        assert fsw.pending == []
    fsw.pending.clear()


def test_every_prefix_of_a_signed_packet_is_dropped_and_counted(sender):
    """Every prefix of a signed packet is dropped and counted, the whole one accepted."""
    calls = []
    ep = MavlinkEndpoint("udpout:127.0.0.1:9", secret_key=fuzz_mavlink.KEY, params=ParamTable(), heartbeat_period_s=0)
    ep.send = lambda msg: None
    ep.register_command(D.MAV_CMD_DO_SET_MODE, lambda c: calls.append(c) or D.MAV_RESULT_ACCEPTED)
    try:
        buf = sender.pack("signed", lambda t: t.command_long_encode(1, 1, 176, 0, 1, 2, 0, 0, 0, 0, 0))
        for n in range(1, len(buf)):
            ep.handle_datagram(buf[:n])
        assert calls == [] and ep.stats["truncated"] + ep.stats["bad_data"] == len(buf) - 1
        ep.handle_datagram(buf)
        assert len(calls) == 1
    finally:
        ep.close()


def test_fuzz_benchmark_reduced():
    """The benchmark's own generator (signed, wrong key, unsigned, replayed, mutated), 2000 inputs."""
    fig = fuzz_mavlink.run(2000, seed=1)
    assert fig["inputs"] == 2000 == fig["accepted"] + fig["refused"] + fig["dropped"] + fig["ignored"]
    assert fig["exceptions_escaped"] == 0 and fig["handler_errors"] == 0 and fig["crashes"] == 0
    assert fig["accepted"] > 0 and fig["refused"] > 0 and fig["dropped"] > 0
    for reason in ("unsigned", "bad_signature", "replay", "range", "invalid"):
        assert fig["refused_by_reason"].get(reason, 0) > 0, reason
