"""The parts a scenario names, built once before a run starts: the spacecraft spec
(its file, `spacecraft.overrides` and the `[actuators.thruster]` settings), the sensor
emulators of `[sensors.*]` and the flight software's configuration table. Whatever
cannot be built is a `ScenarioError` naming the scenario key the user wrote
(`spacecraft.overrides.bus.dry_mass_kg`, `sensors.gps.overrides.pos_noise_m`), so a
bad part is refused before any process starts or any file is written.
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from bench.scenario.errors import Problem, ScenarioError
from bench.scenario.model import Scenario


def check_parts(scn: Scenario, opts=None) -> None:
    """Build every part of ``scn`` once, in the order a run does; raise ScenarioError."""
    # bench.run.build is the one place that builds parts from a scenario (and imports
    # this package): reuse it, imported here to keep the import order one-way
    from bench.run.build import fsw_config, sensor_config, spacecraft_of, tick_us_of
    from plant.spacecraft import SpecError
    from sensors.suite import SensorSuite

    source = str(scn.source or "<scenario>")
    try:
        spec = spacecraft_of(scn)
    except SpecError as err:
        raise ScenarioError(source, [_spec_problem(scn, path, message) for path, message in err.problems]) from None
    except ValidationError as err:  # the [actuators.thruster] settings applied to the spec's thrusters
        raise ScenarioError(source, [Problem("actuators.thruster", f"{'.'.join(map(str, e['loc']))}: {e['msg']}")
                                     for e in err.errors()]) from None
    from bench.run.faults import check_plan
    from bench.run.options import RunOptions
    # a fault on a wheel, thruster or rods the spacecraft does not have, or on a process
    # the run does not start (`opts`: the run's options; None: the scenario's own run)
    check_plan(scn, spec, opts if opts is not None else RunOptions(out_dir="."))
    problems: list[Problem] = []
    entries = sensor_config(scn, spec)
    if scn.sensors.tach.enabled and not spec.wheels:
        problems.append(Problem("sensors.tach", f"the spacecraft has no wheels ({scn.spacecraft.file}) — set "
                                "[sensors.tach] enabled = false, or fit wheels"))
        entries = [e for e in entries if e["type"] != "tach"]
    tick_us = tick_us_of(scn)
    # a device switched off is still checked: its settings must be right when it is switched on
    off = [{"type": name, "name": name, "params": dev.params, "overrides": dict(dev.overrides)}
           for name, dev in scn.sensors.devices().items() if not dev.enabled and (dev.overrides or dev.params)]
    problems += [p for p in _sensor_problems(off, scn.run.seed, tick_us) if p.path != "sensors"]
    suite = None
    try:
        suite = SensorSuite(entries, scn.run.seed, tick_us)
    except (ValueError, KeyError, TypeError, IndexError, ArithmeticError):
        problems += _sensor_problems(entries, scn.run.seed, tick_us)
    if problems:
        raise ScenarioError(source, problems)
    try:
        fsw_config(scn, spec, suite)
    except (ValueError, TypeError, ArithmeticError) as err:
        raise ScenarioError(source, [Problem("fsw", f"the flight software's configuration cannot be built: {err}")]) \
            from None


def _sensor_problems(entries: list[dict], seed: int, tick_us: int) -> list[Problem]:
    """Which device of a suite that failed to build, and why, each named by its key."""
    from sensors.params import ParamsError
    from sensors.suite import build_sensor

    problems = []
    for entry in entries:
        try:
            build_sensor(entry, seed, tick_us)
        except ParamsError as err:
            problems.append(Problem(f"sensors.{entry['type']}.overrides.{err.key}", err.message))
        except (ValueError, KeyError, TypeError, IndexError, ArithmeticError) as err:  # unknown keys, shapes
            text = str(err.args[0]) if isinstance(err, KeyError) and err.args else str(err)
            problems.append(Problem(f"sensors.{entry['type']}.overrides",
                                    f"{text} — expected the keys and shapes of the {entry['type']} emulator "
                                    "(docs/scenarios.md, [sensors.<device>])"))
    return problems or [Problem("sensors", "the sensor suite cannot be built")]

def _spec_problem(scn: Scenario, path: str, message: str) -> Problem:
    """Name a spec problem by the scenario key that set it: an override, else the file."""
    if path and _set_by_overrides(scn.spacecraft.overrides, path.split(".")):
        return Problem(f"spacecraft.overrides.{path}", message)
    where = f"{path}: " if path else ""
    return Problem("spacecraft.file", f"{where}{message} (in {scn.spacecraft.file})")


def _set_by_overrides(overrides: Any, keys: list[str]) -> bool:
    node = overrides
    for key in keys:
        if isinstance(node, list):  # a list in the overrides replaces the file's list whole
            return True
        if not isinstance(node, dict) or key not in node:
            return False
        node = node[key]
    return True
