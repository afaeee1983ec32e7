"""FDIR's momentum budget (gyro against wheels) and Sun-sensor plausibility, on hand-made samples.

References: conservation of the body's angular momentum with internal wheels (I Δω =
-Δh for a spacecraft at rest with no external torque: what one wheel gains, the body
loses), the cosine law of coarse Sun cells on a cube's six faces (their summed light
lies between 1 and √3 Suns), and the angle between two unit vectors (acos of their
dot product). Bounds: firmware_sim.stages.fdir (MOMENTUM_*, CSS_*, FSS_*, SUN_SAMPLES).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim.config import FswConfig
from firmware_sim.stages import fdir as fdir_stage
from firmware_sim.stages.drivers import Sample
from firmware_sim.stages.guard import Ledger
from firmware_sim.stages.model import FswModel

DT = 0.1


class _Drivers:
    def __init__(self, isolated):
        self.samples, self.isolated, self.tick_us, self.epoch_jd_utc = {}, isolated, 100_000, 2460755.0
        self.css_sum = math.nan

    def fresh(self, key, t_s, max_age_s=None):
        s = self.samples.get(key)
        return s if s is not None and s.valid and key not in self.isolated else None


class _Est:
    """An orbit estimate and the onboard Sun in view along +x (ECI)."""
    ekf = object()

    def references(self, t_s, clock):
        return np.array([1.0, 0.0, 0.0]), np.array([2e-5, 0.0, 3e-5])


class _Ctl:
    def __init__(self, n):
        self.wheel_torque_cmd = np.zeros(n)
        self.dipole_cmd = np.zeros(3)
        self.thrust_on = False


def _fdir():
    f = fdir_stage.Fdir(Ledger())
    f.ledger.counters.update({"fdir_isolations": 0, "fdir_gate_refused": 0, "fdir_wheels_failed": 0})
    f.model = FswModel(FswConfig())
    return f, _Drivers(f.isolated)


def _spin_up(gyro_lies: bool = False, tach_lies: bool = False, seconds: float = 8.0):
    """Wheel 0 (body x) driven at 1 mN m from rest: its momentum grows by 1e-3 N m s a
    second and the body's rate about x falls by that over I_xx. A lying gyro reads
    zero; a lying tachometer reads the wheel still."""
    f, d = _fdir()
    ctl = _Ctl(f.model.n_wheels)
    ctl.wheel_torque_cmd[0] = 1e-3
    c = f.model.cfg
    i_xx = f.model.inertia[0, 0]
    axis = f.model.wheel_axes[0]
    when = None
    for k in range(int(seconds / DT)):
        t = k * DT
        h = 1e-3 * t
        d.samples["gyro"] = Sample(t, np.zeros(3) if gyro_lies else -h / i_xx * axis, True)
        speeds = np.zeros(f.model.n_wheels)
        speeds[0] = 0.0 if tach_lies else h / c.wheel_rotor_inertia_kgm2
        d.samples["tach"] = Sample(t, speeds, True)
        f.check(t, d, _Est(), ctl)
        if f.isolated and when is None:
            when = t
    return f, when


def test_a_momentum_exchange_the_gyro_sees_is_no_fault():
    f, when = _spin_up()
    assert when is None and not f.isolated
    assert f.momentum_residual_Nms < 1e-9   # I Δω + Δh = 0 to rounding; ω × H is ~1e-8 here


@pytest.mark.parametrize("liar, other", [("gyro", "tach"), ("tach", "gyro")])
def test_the_lying_side_of_the_budget_is_isolated(liar, other):
    """A gyro that misses the exchange the tachometers show (and the command asked
    for) is isolated; tachometers that miss the command while the gyro sees the body
    turn are. Within MOMENTUM_WINDOWS windows of MOMENTUM_WINDOW_S, plus one tick."""
    f, when = _spin_up(gyro_lies=liar == "gyro", tach_lies=liar == "tach")
    assert liar in f.isolated and other not in f.isolated
    assert when <= fdir_stage.MOMENTUM_WINDOWS * fdir_stage.MOMENTUM_WINDOW_S + DT + 1e-9
    # 2 s of a 1 mN m exchange unseen by one side: 2e-3 N m s of residual
    assert f.momentum_residual_Nms == pytest.approx(2e-3, rel=0.02)
    texts = [t for _, t in f.ledger.events]
    assert any(t.startswith(f"FDIR {liar} isolated: momentum off") for t in texts)
    assert all(len(t) <= 50 for t in texts)


def _sun(css_sum: float, fss_deg: float | None, n: int = 15):
    f, d = _fdir()
    ctl = _Ctl(f.model.n_wheels)
    when = None
    for k in range(n):
        t = k * DT
        d.samples["css"] = Sample(t, np.array([1.0, 0.0, 0.0]), True)
        d.css_sum = css_sum
        if fss_deg is not None:
            a = math.radians(fss_deg)
            d.samples["fss"] = Sample(t, np.array([math.cos(a), math.sin(a), 0.0]), True)
        f.check(t, d, _Est(), ctl)
        if f.isolated and when is None:
            when = k
    return f, when


def test_coarse_cells_summing_more_light_than_the_sun_gives_are_isolated():
    """Six cube faces sum to at most √3 Suns; with the albedo allowance and margin the
    bound is 1.25 √3 + 0.4 = 2.565. Three cells stuck at full scale and a fourth lit:
    3.2 Suns, isolated on the SUN_SAMPLES-th sample; 1.7 Suns is a Sun off a corner."""
    lo, hi = _with_model()._css_bounds()
    # 2000 sampled directions: the extremes (a face, a corner) are approached within 0.03
    assert (lo, hi) == pytest.approx((1.0, math.sqrt(3.0)), abs=0.03)
    f, when = _sun(3.2, None)
    assert "css" in f.isolated and when == fdir_stage.SUN_SAMPLES - 1
    assert any(t.startswith("FDIR css isolated: sum 3.20 Suns > 2.5") for _, t in f.ledger.events)
    f, when = _sun(1.7, None)
    assert not f.isolated and f.css_sum == 1.7


def _with_model():
    f = fdir_stage.Fdir(Ledger())
    f.model = FswModel(FswConfig())
    return f


@pytest.mark.parametrize("deg, isolated", [(45.0, True), (10.0, False)])
def test_fine_sun_sensor_far_from_the_coarse_direction_is_isolated(deg, isolated):
    f, when = _sun(1.2, deg)
    assert ("fss" in f.isolated) == isolated and "css" not in f.isolated
    assert f.fss_css_angle_rad == pytest.approx(math.radians(deg), abs=1e-9)
    if isolated:
        assert when == fdir_stage.SUN_SAMPLES - 1
        assert any(t == "FDIR fss isolated: 45 deg from CSS" for _, t in f.ledger.events)


def test_fine_sun_vector_off_unit_norm_is_isolated():
    f, d = _fdir()
    for k in range(fdir_stage.SUN_SAMPLES):
        d.samples["fss"] = Sample(k * DT, np.array([1.0, 0.0, 0.01]), True)   # |v| = 1.00005
        f.check(k * DT, d, _Est(), _Ctl(f.model.n_wheels))
    assert "fss" in f.isolated
    assert any(t == "FDIR fss isolated: |v| 1.000050, not a unit" for _, t in f.ledger.events)
