"""The flight software's fast paths against the slow, per-cycle evaluations they replace.

References named per test: the per-cycle onboard models of firmware_sim.onboard
(frames.ecef_to_eci_matrix, sun.sun_position_eci_m, wmm.field_ecef_nT) for the
window-held slow terms of onboard.references (error bound stated in its module doc:
Sun ≤ 6e-5° over half a 10 s window, rotation ≤ 1e-5″), numpy.cross /
numpy.linalg.norm for the scalar helpers, and CanCodec.to_physical (the DBC's
raw · factor + offset) for the drivers' conversion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim import mathutil as mu
from firmware_sim.config import FswConfig
from firmware_sim.core import _SIGNALS_USED, FlightSoftware
from firmware_sim.onboard import frames, references, sun, wmm
from firmware_sim.onboard.time import decimal_year
from protocols.can_codec import CanCodec

TT_MINUS_UTC_DAYS = 69.184 / 86400.0
JD_EPOCH = 2460754.0   # 2025-03-20 12:00 UTC, the quickstart epoch


def _angle_deg(a, b) -> float:
    # atan2 keeps the precision of tiny angles (acos near 1 resolves only ~1e-6°)
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b)))


def _orbit(t_s):
    """A 400 km, 51.6° circular orbit (the quickstart's), position at t_s [m]."""
    n = 2 * math.pi / 5553.6
    r, i = 6778137.0, math.radians(51.64)
    u = n * t_s
    return r * np.array([math.cos(u), math.sin(u) * math.cos(i), math.sin(u) * math.sin(i)])


def test_window_held_references_vs_per_cycle_evaluation():
    """Reference: the per-cycle onboard models (frames.ecef_to_eci_matrix,
    sun.sun_position_eci_m, wmm.field_ecef_nT at the cycle's own time). Over one orbit
    at 1 s steps with the slow terms held over 10 s windows (evaluated at the centre),
    the Sun direction stays within 1e-4° (bound 6e-5°: ≈ 1°/day × 5 s; 5.75e-5° measured), the field
    direction within 1e-6° and its magnitude within 1e-3 nT, and the ECEF→ECI matrix
    within 1e-4″ — all ≪ 0.01° and the sensor noise (CSS 2°, magnetometer ≈ 0.3°)."""
    model = wmm.load_wmm()
    w = references.REFERENCE_WINDOW_S
    worst_sun = worst_b = worst_bmag = worst_rot = 0.0
    for t_s in np.arange(0.0, 5554.0, 1.0):
        jd = JD_EPOCH + t_s / 86400.0
        k = math.floor(t_s / w)
        jd_c = JD_EPOCH + (k + 0.5) * w / 86400.0
        slow = references.slow_terms(model, jd_c, jd_c + TT_MINUS_UTC_DAYS)
        r = _orbit(t_s)
        s_fast, b_fast = references.references(slow, jd, r)
        # per cycle, the way the flight software evaluated them before the window
        M = frames.ecef_to_eci_matrix(jd, jd + TT_MINUS_UTC_DAYS)
        r_sun = sun.sun_position_eci_m(jd + TT_MINUS_UTC_DAYS)
        b_ref = M @ wmm.field_ecef_nT(model, M.T @ r, decimal_year(jd)) * 1e-9
        if not sun.in_shadow(r, r_sun):
            assert s_fast is not None
            worst_sun = max(worst_sun, _angle_deg(s_fast, sun.sun_direction_from_sat(r, r_sun)))
        else:
            assert s_fast is None
        worst_b = max(worst_b, _angle_deg(b_fast, b_ref))
        worst_bmag = max(worst_bmag, abs(np.linalg.norm(b_fast) - np.linalg.norm(b_ref)) * 1e9)
        E = references.ecef_to_eci_matrix(slow, jd).T @ M
        # rotation angle of E from its antisymmetric part (precise for small angles)
        worst_rot = max(worst_rot, math.degrees(0.5 * np.linalg.norm(
            [E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])) * 3600)
    assert worst_sun < 1e-4
    assert 1e-6 < worst_sun          # the hold is really there (Sun moves 1.1e-5°/s)
    assert worst_b < 1e-6
    assert worst_bmag < 1e-3
    assert worst_rot < 1e-4


def test_window_zero_evaluates_every_cycle_to_round_off():
    """Reference: the per-cycle onboard models at the same instant. With a window of 0
    the slow terms are evaluated at the cycle's time, and the fused kernel agrees with
    frames/sun/wmm to round-off (1e-12 relative)."""
    model = wmm.load_wmm()
    jd = JD_EPOCH + 1234.5 / 86400.0
    r = _orbit(1234.5)
    slow = references.slow_terms(model, jd, jd + TT_MINUS_UTC_DAYS)
    s_fast, b_fast = references.references(slow, jd, r)
    M = frames.ecef_to_eci_matrix(jd, jd + TT_MINUS_UTC_DAYS)
    np.testing.assert_allclose(references.ecef_to_eci_matrix(slow, jd), M, rtol=0, atol=1e-14)
    b_ref = M @ wmm.field_ecef_nT(model, M.T @ r, decimal_year(jd)) * 1e-9
    np.testing.assert_allclose(b_fast, b_ref, rtol=1e-12)
    r_sun = sun.sun_position_eci_m(jd + TT_MINUS_UTC_DAYS)
    np.testing.assert_allclose(s_fast, sun.sun_direction_from_sat(r, r_sun), rtol=0, atol=1e-15)


def test_slow_terms_follow_the_window_not_the_call_history():
    """Reference: determinism (DESIGN.md, bit-identical outputs in every run mode): the
    slow terms a cycle uses depend on its time only, whichever cycles asked before."""
    a = FlightSoftware(FswConfig())
    b = FlightSoftware(FswConfig())
    a.epoch_jd_utc = b.epoch_jd_utc = JD_EPOCH
    for t in (0.1, 3.0, 9.9):
        a._slow_terms(t)
    sa, sb = a._slow_terms(7.3), b._slow_terms(7.3)
    assert sa is a._slow_terms(0.0)                   # one evaluation per window
    np.testing.assert_array_equal(sa.c_gcrf_tod, sb.c_gcrf_tod)
    np.testing.assert_array_equal(sa.r_sun_eci_m, sb.r_sun_eci_m)
    assert a._slow_terms(10.0) is not sa              # the next window
    jd_c = JD_EPOCH + 5.0 / 86400.0                   # evaluated at the window centre
    np.testing.assert_array_equal(sa.r_sun_eci_m, sun.sun_position_eci_m(jd_c + TT_MINUS_UTC_DAYS))


@pytest.mark.parametrize("seed", range(5))
def test_scalar_vector_helpers_equal_numpy_bit_for_bit(seed):
    """Reference: numpy.cross and numpy.linalg.norm (independent implementation); the
    helpers must give the same bits, so replacing them changed no output."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    for _ in range(200):
        a, b = rng.normal(size=3) * 10.0 ** rng.integers(-9, 7), rng.normal(size=3) * 10.0 ** rng.integers(-9, 7)
        assert np.array_equal(mu.cross3(a, b), np.cross(a, b))
        assert mu.norm3(a) == np.linalg.norm(a)


def test_driver_conversion_equals_codec_to_physical():
    """Reference: CanCodec.to_physical (raw · factor + offset from the DBC): the
    drivers' precomputed conversion gives the same floats for extreme and random raws."""
    codec = CanCodec()
    fsw = FlightSoftware(FswConfig(), codec)
    rng = np.random.default_rng(np.random.SeedSequence(7))
    for name, keys in _SIGNALS_USED.items():
        spec = {s.name: s for s in codec.messages[name].signals}
        for _ in range(50):
            raw = {k: int(rng.integers(spec[k].raw_min, spec[k].raw_max + 1)) for k in keys}
            phys = codec.to_physical(name, raw)
            assert fsw._physical(name, raw) == [phys[k] for k in keys]


def test_lazy_telemetry_is_the_state_the_cycle_left():
    """Reference: the telemetry row of the cycle (the previous eager construction):
    reading it late (after queueing a command) or twice gives the same row; none
    before the first cycle."""
    fsw = FlightSoftware(FswConfig())
    assert fsw.telemetry == {}
    fsw.cycle(0, 0, ())
    row = dict(fsw.telemetry)
    fsw.queue("set_mode", "safe")               # queued: no effect before the next cycle
    assert fsw.telemetry == row and fsw.telemetry is fsw.telemetry
    assert row["t_s"] == 0.0 and math.isnan(row["q_est_w"])
    fsw.cycle(100_000, 1, ())
    assert fsw.telemetry["t_s"] == pytest.approx(0.1, abs=1e-12)
    assert fsw.telemetry["mode_name"] == "safe"


class _ListLog:
    def __init__(self):
        self.rows = []

    def append(self, row):
        self.rows.append(row)

    def close(self):
        pass


def test_runner_logs_each_cycle_after_answering_it_and_before_the_next():
    """Reference: the eager logging of the runner (one row per cycle, the row of that
    cycle): deferred past the answer, the rows are the same rows, each written before
    the next cycle runs, the last one on close."""
    from types import SimpleNamespace

    from firmware_sim.process import FswRunner
    fsw = FlightSoftware(FswConfig())
    log = _ListLog()
    runner = FswRunner(fsw, log, log_every=1)
    expected = []
    for k in range(3):
        runner.on_tick(SimpleNamespace(t_us=k * 100_000, tick_mod=k, frames=()))
        assert len(log.rows) == k                # this cycle's row waits for the answer
        expected.append(dict(fsw.telemetry, tick=k))
    runner.finish_cycle()
    runner.finish_cycle()                        # once per cycle
    assert len(log.rows) == 3
    runner.close()
    assert log.rows == expected
