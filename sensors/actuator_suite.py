"""The spacecraft's set of emulated actuator devices, and the routing of command frames to them.

`ActuatorSuite.from_spec` builds, once per run from the spacecraft spec, the wheel
drive electronics, the thruster valve / power-processing unit and the magnetorquer
driver (each with its rating from the spec and its latency and watchdog options), and
a table from message name to the device that owns it, built from the names each
device declares. `apply(commands, t_us)` is the one call per tick: each (message
name, raw signals) goes to its owner, which decodes it itself; a message no device
owns is counted (``stats["unrouted"]``) and dropped; then every device acts once
(latency, watchdog) and writes its output to the plant. The suite interprets no
frame: it moves them, as the bench moves sensor frames.
"""

from __future__ import annotations

from collections import Counter
from typing import Any, Iterable, Mapping

from protocols.can_codec import CanCodec

from .actuator import ActuatorDevice, timing_from_options
from .magnetometer import Magnetometer
from .mtq_driver import MtqDriver
from .thruster_unit import ThrusterUnit
from .wheel_drive import WheelDrive

ACTUATOR_CLASSES = {"wheel_drive": WheelDrive, "thruster_unit": ThrusterUnit, "mtq_driver": MtqDriver}


class ActuatorSuite:
    """All actuator devices of a run; `apply` once per tick, before the plant steps."""

    def __init__(self, devices: Iterable[ActuatorDevice]):
        self.devices: tuple[ActuatorDevice, ...] = tuple(devices)
        routes: dict[str, ActuatorDevice] = {}
        for dev in self.devices:
            for message in dev.messages:
                if message in routes:
                    raise ValueError(f"actuator suite: {message} is owned by both {routes[message].name} "
                                     f"and {dev.name}; give each message one device")
                routes[message] = dev
        self._routes = routes
        self._by_name = {d.name: d for d in self.devices}
        if len(self._by_name) != len(self.devices):
            raise ValueError(f"actuator names must be unique: {[d.name for d in self.devices]}")
        self.stats: Counter = Counter()   # unrouted: command messages no device owns

    @classmethod
    def from_spec(cls, spacecraft, plant, codec: CanCodec, tick_us: int, *, sensors=None,
                  options: Mapping[str, Mapping[str, Any]] | None = None) -> ActuatorSuite:
        """The three devices from the spacecraft spec, driving `plant`. `sensors` (a
        SensorSuite) lets every magnetometer hear the magnetorquers' dipole; `options`
        maps a device name to its ``latency_ticks`` / ``watchdog_s``."""
        options = dict(options or {})
        unknown = set(options) - set(ACTUATOR_CLASSES)
        if unknown:
            raise ValueError(f"actuator options: unknown devices {sorted(unknown)}; known: {sorted(ACTUATOR_CLASSES)}")
        devices = [cls_.from_spec(spacecraft, timing_from_options(name, options.get(name), tick_us), codec, plant,
                                  name=name)
                   for name, cls_ in ACTUATOR_CLASSES.items()]
        suite = cls(devices)
        if sensors is not None:
            mtq = suite["mtq_driver"]
            for sensor in sensors.sensors:
                if isinstance(sensor, Magnetometer):
                    mtq.subscribe(sensor.set_dipole_Am2)
        return suite

    def __getitem__(self, name: str) -> ActuatorDevice:
        return self._by_name[name]

    def owner(self, message: str) -> ActuatorDevice | None:
        return self._routes.get(message)

    def apply(self, commands: Iterable[tuple[str, Mapping[str, int]]], t_us: int) -> None:
        """One tick: route each (message name, raw signals) to its device, then let every
        device act (commands due now applied, watchdog) on the plant."""
        routes = self._routes
        for message, raw in commands:
            dev = routes.get(message)
            if dev is None:
                self.stats["unrouted"] += 1
                continue
            dev.receive(message, raw, t_us)
        for dev in self.devices:
            dev.tick(t_us)

    def telemetry(self) -> dict[str, Any]:
        """Each device's counts and applied output, and the suite's unrouted count."""
        out: dict[str, Any] = {d.name: d.telemetry() for d in self.devices}
        out["unrouted"] = int(self.stats.get("unrouted", 0))
        return out
