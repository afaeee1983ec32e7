"""Hardware emulators, both directions: sensors (truth in, raw device counts out) and
actuator devices (their own command frames in, plant commands out).

Each sensor turns the plant's truth (`plant.truth.TruthSample`) into the integer signals
of its CAN messages (names as in the team's CAN table, ``protocols/cubesat.dbc``) with
its own rate, latency, dropouts, error model, quantisation and saturation; one sample
of each (truth in, counts out) is the device's compiled kernel over its frozen model
block and mutable data block (`sensors.kernels`), which the class calls.
`SensorSuite` builds a spacecraft's set from a plain configuration; `default_suite` is
the quick-start set. Each actuator device (wheel drive electronics, thruster valve /
power-processing unit, magnetorquer driver) decodes its own command messages through
the wire contract's codec, with latency, quantisation, saturation at its rating, a
watchdog and its own counts; `ActuatorSuite` builds them from the spacecraft spec and
routes each command frame to its owner. `sensors.faults` holds the fault types each
device implements (a scenario's [[faults]]) and how a sensor fault changes its frames;
the devices arm them (`add_fault`, `remove_fault`). A device speaks the wire contract, so this
package imports the plant and `protocols`, nothing else in-project.
"""

from .actuator import ActuatorDevice, ActuatorTiming, CommandRefused
from .actuator_suite import ACTUATOR_CLASSES, ActuatorSuite
from .base import FAULT_KINDS, Availability, Frame, Sensor, SensorTiming, sensor_rng, stable_hash
from .gps import GpsReceiver
from .imu import Imu
from .magnetometer import Magnetometer
from .mtq_driver import MtqDriver
from .params import DEFAULT_SETS, PARAMETER_SETS, resolve_params
from .suite import SENSOR_CLASSES, SensorSuite, build_sensor, default_suite, default_suite_config
from .sun import CoarseSunSensors, FineSunSensor
from .synthetic import synthetic_truth
from .tachometer import Tachometers
from .thruster_unit import ThrusterUnit
from .wheel_drive import WheelDrive

__all__ = [
    "FAULT_KINDS", "Availability", "Frame", "Sensor", "SensorTiming", "sensor_rng", "stable_hash",
    "GpsReceiver", "Imu", "Magnetometer", "CoarseSunSensors", "FineSunSensor", "Tachometers",
    "DEFAULT_SETS", "PARAMETER_SETS", "resolve_params",
    "SENSOR_CLASSES", "SensorSuite", "build_sensor", "default_suite", "default_suite_config", "synthetic_truth",
    "ActuatorDevice", "ActuatorTiming", "CommandRefused", "ACTUATOR_CLASSES", "ActuatorSuite", "MtqDriver",
    "ThrusterUnit", "WheelDrive",
]
