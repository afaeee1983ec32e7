"""The sensors' raw signals agree with the CAN database the wire uses.

Reference: /work/main/protocols/cubesat.dbc (the team's CAN table, loaded with cantools,
an independent reader). For every message a sensor emits: the signal names are exactly
the DBC's; every measurement signal has the DBC's bit width, signedness and factor
(converted to the sensor's SI unit); every emitted frame, including saturated, eclipse
and outage cases, encodes and decodes back to the same integers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sensors import SensorSuite, default_suite_config
from sensors.gps import POS_FIELD, VEL_FIELD
from sensors.imu import ACCEL_FIELD, GYRO_FIELD
from sensors.magnetometer import MAG_FIELD
from sensors.sun import CSS_FIELD, FSS_ANGLE_FIELD, FSS_INTENSITY_FIELD
from sensors.synthetic import synthetic_truth
from sensors.tachometer import TACH_FIELD

DBC_PATH = Path(__file__).resolve().parents[2] / "protocols" / "cubesat.dbc"
pytestmark = pytest.mark.skipif(not DBC_PATH.exists(), reason="protocols/cubesat.dbc not written yet")

TICK_US = 100_000
DEG = math.pi / 180.0

# (message, signals) -> (sensor CountField, SI value of one DBC physical unit)
MEASUREMENT_FIELDS = [
    ("GPS_POS_XY", ("x", "y"), POS_FIELD, 1.0),
    ("GPS_POS_Z_VX", ("z",), POS_FIELD, 1.0),
    ("GPS_POS_Z_VX", ("vx",), VEL_FIELD, 1.0),
    ("GPS_VEL_YZ", ("vy", "vz"), VEL_FIELD, 1.0),
    ("MAG", ("bx", "by", "bz"), MAG_FIELD, 1.0),               # nT
    ("CSS_A", ("css_0", "css_1", "css_2", "css_3"), CSS_FIELD, 1.0),
    ("CSS_B", ("css_4", "css_5"), CSS_FIELD, 1.0),
    ("FSS", ("alpha", "beta"), FSS_ANGLE_FIELD, DEG),          # DBC in degrees, sensor in rad
    ("FSS", ("intensity",), FSS_INTENSITY_FIELD, 1.0),
    ("GYRO", ("wx", "wy", "wz"), GYRO_FIELD, 1.0),
    ("ACCEL", ("ax", "ay", "az"), ACCEL_FIELD, 1.0),
    ("TACH_0", ("w_0", "w_1", "w_2"), TACH_FIELD, 1.0),
    ("TACH_1", ("w_3", "w_4", "w_5"), TACH_FIELD, 1.0),
]


@pytest.fixture(scope="module")
def db():
    import cantools
    return cantools.database.load_file(str(DBC_PATH))


@pytest.fixture(scope="module")
def emitted():
    """Frames of every device over 40 ticks, with 6 wheels, a GPS outage, a saturating
    field and rate, an eclipse and the Sun outside the FSS field of view."""
    config = default_suite_config(n_wheels=6)
    config[0]["overrides"] = {"outages_s": [[1.0, 2.0]]}
    suite = SensorSuite(config, 3, TICK_US)
    frames = []
    for k in range(40):
        extra = {}
        if k % 4 == 1:
            extra = dict(b_body_nT=np.array([2e5, -2e5, 0.0]), w_body_radps=np.array([0.5, -0.5, 0.0]),
                         f_ng_body_mps2=np.array([0.1, -0.1, 0.0]),
                         wheel_speed_radps=np.array([2e3, -2e3, 0.0, 0.0, 0.0, 0.0]))
        elif k % 4 == 2:
            extra = dict(sun_fraction=0.0)
        elif k % 4 == 3:
            extra = dict(sun_body_unit=np.array([1.0, 0.0, 0.0]))
        extra.setdefault("wheel_speed_radps", np.array([120.0, -80.0, 35.0, 1.0, 2.0, 3.0]))
        frames.extend(suite.step(synthetic_truth(k, TICK_US, **extra)))
    return frames


def test_every_emitted_message_has_exactly_the_dbc_signals(db, emitted):
    names = {m for m, _ in emitted}
    assert names == {"GPS_TIME", "GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ", "MAG", "CSS_A", "CSS_B", "FSS",
                     "GYRO", "ACCEL", "TACH_0", "TACH_1"}
    for msg, signals in emitted:
        assert set(signals) == {s.name for s in db.get_message_by_name(msg).signals}, msg
        assert all(type(v) is int for v in signals.values()), msg


@pytest.mark.parametrize("msg, signals, field, si_per_unit", MEASUREMENT_FIELDS)
def test_measurement_fields_match_dbc_width_sign_and_factor(db, msg, signals, field, si_per_unit):
    m = db.get_message_by_name(msg)
    for name in signals:
        s = m.get_signal_by_name(name)
        assert (s.length, s.is_signed) == (field.bits, field.signed), f"{msg}.{name}"
        assert math.isclose(float(s.scale) * si_per_unit, field.lsb, rel_tol=1e-12), f"{msg}.{name}"
        assert float(s.offset) == 0.0


def test_every_frame_encodes_and_decodes_losslessly(db, emitted):
    """cantools encode (raw, strict range check) then decode returns the same integers;
    so does the project's codec (protocols.can_codec.CanCodec)."""
    from protocols.can_codec import CanCodec
    codec = CanCodec(DBC_PATH)
    saturated = eclipse = no_fix = 0
    for msg, signals in emitted:
        m = db.get_message_by_name(msg)
        payload = m.encode(signals, scaling=False, strict=True)
        assert len(payload) == 8
        assert m.decode(payload, scaling=False, decode_choices=False) == signals
        decoded = codec.decode(codec.encode(msg, signals))
        assert decoded is not None and dict(decoded.signals) == signals
        saturated += signals.get("saturated", 0)
        eclipse += signals.get("eclipse", 0)
        no_fix += msg == "GPS_TIME" and signals["fix"] == 0
    assert saturated > 0 and eclipse > 0 and no_fix > 0  # the edge cases were exercised
