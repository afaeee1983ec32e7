"""MAV_CMD_INJECT_FAILURE on the bench's own MAVLink endpoint (bench.run.inject), datagrams handed in.

References: MAVLink common.xml (MAV_CMD_INJECT_FAILURE = 420: param1 FAILURE_UNIT,
param2 FAILURE_TYPE, param3 instance; MAV_RESULT_ACCEPTED = 0, DENIED = 2), PX4 SITL's
failure injection (`failure <unit> <type>`), the design's security rule (every
message that changes the spacecraft, fault injection included, MAVLink 2 signed with
the run's key) and issue 15 (a unit x type the bench does not implement is refused
with the list of what is). An accepted injection becomes a plan entry the fault
layer arms at the next tick boundary: a row of faults.parquet.
"""

from __future__ import annotations

import pytest

from bench.run.faults import FaultLayer
from bench.run.inject import INJECT_COMPONENT_ID, MAV_CMD_INJECT_FAILURE, FailureInjection
from bench.scenario.faults import px4_enum_values
from protocols.mavlink import cubesat as D
from protocols.mavlink_link import MavlinkEndpoint, key_from_passphrase, signing_timestamp

KEY = key_from_passphrase("inject-test")
V = px4_enum_values()


def _command(key, unit, type_, instance=0) -> bytes:
    tx = D.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        tx.signing.secret_key, tx.signing.sign_outgoing = key, True
        tx.signing.timestamp, tx.signing.link_id = signing_timestamp(), 1
    return bytes(tx.command_long_encode(1, INJECT_COMPONENT_ID, MAV_CMD_INJECT_FAILURE, 0, float(unit),
                                        float(type_), float(instance), 0, 0, 0, 0).pack(tx))


@pytest.fixture
def endpoint():
    mav = MavlinkEndpoint("udpout:127.0.0.1:9", system_id=1, component_id=INJECT_COMPONENT_ID, secret_key=KEY,
                          heartbeat_period_s=0.0)
    inj = FailureInjection()
    inj.attach(mav)
    mav.sent = []
    mav.send = mav.sent.append
    try:
        yield mav, inj
    finally:
        mav.close()


def _acks(mav):
    return [m.result for m in mav.sent if m.get_type() == "COMMAND_ACK"]


def _text(mav):
    return "".join(m.text for m in mav.sent if m.get_type() == "STATUSTEXT")


def test_signed_accepted_and_armed_at_the_next_tick(endpoint):
    mav, inj = endpoint
    mav.handle_datagram(_command(KEY, V["FAILURE_UNIT_SENSOR_MAG"], V["FAILURE_TYPE_STUCK"]))
    assert _acks(mav) == [D.MAV_RESULT_ACCEPTED] and inj.accepted == 1
    (unit, kind, params), = inj.take()
    assert (unit, kind) == ("mag", "stuck")

    class _Mag:
        def __init__(self):
            self.added = []

        def add_fault(self, n, kind, params):
            self.added.append((n, kind))
            return object()

    mag = _Mag()
    layer = FaultLayer([], suite={"mag": mag}, actuators={}, run_seed=1, tick_us=100_000)
    layer.inject(42, unit, kind, params)
    layer.at_tick(41, 4_100_000)
    assert mag.added == []
    layer.at_tick(42, 4_200_000)
    assert mag.added == [(0, "stuck")]
    (row,) = layer.records()
    assert (row["unit"], row["type"], row["t_start_s"]) == ("mag", "stuck", pytest.approx(4.2))


def test_unsigned_refused_and_counted(endpoint):
    mav, inj = endpoint
    mav.handle_datagram(_command(None, V["FAILURE_UNIT_SENSOR_MAG"], V["FAILURE_TYPE_STUCK"]))
    assert _acks(mav) == [D.MAV_RESULT_DENIED] and inj.pending == [] and inj.accepted == 0
    assert "not signed" in _text(mav)
    wrong = key_from_passphrase("another run")
    mav.handle_datagram(_command(wrong, V["FAILURE_UNIT_SENSOR_MAG"], V["FAILURE_TYPE_STUCK"]))
    assert _acks(mav)[-1] == D.MAV_RESULT_DENIED and inj.pending == []


@pytest.mark.parametrize("unit, type_, instance", [
    ("FAILURE_UNIT_SENSOR_BARO", "FAILURE_TYPE_OFF", 0),       # no barometer on this bench
    ("FAILURE_UNIT_SYSTEM_MOTOR", "FAILURE_TYPE_STUCK", 1),    # a wheel fails off only
])
def test_not_implemented_refused_with_the_list(endpoint, unit, type_, instance):
    from pymavlink.dialects.v20 import common
    mav, inj = endpoint
    mav.handle_datagram(_command(KEY, getattr(common, unit), getattr(common, type_), instance))
    assert _acks(mav) == [D.MAV_RESULT_DENIED] and inj.pending == [] and inj.refused == 1
    text = _text(mav)
    for name in ("GYRO=0", "MAG=2", "GPS=4", "SYSTEM_MOTOR=101", "OFF=1", "STUCK=2", "INTERMITTENT=7",
                 "MOTOR: OFF"):
        assert name in text, (name, text)
    assert len(text) <= 200
