"""The sensors on the real plant's truth: noise-off devices reproduce the plant's
TruthSample to their LSB, every frame encodes with the project's CAN codec.

References: the plant's own TruthSample of each tick (what the sensors must describe);
protocols/cubesat.dbc through protocols.can_codec (the wire contract). The orbit is the
seed 000 Phase II start (extract-000 §7); environment models off except the WMM2025
field and the Sun, to keep the test fast.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant
from plant.spacecraft import load_spacecraft
from sensors import SensorSuite

TICK_US = 100_000
SPACECRAFT_TOML = Path(__file__).resolve().parents[2] / "spacecraft" / "3u.toml"
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
ENV = EnvironmentConfig(gravity="pointmass", atmosphere="none", srp=False, eclipse="conical",
                        gravity_gradient=False, magnetic_torque=False)
IDEAL = [
    {"type": "gps", "name": "gps", "params": "ideal", "rate_hz": 10.0},
    {"type": "mag", "name": "mag", "params": "seed001_ideal"},
    {"type": "css", "name": "css", "params": "ideal"},
    {"type": "imu", "name": "imu", "params": "seed001_ideal", "latency_ticks": 2},
    {"type": "tach", "name": "tach", "params": "ideal"},
]


@pytest.fixture(scope="module")
def run():
    plant = Plant(load_spacecraft(SPACECRAFT_TOML), ENV, Epoch.from_iso("2025-03-20T12:00:00Z"), R0, V0,
                  q_ib=[0.9, 0.1, -0.3, 0.2], w_body_radps=[0.01, -0.02, 0.005], tick_us=TICK_US)
    suite = SensorSuite(IDEAL, 5, TICK_US)
    truths, frames = [], []
    for _ in range(12):
        truth = plant.truth()
        truths.append(truth)
        frames.append(dict(suite.step(truth)))
        plant.step()
    return truths, frames


def test_noise_off_sensors_reproduce_plant_truth(run):
    """GPS ECEF position/velocity to 0.005 m / 0.0005 m/s, magnetometer to 2 nT, gyro (2
    ticks of latency: tick k − 2) to 0.5e-5 rad/s, wheel rates to 0.025 rad/s, CSS pair
    differences to the truth Sun direction within asin(0.5·√3/3500) when sunlit."""
    truths, frames = run
    assert all(t.sun_fraction == 1.0 for t in truths)  # this start is sunlit: the CSS check runs
    for k, (truth, f) in enumerate(zip(truths, frames)):
        r = np.array([f["GPS_POS_XY"]["x"], f["GPS_POS_XY"]["y"], f["GPS_POS_Z_VX"]["z"]]) * 0.01
        v = np.array([f["GPS_POS_Z_VX"]["vx"], f["GPS_VEL_YZ"]["vy"], f["GPS_VEL_YZ"]["vz"]]) * 0.001
        assert np.all(np.abs(r - truth.r_ecef_m) <= 0.005 + 1e-6)
        assert np.all(np.abs(v - truth.v_ecef_mps) <= 0.0005 + 1e-9)
        b = np.array([f["MAG"]["bx"], f["MAG"]["by"], f["MAG"]["bz"]]) * 4.0
        assert np.all(np.abs(b - truth.b_body_nT) <= 2.0 + 1e-9)
        w = [f["TACH_0"][f"w_{i}"] * 0.05 for i in range(len(truth.wheel_speed_radps))]
        assert np.all(np.abs(np.array(w) - truth.wheel_speed_radps) <= 0.025 + 1e-9)
        if k >= 2:
            g = np.array([f["GYRO"]["wx"], f["GYRO"]["wy"], f["GYRO"]["wz"]]) * 1e-5
            assert f["GYRO"]["epoch_mod"] == k - 2
            assert np.all(np.abs(g - truths[k - 2].w_body_radps) <= 0.5e-5 + 1e-12)
        if truth.sun_fraction == 1.0:
            a, c = f["CSS_A"], f["CSS_B"]
            s = np.array([a["css_0"] - a["css_1"], a["css_2"] - a["css_3"], c["css_4"] - c["css_5"]], float)
            flux = 3500.0 * truth.solar_flux_Wpm2 / 1361.0
            err = np.arccos(min(1.0, s @ truth.sun_body_unit / np.linalg.norm(s)))
            assert err <= np.arcsin(0.5 * np.sqrt(3.0) / flux)


def test_every_frame_encodes_with_the_project_codec(run):
    """protocols.can_codec.CanCodec.encode accepts every frame (all signals present,
    integers in range) and decode returns the same integers."""
    from protocols.can_codec import CanCodec
    codec = CanCodec()
    _, frames = run
    n = 0
    for f in frames:
        for msg, signals in f.items():
            decoded = codec.decode(codec.encode(msg, signals))
            assert decoded is not None and dict(decoded.signals) == signals
            n += 1
    assert n >= 12 * 7
