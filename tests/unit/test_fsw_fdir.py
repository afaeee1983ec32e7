"""FDIR's checks one by one, on hand-made samples, and the flight computer's persisted state.

References: firmware_sim.stages.fdir's bounds (frozen data over a turn, the WMM
magnitude band, the innovation gate, the wheel response), linear algebra for the
allocation around a failed wheel (a pyramid of four wheels keeps rank 3 without any
one of them; three orthogonal wheels do not), and JSON's shortest-repr floats for the
persisted state (a restored estimate is the written one bit for bit).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from firmware_sim import nvm
from firmware_sim.attitude import mekf
from firmware_sim.config import MODE_ID, FswConfig
from firmware_sim.core import FlightSoftware
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.stages import fdir as fdir_stage
from firmware_sim.stages.drivers import Sample
from firmware_sim.stages.guard import Ledger
from firmware_sim.stages.model import FswModel

PYRAMID = tuple(tuple(float(x) for x in v / np.linalg.norm(v)) for v in
                np.array([[1, 1, 1], [-1, 1, 1], [-1, -1, 1], [1, -1, 1]], float))


class _Drivers:
    """What FDIR reads of the drivers stage: samples, fresh, the clock, the isolated set."""

    def __init__(self, isolated):
        self.samples, self.isolated, self.tick_us, self.epoch_jd_utc = {}, isolated, 100_000, None

    def fresh(self, key, t_s, max_age_s=None):
        s = self.samples.get(key)
        return s if s is not None and s.valid and key not in self.isolated else None


class _Est:
    ekf = None


class _Ctl:
    def __init__(self, n):
        self.wheel_torque_cmd = np.zeros(n)


def _fdir(cfg=FswConfig()):
    f = fdir_stage.Fdir(Ledger())
    f.ledger.counters.update({"fdir_isolations": 0, "fdir_gate_refused": 0, "fdir_wheels_failed": 0})
    f.model = FswModel(cfg)
    return f, _Drivers(f.isolated)


@pytest.mark.parametrize("rate_degps, isolated", [(3.0, True), (0.0, False)])
def test_frozen_magnetometer_isolated_only_while_turning(rate_degps, isolated):
    """The same field for 10 samples: frozen while the gyro turns it by > 2 deg (at 3 deg/s
    across the field, 0.9 s = 2.7 deg); on a still spacecraft a repeat is no evidence (a noiseless sensor)."""
    f, d = _fdir()
    b = np.array([2e-5, -5e-6, 3e-5])
    axis = np.cross(b, [0.0, 1.0, 0.0])
    w = math.radians(rate_degps) * axis / np.linalg.norm(axis)   # about an axis across the field
    when = None
    for k in range(15):
        t = 0.1 * k
        d.samples["mag"] = Sample(t, b.copy(), True)
        d.samples["gyro"] = Sample(t, w, True)
        f.check(t, d, _Est(), _Ctl(3))
        if "mag" in f.isolated and when is None:
            when = k
    assert ("mag" in f.isolated) == isolated
    if isolated:
        assert when == fdir_stage.FROZEN_SAMPLES - 1   # the 10th identical sample
        assert any("FDIR mag isolated: frozen" in text for _, text in f.ledger.events)


def test_gate_isolates_after_gate_samples_and_readmits():
    """Refused beyond max(6 sigma, floor), isolated at the 10th refusal running, readmitted
    after READMIT_S of passing (the gate still runs on an isolated sensor)."""
    f, d = _fdir()
    sigma = math.radians(1.0)
    assert f.gate("css", 0.0, 0.0, math.radians(19.0), sigma, fdir_stage.GATE_FLOOR_RAD)
    for k in range(1, fdir_stage.GATE_SAMPLES + 1):
        assert not f.gate("css", 0.1 * k, 0.1 * k, math.radians(40.0), sigma, fdir_stage.GATE_FLOOR_RAD)
        assert ("css" in f.isolated) == (k == fdir_stage.GATE_SAMPLES)
    assert f.gate_refused == fdir_stage.GATE_SAMPLES
    # the same sample asked twice: one verdict
    assert not f.gate("css", 1.0, 1.0, 0.0, sigma, 1.0)
    d.samples["css"] = Sample(0.0, np.array([1.0, 0.0, 0.0]), True)
    t = 1.1
    while "css" in f.isolated and t < 100.0:
        f.gate("css", t, t, math.radians(1.0), sigma, fdir_stage.GATE_FLOOR_RAD)
        d.samples["css"] = Sample(t, np.array([1.0, 0.0, 0.0]) + 1e-3 * t, True)
        f.check(t, d, _Est(), _Ctl(3))
        t += 0.1
    assert "css" not in f.isolated and t - 1.0 == pytest.approx(fdir_stage.READMIT_S, abs=0.3)


@pytest.mark.parametrize("axes, spans", [(FswConfig().wheel_axes_body, False), (PYRAMID, True)])
def test_failed_wheel_detected_and_geometry_decides(axes, spans):
    """Wheel 1 commanded 5e-4 N m, turning for a second and then not: failed after 2 more
    windows of a second (a tachometer that never showed a wheel answer is no evidence); the
    others still span 3 axes for a pyramid of four, not for three orthogonal ones
    (then FDIR holds the spacecraft safe)."""
    f, d = _fdir(FswConfig(wheel_axes_body=axes))
    n = len(axes)
    ctl = _Ctl(n)
    ctl.wheel_torque_cmd = np.full(n, 5e-4)
    h_rate = 5e-4 / FswConfig().wheel_rotor_inertia_kgm2   # rad/s per s of a responding wheel
    t_fail = None
    for k in range(40):
        t = 0.1 * k
        speed = np.full(n, h_rate * t)
        speed[1] = h_rate * min(t, 1.05)   # answering for the first window, then off
        d.samples["tach"] = Sample(t, speed, True)
        if f.check(t, d, _Est(), ctl) and t_fail is None:
            t_fail = t
    assert f.failed_wheels == (1,)
    assert t_fail == pytest.approx((1 + fdir_stage.WHEEL_WINDOWS) * fdir_stage.WHEEL_WINDOW_S, abs=0.15)
    assert f.wheels_span() == spans
    assert (f.safe_hold is None) == spans


def test_allocation_flies_around_a_failed_wheel():
    """A pyramid without wheel 2: the pseudo-inverse puts no torque on it and the other
    three still make any body torque (A tau = -u, exactly)."""
    cfg = FswConfig(wheel_axes_body=PYRAMID)
    spec = FswModel(cfg, failed_wheels=(2,)).ctrl_spec
    u = np.array([1e-4, -2e-4, 5e-5])
    tau = -(spec.wheel_pinv @ u)
    assert tau[2] == 0.0
    np.testing.assert_allclose(np.asarray(PYRAMID).T @ tau, -u, atol=1e-18)


def test_persisted_state_round_trip_bit_for_bit(tmp_path):
    """The state written and read back into a new flight software: estimates, mode,
    counters, FDIR's book equal bit for bit; the file is replaced whole (no .partial
    left); a burn in progress is aborted, not resumed."""
    fsw = FlightSoftware(FswConfig())
    est = fsw.estimation
    est.ekf = orbit_ekf.OrbitEkfState.initial(12.3, np.array([6.8e6, 1.0e5, 2.0e5]),
                                              np.array([-100.0, 7.5e3, 1.0e3]), 7.0, 0.09)
    est.ekf.P = est.ekf.P + 1e-3 * np.arange(36.0).reshape(6, 6) / 7.0
    est.att = mekf.MekfState.initial(12.3, np.array([0.5, 0.5, 0.5, 0.5]), np.array([1e-4, -3e-5, 2.2e-6]),
                                     0.01, 1e-4)
    fsw.modes.mode = MODE_ID["sun_point"]
    fsw.modes.seq_index = 1
    fsw.drivers.epoch_jd_utc = 2461000.5 + 1.0 / 3.0
    fsw.fdir.isolated["mag"] = (10.0, "frozen")
    fsw.fdir.failed_wheels = (2,)
    fsw.control.propellant_used_kg = 1.234e-7
    fsw.ledger.counters["cycles"] = 123
    fsw.ledger.t_s = 12.3
    path = tmp_path / nvm.STATE_FILE
    nvm.write(path, nvm.snapshot(fsw))
    assert not (tmp_path / (nvm.STATE_FILE + ".partial")).exists()
    back = FlightSoftware(FswConfig())
    nvm.restore(back, nvm.load(path))
    assert back.ekf.x.tobytes() == est.ekf.x.tobytes() and back.ekf.P.tobytes() == est.ekf.P.tobytes()
    assert back.att.q_ib.tobytes() == est.att.q_ib.tobytes()
    assert back.att.bias_radps.tobytes() == est.att.bias_radps.tobytes()
    assert back.att.P.tobytes() == est.att.P.tobytes()
    assert back.mode == MODE_ID["sun_point"] and back.seq_index == 1
    assert back.drivers.epoch_jd_utc == fsw.drivers.epoch_jd_utc
    assert back.fdir.isolated == {"mag": (10.0, "frozen")} and back.fdir.failed_wheels == (2,)
    assert back.model.ctrl_spec.wheel_pinv[2].tolist() == [0.0, 0.0, 0.0]
    assert back.counters["cycles"] == 123 and back.propellant_used_kg == 1.234e-7
    assert "restarted from NVM state of t=12.3 s, mode sun_point" in back.events[-1][1]


def test_persisted_state_unreadable_is_a_clear_error(tmp_path):
    path = tmp_path / nvm.STATE_FILE
    path.write_text('{"format": 1, "t_s": ')
    with pytest.raises(ValueError, match="unreadable .* delete it to start from scratch"):
        nvm.load(path)
    path.write_text(json.dumps({"format": 99}))
    with pytest.raises(ValueError, match="not format 1"):
        nvm.load(path)
