"""Hardware emulators: truth in (`plant.truth.TruthSample`), raw device counts out.

Each device turns the plant's truth into the integer signals of its CAN messages
(names as in the team's CAN table, ``protocols/cubesat.dbc``) with its own rate,
latency, dropouts, error model, quantisation and saturation. `SensorSuite` builds a
spacecraft's set from a plain configuration; `default_suite` is the quick-start set.
"""

from .base import FAULT_KINDS, Availability, Frame, Sensor, SensorTiming, sensor_rng, stable_hash
from .gps import GpsReceiver
from .imu import Imu
from .magnetometer import Magnetometer
from .params import DEFAULT_SETS, PARAMETER_SETS, resolve_params
from .suite import SENSOR_CLASSES, SensorSuite, build_sensor, default_suite, default_suite_config
from .sun import CoarseSunSensors, FineSunSensor
from .synthetic import synthetic_truth
from .tachometer import Tachometers

__all__ = [
    "FAULT_KINDS", "Availability", "Frame", "Sensor", "SensorTiming", "sensor_rng", "stable_hash",
    "GpsReceiver", "Imu", "Magnetometer", "CoarseSunSensors", "FineSunSensor", "Tachometers",
    "DEFAULT_SETS", "PARAMETER_SETS", "resolve_params",
    "SENSOR_CLASSES", "SensorSuite", "build_sensor", "default_suite", "default_suite_config", "synthetic_truth",
]
