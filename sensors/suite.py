"""The spacecraft's set of emulated sensors, built from a plain configuration.

A configuration is a list of dicts, one per device:
    {"type": "mag", "name": "mag", "params": "rm3100_class",
     "overrides": {"noise_nT": 20.0}, "rate_hz": 10.0, "phase": 0, "latency_ticks": 1,
     "mount": [1, 0, 0, 0]}
``type`` is a device class of `sensors.params.PARAMETER_SETS`; ``params`` names the set
(the class's default set if absent); ``overrides`` replaces single parameters; the
optional ``rate_hz``, ``phase`` (ticks), ``latency_ticks``, ``dropout_frac`` and
``mount`` (the ``q_sensor_body`` quaternion, or a dict holding it) win over both;
``enabled = False`` leaves the device out. `SensorSuite.step` steps every device once
per plant tick, in configuration order, and returns all frames due at that tick in
that fixed order.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Iterable

from plant.truth import TruthSample

from .base import Frame, Sensor
from .gps import GpsReceiver
from .imu import Imu
from .magnetometer import Magnetometer
from .params import resolve_params
from .sun import CoarseSunSensors, FineSunSensor
from .tachometer import Tachometers

SENSOR_CLASSES = MappingProxyType({
    "gps": GpsReceiver,
    "mag": Magnetometer,
    "css": CoarseSunSensors,
    "fss": FineSunSensor,
    "imu": Imu,
    "tach": Tachometers,
})

_ENTRY_KEYS = {"type", "name", "enabled", "params", "overrides", "rate_hz", "phase", "latency_ticks", "dropout_frac",
               "mount"}


def build_sensor(entry: dict[str, Any], run_seed: int, tick_us: int) -> Sensor:
    """One device from one configuration entry (see the module docstring)."""
    unknown = set(entry) - _ENTRY_KEYS
    if unknown:
        raise ValueError(f"sensor config: unknown keys {sorted(unknown)}")
    device_class = entry["type"]
    if device_class not in SENSOR_CLASSES:
        raise ValueError(f"sensor config: unknown type {device_class!r}; known: {sorted(SENSOR_CLASSES)}")
    params = resolve_params(device_class, entry.get("params"), entry.get("overrides"))
    if entry.get("rate_hz") is not None:
        params["rate_hz"] = entry["rate_hz"]
    if entry.get("phase") is not None:
        params["phase_ticks"] = entry["phase"]
    if entry.get("latency_ticks") is not None:
        params["latency_ticks"] = entry["latency_ticks"]
    if entry.get("dropout_frac") is not None:
        params["dropout_frac"] = entry["dropout_frac"]
    mount = entry.get("mount")
    if mount is not None:
        params["q_sensor_body"] = mount["q_sensor_body"] if isinstance(mount, dict) else mount
    return SENSOR_CLASSES[device_class].from_params(entry.get("name", device_class), params, tick_us, run_seed)


class SensorSuite:
    """All emulated devices of a run, stepped together in a fixed order."""

    def __init__(self, config: Iterable[dict[str, Any]], run_seed: int, tick_us: int):
        self.sensors: tuple[Sensor, ...] = tuple(build_sensor(entry, run_seed, tick_us) for entry in config
                                                 if entry.get("enabled", True))
        names = [s.name for s in self.sensors]
        if len(set(names)) != len(names):
            raise ValueError(f"sensor names must be unique: {names}")
        self._by_name = {s.name: s for s in self.sensors}
        self.run_seed = int(run_seed)
        self.tick_us = int(tick_us)

    def __getitem__(self, name: str) -> Sensor:
        return self._by_name[name]

    def step(self, truth: TruthSample) -> list[Frame]:
        """Frames due at this tick, device by device in configuration order."""
        frames: list[Frame] = []
        for sensor in self.sensors:
            frames.extend(sensor.step(truth))
        return frames


def default_suite_config(n_wheels: int = 3) -> list[dict[str, Any]]:
    """The quick-start set: GPS 1 Hz, magnetometer, six CSS, FSS, IMU and wheel
    tachometers at 10 Hz, each with its class's default parameter set."""
    return [
        {"type": "gps", "name": "gps", "rate_hz": 1.0},
        {"type": "mag", "name": "mag", "rate_hz": 10.0},
        {"type": "css", "name": "css", "rate_hz": 10.0},
        {"type": "fss", "name": "fss", "rate_hz": 10.0},
        {"type": "imu", "name": "imu", "rate_hz": 10.0},
        {"type": "tach", "name": "tach", "rate_hz": 10.0, "overrides": {"n_wheels": n_wheels}},
    ]


def default_suite(run_seed: int, tick_us: int = 100_000, n_wheels: int = 3) -> SensorSuite:
    """`SensorSuite` of `default_suite_config` for a plant ticking every ``tick_us``."""
    return SensorSuite(default_suite_config(n_wheels), run_seed, tick_us)
