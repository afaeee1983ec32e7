"""The [[faults]] section: the fault plan of a run, each entry checked against what the bench implements.

An entry names a `unit` (a sensor: gps, mag, css, fss, imu, tach; an actuator device:
wheel_drive, thruster_unit, mtq_driver; the bus; or a process of a hil run: fsw,
ground_link, bus_server, `PROCESS_FAULTS`), a `type`, the sim time it starts
and optionally ends (`start_s`, `end_s`, s from the scenario epoch; no end: to the end
of the run) and its `parameters`. The device fault types and their parameters are the
devices' own (`sensors.faults`); the bus fault types are defined here (`BUS_FAULTS`)
and applied by the bench's fault layer (`bench.run.faults`). A unit × type the bench
does not implement is refused with the list of what is, a parameter that is unknown,
of the wrong kind or out of range is refused naming it and its range. Entries are a
list of tables, so `--set` and a campaign's `--vary` address them by index:
``faults.0.start_s``, ``faults.1.parameters.rate``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import Field, model_validator

from bench.scenario.base import MAX_DURATION_S, _rule, _Spec
from sensors.faults import ACTUATOR_FAULTS, DATA_CHANNELS, ERROR_CHANNELS, SENSOR_FAULTS, SENSOR_MESSAGES, FaultParam

_MESSAGES = FaultParam("messages", None, doc="message names hit; every message of the direction if absent")
_DIRECTION = FaultParam("str", "both", doc="to_fsw (sensor frames), to_devices (command frames) or both",
                        choices=("to_fsw", "to_devices", "both"))

BUS_FAULTS: dict[str, dict[str, FaultParam]] = {
    "loss": {"rate": FaultParam("float", None, 0.0, 1.0, "", "each frame lost with this probability",
                                required=True),
             "messages": _MESSAGES, "direction": _DIRECTION},
    "bit_flip": {"rate": FaultParam("float", 1.0, 0.0, 1.0, "", "each frame hit with this probability"),
                 "bits": FaultParam("int", 1, 1, 64, "", "payload bits flipped in a frame hit"),
                 "messages": _MESSAGES, "direction": _DIRECTION},
    "delay": {"delay_s": FaultParam("float", None, 0.0, 60.0, "s", "added to every frame (whole ticks, "
                                    "rounded up)", required=True),
              "jitter_s": FaultParam("float", 0.0, 0.0, 60.0, "s", "plus a uniform draw in [0, jitter_s]"),
              "messages": _MESSAGES, "direction": _DIRECTION},
    "babbling": {"message": FaultParam("str", None, doc="the id the babbling node floods", required=True),
                 "frames_per_tick": FaultParam("int", 10, 1, 50, "", "frames of random content per tick"),
                 "starve": FaultParam("bool", True, doc="frames of lower priority (higher id) in the same "
                                                        "direction lose every arbitration and are lost")},
    "bus_off": {"node": FaultParam("str", None, doc="a device: its frames (a sensor's) or the commands it "
                                                    "should hear (an actuator's) are lost", required=True)},
}

# the processes of a hil run: the flight computer (killed at start_s, or stopped and
# left to the watchdog), its ground link (the radio: every MAVLink message in and out
# dropped between start_s and end_s) and the bus relay the bench serves (killed)
PROCESS_FAULTS: dict[str, dict[str, dict[str, FaultParam]]] = {
    "fsw": {"crash": {},
            "hang": {"resume_after_s": FaultParam("float", None, 0.0, 600.0, "s", "wall seconds after which the "
                                                  "stopped process continues (SIGCONT) unless the watchdog has "
                                                  "restarted it; absent: only the watchdog ends the hang")}},
    "ground_link": {"lost": {}},
    "bus_server": {"killed": {}},
}
PROCESS_UNITS = tuple(PROCESS_FAULTS)

SENSOR_UNITS = tuple(DATA_CHANNELS)
ACTUATOR_UNITS = tuple(ACTUATOR_FAULTS)


def implemented() -> dict[str, tuple[str, ...]]:
    """Fault types implemented per unit: the list a refusal quotes."""
    out = {u: tuple(SENSOR_FAULTS) for u in SENSOR_UNITS}
    out.update({u: tuple(t) for u, t in ACTUATOR_FAULTS.items()})
    out["bus"] = tuple(BUS_FAULTS)
    out.update({u: tuple(t) for u, t in PROCESS_FAULTS.items()})
    return out


def fault_params(unit: str) -> dict[str, dict[str, FaultParam]]:
    if unit in SENSOR_UNITS:
        return SENSOR_FAULTS
    if unit == "bus":
        return BUS_FAULTS
    if unit in PROCESS_FAULTS:
        return PROCESS_FAULTS[unit]
    return ACTUATOR_FAULTS[unit]


def _command_messages() -> frozenset[str]:
    from protocols.lockstep import COMMAND_MESSAGES
    return COMMAND_MESSAGES


def sensor_messages() -> frozenset[str]:
    return frozenset(m for ms in SENSOR_MESSAGES.values() for m in ms)


def _value_problem(name: str, spec: FaultParam, value: Any, unit: str) -> str | None:
    """Why `value` is not a good `name` parameter, with the fix, or None."""
    def rng() -> str:
        return f"[{spec.lo:g}, {spec.hi:g}]{' ' + spec.unit if spec.unit else ''}"

    kind = spec.kind
    if kind in ("float", "int"):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and (kind == "float"
                                                                                  or isinstance(value, int))
        if not ok or not math.isfinite(value):
            return f"must be {'a whole number' if kind == 'int' else 'a number'} in {rng()}, got {value!r}"
        if not spec.lo <= value <= spec.hi:
            return f"{value!r} is outside {rng()} — give a value in that range"
        return None
    if kind == "bool":
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
    if kind == "str":
        if not isinstance(value, str):
            return f"must be a string, got {value!r}"
        if spec.choices and value not in spec.choices:
            return f"{value!r} is not one of {', '.join(spec.choices)}"
        return None
    if kind == "floats":
        values = value if isinstance(value, list) else [value]
        if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                 for v in values):
            return f"must be a number or a list of numbers, got {value!r}"
        return None
    if kind == "axes":
        n = len(DATA_CHANNELS[unit]) if unit in DATA_CHANNELS else 3
        if not (isinstance(value, list) and value and all(isinstance(a, int) and not isinstance(a, bool)
                                                          and 0 <= a < n for a in value)):
            return f"must be a list of channel indices 0..{n - 1}, got {value!r}"
        return None
    if kind == "messages":
        if not (isinstance(value, list) and value and all(isinstance(m, str) for m in value)):
            return f"must be a list of message names, got {value!r}"
        known = sensor_messages() | _command_messages()
        bad = [m for m in value if m not in known]
        if bad:
            return f"{bad} are not sensor or command messages; known: {', '.join(sorted(known))}"
        return None
    raise AssertionError(kind)


def check_fault(unit: str, type_: str, parameters: dict[str, Any]) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """(parameters with defaults filled in, problems as (key, message)) of one entry."""
    table = implemented()
    if unit not in table:
        return {}, [("unit", f"{unit!r} is not a fault unit; units: {', '.join(table)}")]
    if type_ not in table[unit]:
        listing = "; ".join([f"sensors ({', '.join(SENSOR_UNITS)}): {', '.join(SENSOR_FAULTS)}"]
                            + [f"{u}: {', '.join(t)}" for u, t in table.items() if u not in SENSOR_UNITS])
        return {}, [("type", f"{unit} has no fault type {type_!r}; implemented for {unit}: "
                             f"{', '.join(table[unit])} (all units — {listing})")]
    specs = fault_params(unit)[type_]
    problems = []
    for name in parameters:
        if name not in specs:
            problems.append((f"parameters.{name}", f"{unit} {type_} has no parameter {name!r}; its parameters: "
                                                   f"{', '.join(specs) or 'none'}"))
    out: dict[str, Any] = {}
    for name, spec in specs.items():
        if name not in parameters:
            if spec.required:
                problems.append((f"parameters.{name}", f"{unit} {type_} needs {name} ({spec.doc}) — add "
                                                       f"parameters = {{ {name} = ... }}"))
            out[name] = spec.default
            continue
        problem = _value_problem(name, spec, parameters[name], unit)
        if problem:
            problems.append((f"parameters.{name}", problem))
        out[name] = parameters[name]
    if problems:
        return out, problems
    problems += _entry_rules(unit, type_, out)
    return out, problems


def _entry_rules(unit: str, type_: str, p: dict[str, Any]) -> list[tuple[str, str]]:
    """Rules between a parameter and the unit it hits."""
    if type_ == "bias_step" and unit in ERROR_CHANNELS:
        sets = ERROR_CHANNELS[unit]
        channels = p["channels"] or next(iter(sets))
        if channels not in sets:
            return [("parameters.channels", f"{unit} has the channel sets {', '.join(sets)}, not {channels!r}")]
        n = len(p["bias"]) if isinstance(p["bias"], list) else 1
        if n not in (1, sets[channels]) and unit != "tach":
            return [("parameters.bias", f"{n} values for {unit}.{channels}, which has {sets[channels]} channels "
                                        f"— give one value or {sets[channels]}")]
    if unit == "bus" and type_ == "babbling":
        known = sensor_messages() | _command_messages()
        if p["message"] not in known:
            return [("parameters.message", f"{p['message']!r} is not a sensor or command message; known: "
                                           f"{', '.join(sorted(known))}")]
    if unit == "bus" and type_ == "bus_off":
        nodes = SENSOR_UNITS + ACTUATOR_UNITS
        if p["node"] not in nodes:
            return [("parameters.node", f"{p['node']!r} is not a node of the bus; nodes: {', '.join(nodes)}")]
    if unit == "bus" and p.get("messages") and p.get("direction") in ("to_fsw", "to_devices"):
        wanted = sensor_messages() if p["direction"] == "to_fsw" else _command_messages()
        bad = [m for m in p["messages"] if m not in wanted]
        if bad:
            return [("parameters.messages", f"{bad} do not travel {p['direction']} — set direction = \"both\" "
                                            f"or name messages of that direction")]
    return []


class FaultEntry(_Spec):
    """One [[faults]] entry."""

    unit: Annotated[str, Field(description="gps, mag, css, fss, imu, tach, wheel_drive, thruster_unit, "
                                           "mtq_driver, bus, fsw, ground_link or bus_server")]
    type: Annotated[str, Field(description="fault type of the unit (docs/scenarios.md, [[faults]])")]
    start_s: Annotated[float, Field(ge=0.0, le=MAX_DURATION_S, description="sim time the fault starts, s")]
    end_s: Annotated[float | None, Field(gt=0.0, le=MAX_DURATION_S,
                                         description="sim time it ends, s (none: the end of the run)")] = None
    parameters: dict[str, Any] = {}

    @model_validator(mode="after")
    def _known(self) -> FaultEntry:
        if self.end_s is not None and self.end_s <= self.start_s:
            raise _rule(f"end_s ({self.end_s}) must be after start_s ({self.start_s}) — or leave end_s out "
                        "for a fault lasting to the end of the run", "end_s")
        _, problems = check_fault(self.unit, self.type, {})
        for key, message in problems:
            if key in ("unit", "type"):   # the parameters are checked with their full key (plan_problems)
                raise _rule(message, key)
        return self

    def resolved(self) -> dict[str, Any]:
        """The parameters with their defaults filled in."""
        return check_fault(self.unit, self.type, self.parameters)[0]


def plan_problems(scn) -> list[tuple[str, str]]:
    """Rules between the plan and the rest of the scenario: a fault hits a device that
    is fitted, and starts before the run ends."""
    problems = []
    devices = scn.sensors.devices()
    for n, f in enumerate(scn.faults):
        problems += [(f"faults.{n}.{key}", message) for key, message in check_fault(f.unit, f.type, f.parameters)[1]]
        if f.start_s >= scn.run.duration_s:
            problems.append((f"faults.{n}.start_s", f"the fault starts at {f.start_s} s, after the run ends "
                                                    f"(run.duration_s = {scn.run.duration_s} s)"))
        if f.unit == "fsw" and scn.fsw.watchdog_s <= 0:
            problems.append((f"faults.{n}.unit", f"fsw {f.type} without a watchdog would end the run "
                                                 "(fsw_crashed / fsw_hung) — set fsw.watchdog_s > 0 (e.g. 5)"))
        if f.unit == "fsw" and f.type == "crash" and f.end_s is not None:
            problems.append((f"faults.{n}.end_s", "a crash has no end (the watchdog restarts the flight "
                                                  "software) — leave end_s out"))
        targets = [f.unit] if f.unit in devices else []
        if f.unit == "bus" and f.type == "bus_off":
            targets = [f.parameters.get("node")] if f.parameters.get("node") in devices else []
        for t in targets:
            if not devices[t].enabled:
                problems.append((f"faults.{n}.unit", f"sensors.{t} is not fitted (enabled = false) — enable it "
                                                     "or drop the fault"))
    return problems


# PX4's MAV_CMD_INJECT_FAILURE (common.xml: param1 FAILURE_UNIT, param2 FAILURE_TYPE,
# param3 instance, 0 = all) in this bench's terms: the unit a FAILURE_UNIT names (the
# IMU's gyro and accelerometer are its channels 0-2 and 3-5; a motor is a reaction wheel,
# instance k its wheel k - 1) and the FAILURE_TYPEs that carry over by name. Names, not
# numbers: the numbers are pymavlink's (`px4_enum_values`).
PX4_FAILURE_UNITS = {
    "FAILURE_UNIT_SENSOR_GYRO": ("imu", [0, 1, 2]),
    "FAILURE_UNIT_SENSOR_ACCEL": ("imu", [3, 4, 5]),
    "FAILURE_UNIT_SENSOR_MAG": ("mag", None),
    "FAILURE_UNIT_SENSOR_GPS": ("gps", None),
    "FAILURE_UNIT_SYSTEM_MOTOR": ("wheel_drive", None),
}
PX4_FAILURE_TYPES = ("FAILURE_TYPE_OFF", "FAILURE_TYPE_STUCK", "FAILURE_TYPE_GARBAGE", "FAILURE_TYPE_WRONG",
                     "FAILURE_TYPE_SLOW", "FAILURE_TYPE_DELAYED", "FAILURE_TYPE_INTERMITTENT")
# parameters a MAVLink injection cannot carry, for the types that need them
_PX4_DEFAULTS = {"delayed": {"delay_s": 1.0}}


def px4_enum_values() -> dict[str, int]:
    """The FAILURE_UNIT / FAILURE_TYPE numbers of the names above, from pymavlink's common dialect."""
    from pymavlink.dialects.v20 import common
    return {name: int(getattr(common, name)) for name in (*PX4_FAILURE_UNITS, *PX4_FAILURE_TYPES)}


def from_inject_failure(failure_unit: int, failure_type: int, instance: int = 0) -> tuple[str, str, dict]:
    """(unit, type, parameters) of a MAV_CMD_INJECT_FAILURE, or ValueError naming what is
    implemented (PX4 accepts combinations its simulator ignores; this bench refuses them)."""
    values = px4_enum_values()
    unit_name = next((n for n in PX4_FAILURE_UNITS if values[n] == int(failure_unit)), None)
    type_name = next((n for n in PX4_FAILURE_TYPES if values[n] == int(failure_type)), None)
    supported = (f"units {', '.join(f'{n} ({values[n]})' for n in PX4_FAILURE_UNITS)}; types "
                 f"{', '.join(f'{n} ({values[n]})' for n in PX4_FAILURE_TYPES)}; a motor takes only "
                 f"FAILURE_TYPE_OFF with instance = wheel + 1")
    if unit_name not in PX4_FAILURE_UNITS or type_name not in PX4_FAILURE_TYPES:
        raise ValueError(f"MAV_CMD_INJECT_FAILURE unit {failure_unit}, type {failure_type} is not implemented; "
                         f"implemented: {supported}")
    unit, axes = PX4_FAILURE_UNITS[unit_name]
    kind = type_name.removeprefix("FAILURE_TYPE_").lower()
    if unit == "wheel_drive":
        if kind != "off" or instance < 1:
            raise ValueError(f"MAV_CMD_INJECT_FAILURE on a motor: only FAILURE_TYPE_OFF of one wheel "
                             f"(instance = wheel + 1) is implemented; implemented: {supported}")
        return unit, "off", {"wheel": int(instance) - 1}
    if instance not in (0, 1):
        raise ValueError(f"MAV_CMD_INJECT_FAILURE instance {instance}: the spacecraft has one {unit} (give 0 or 1)")
    params = dict(_PX4_DEFAULTS.get(kind, {}))
    if axes is not None and "axes" in SENSOR_FAULTS[kind]:
        params["axes"] = list(axes)
    elif axes is not None:
        raise ValueError(f"MAV_CMD_INJECT_FAILURE {type_name} of {unit_name}: the IMU's gyro and accelerometer "
                         f"share one device, {kind} acts on both; implemented per triad: stuck, garbage, wrong")
    return unit, kind, params
