"""Faults injected during a run by a signed MAV_CMD_INJECT_FAILURE, as in PX4 SITL.

Owns the bench's own end of the ground link for fault injection. The bench listens
itself, on a MAVLink endpoint of its own (component `INJECT_COMPONENT_ID` of the run's
system), rather than having the flight software forward the command over the
lockstep, because:
the bench is what knows which unit × type it implements (bench.scenario.faults, the
list a refusal quotes; the flight software may import only the wire contract), a
foreign flight software under test need not carry (or be trusted to carry) faults
against itself, and no message has to be added to the wire contract for it. A
command is acted on only when MAVLink 2 signed with the run's key (the one the
bench wrote for the flight software, read from its private file); unsigned or
wrongly signed it is refused and counted. A unit × type the bench does not implement
is refused with the list of what it does (PX4 accepts combinations its simulator
ignores; this bench does not). An accepted one is queued and armed by the fault
layer at the next tick boundary (`FaultLayer.inject`), so it is a row of
faults.parquet like a planned one, with the tick it took effect.
"""

from __future__ import annotations

from bench.scenario.faults import PX4_FAILURE_TYPES, PX4_FAILURE_UNITS, check_fault, from_inject_failure, px4_enum_values

MAV_CMD_INJECT_FAILURE = 420      # common.xml
INJECT_COMPONENT_ID = 25          # the bench's component on the run's system (MAV_COMP_ID_USER1)


def refusal_text(failure_unit: float, failure_type: float) -> str:
    """The refusal a ground station sees (a STATUSTEXT carries 200 characters): what was
    asked and every FAILURE_UNIT and FAILURE_TYPE implemented, by name and number."""
    values = px4_enum_values()
    units = " ".join(f"{n.removeprefix('FAILURE_UNIT_').removeprefix('SENSOR_')}={values[n]}"
                     for n in PX4_FAILURE_UNITS)
    types = " ".join(f"{n.removeprefix('FAILURE_TYPE_')}={values[n]}" for n in PX4_FAILURE_TYPES)
    return (f"inject {failure_unit:g}/{failure_type:g} refused; units {units}; types {types}; "
            "MOTOR: OFF, instance wheel+1")


class FailureInjection:
    """The handler of MAV_CMD_INJECT_FAILURE on a MAVLink endpoint, and its queue.

    `attach(endpoint)` registers it (signed only: `changes_spacecraft`); `take()`
    returns the accepted injections since the last call, (unit, type, parameters),
    for the fault layer to arm at the tick boundary it is called at."""

    def __init__(self):
        self.last_refusal = ""   # the long form of the last refusal (the STATUSTEXT is the short one)
        self.pending: list[tuple[str, str, dict]] = []
        self.accepted = 0
        self.refused = 0

    def attach(self, endpoint) -> None:
        endpoint.register_command(MAV_CMD_INJECT_FAILURE, self.handle, changes_spacecraft=True)

    def handle(self, cmd):
        from protocols.mavlink_link import mavlink as D
        try:
            unit, kind, params = from_inject_failure(int(cmd.param1), int(cmd.param2), int(cmd.param3))
        except (ValueError, OverflowError) as err:   # OverflowError: an infinite param
            self.refused += 1
            self.last_refusal = str(err)
            return D.MAV_RESULT_DENIED, refusal_text(cmd.param1, cmd.param2)
        resolved, problems = check_fault(unit, kind, params)
        if problems:
            self.refused += 1
            return D.MAV_RESULT_DENIED, "; ".join(f"{k}: {m}" for k, m in problems)
        self.pending.append((unit, kind, resolved))
        self.accepted += 1
        return D.MAV_RESULT_ACCEPTED

    def take(self) -> list[tuple[str, str, dict]]:
        out, self.pending = self.pending, []
        return out


INJECT_PORT_OFFSET = 5   # inside an instance's stride of 10 ports (bench.run.processes.MAVLINK_PORT_STRIDE)


class InjectionLink:
    """The bench's endpoint of one run: `udpin` on the ground port of the flight
    software's link + INJECT_PORT_OFFSET, the run's system id, component
    INJECT_COMPONENT_ID, the run's signing key (from the passphrase file the bench
    wrote). `poll()` serves it and returns the injections accepted since."""

    def __init__(self, mavlink_plan: dict):
        from protocols.mavlink_link import MavlinkEndpoint, load_signing_key, parse_mavlink_url
        port = parse_mavlink_url(mavlink_plan["ground_url"]).port
        self.url = f"udpin:{mavlink_plan['bind']}:{port + INJECT_PORT_OFFSET}"
        key = load_signing_key(mavlink_plan["signing_passphrase_file"], passphrase=True)
        self.endpoint = MavlinkEndpoint(self.url, system_id=mavlink_plan["system_id"],
                                        component_id=INJECT_COMPONENT_ID, secret_key=key, heartbeat_period_s=0.0,
                                        bind_address=mavlink_plan["bind"])
        self.injection = FailureInjection()
        self.injection.attach(self.endpoint)

    def poll(self) -> list[tuple[str, str, dict]]:
        self.endpoint.poll()
        return self.injection.take()

    def summary(self) -> dict:
        return {"url": self.url, "accepted": self.injection.accepted, "refused": self.injection.refused,
                "mavlink": {str(k): int(v) for k, v in dict(self.endpoint.stats).items()}}

    def close(self) -> None:
        self.endpoint.close()
