"""The flight software's input guard and cycle guard (firmware_sim.core), case by case.

References: the physical bands of firmware_sim.core (each constant says where it comes
from: WGS-84 radii, the LEO band to 2000 km, escape speed √(2μ/r), the strongest
surface geomagnetic field ≈ 67 000 nT of WMM2025, a Sun sensor's horizon at 90°, the
onboard leap-second table from 2012-07-01); the failures reproduced in issue 13
(garbage BENCH_CONFIG/BENCH_EPOCH driving the orbit EKF to ~1e22 m, random frames on
valid ids crashing QUEST); the ECEF→ECI reference fix of test_fsw_core (pyerfa,
IAU 2006/2000A, within 16 m).  `recorded_run()` is a clean closed-loop run of the
quick-start (plant → sensors → DirectLink), recorded once and replayed open loop into
fresh flight software here and in test_bus_fuzz.py.
"""
from __future__ import annotations

import functools
import math
from types import MappingProxyType

import numpy as np
import pytest

from firmware_sim import core
from firmware_sim.config import MODE_ID, FswConfig
from firmware_sim.core import FAULTS_TO_RESET, STALE_BIT, FlightSoftware, Sample
from firmware_sim.attitude import mekf
from firmware_sim.attitude.quest import quest
from plant.environment import frames as plant_frames
from plant.environment.time import Epoch
from protocols.can_codec import CanCodec, DecodedFrame

CODEC = CanCodec()
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
T_US = 10_000_000
R_GCRF = np.array([6778137.0 * 0.6, 6778137.0 * 0.64, 6778137.0 * 0.48])
V_GCRF = np.array([-4700.0, 1500.0, 3900.0])


def frame(name: str, raw: dict) -> DecodedFrame:
    return DecodedFrame(name, MappingProxyType(raw), CODEC.ids[name], 0.0)


def bench_frames(tick_us=100_000, day=None, tod_us=None, run_id=0):
    mjd = (EPOCH.jd1_utc - 2400000.5) + EPOCH.jd2_utc
    d = math.floor(mjd)
    return [frame("BENCH_CONFIG", {"tick_us": tick_us, "epoch_mjd_day": d if day is None else day}),
            frame("BENCH_EPOCH", {"epoch_tod_us": int(round((mjd - d) * 86400e6)) if tod_us is None else tod_us,
                                  "run_id": run_id})]


def gps_frames(r_scale=1.0, v_scale=1.0, tow_offset_ms=0, week=None, tow_ms=None):
    """A GPS sample of the reference state (test_fsw_core), optionally spoiled."""
    jd1, jd2 = EPOCH.jd_utc_parts(T_US)
    R, Rdot = plant_frames.gcrf_to_itrf(jd1, jd2)
    r_itrf, v_itrf = plant_frames.state_gcrf_to_itrf(R_GCRF, V_GCRF, R, Rdot)
    r_itrf, v_itrf = r_itrf * r_scale, v_itrf * v_scale
    w, tow_s = EPOCH.gps_week_tow(T_US)
    pos = CODEC.from_physical("GPS_POS_XY", {"x": r_itrf[0], "y": r_itrf[1]})
    zv = CODEC.from_physical("GPS_POS_Z_VX", {"z": r_itrf[2], "vx": v_itrf[0]})
    vel = CODEC.from_physical("GPS_VEL_YZ", {"vy": v_itrf[1], "vz": v_itrf[2]})
    t = {"week": w if week is None else week,
         "tow_ms": int(round(tow_s * 1000)) + tow_offset_ms if tow_ms is None else tow_ms,
         "epoch_mod": 100, "seq": 0, "valid": 1, "fix": 2, "fault": 0}
    return [frame("GPS_TIME", t), frame("GPS_POS_XY", pos), frame("GPS_POS_Z_VX", zv), frame("GPS_VEL_YZ", vel)]


def mag_frame(b_nT, epoch_mod, valid=1):
    raw = CODEC.from_physical("MAG", {"bx": b_nT[0], "by": b_nT[1], "bz": b_nT[2]})
    return frame("MAG", {**raw, "epoch_mod": epoch_mod % 256, "seq": 0, "valid": valid, "saturated": 0, "fault": 0})


def health_mask(fsw) -> int:
    return fsw.health()[1]["stale_sensor_mask"]


@functools.lru_cache(maxsize=1)
def recorded_run(n_ticks: int = 400):
    """(FswConfig, [(t_us, tick_mod, frames)]) of a clean closed-loop quick-start run."""
    from test_fsw_core import Loop, scenario
    loop = Loop(scenario())
    ticks = []
    inner = loop._on_tick

    def record(ti):
        ticks.append((ti.t_us, ti.tick_mod, ti.frames))
        return inner(ti)
    loop.link.on_tick = record
    loop.run(n_ticks)
    return loop.cfg, tuple(ticks), loop.fsw


def replay(n: int | None = None) -> FlightSoftware:
    cfg, ticks, _ = recorded_run()
    fsw = FlightSoftware(cfg, CODEC)
    for t_us, tick_mod, frames in ticks[:n]:
        fsw.cycle(t_us, tick_mod, frames)
    return fsw


# ------------------------------------------------------------------ bench timing

def test_garbage_bench_config_and_epoch_are_refused_and_the_ones_in_force_kept():
    """Issue 13: random BENCH_CONFIG / BENCH_EPOCH payloads drove the orbit EKF to ~1e22 m.
    Each garbage frame is refused with its reason, the timing in force stays, the cycle
    is degraded, and the GPS fix still lands on the pyerfa reference within 16 m."""
    # orbit-only, GPS-only: nothing else makes the first cycles degraded
    fsw = FlightSoftware(FswConfig(adcs="external", sensors_fitted=("gps",)), CODEC)
    fsw.cycle(0, 0, bench_frames())
    jd0, tick0 = fsw.epoch_jd_utc, fsw.tick_us
    assert fsw.rejected == {} and not fsw.degraded
    day = bench_frames()[0].signals["epoch_mjd_day"]
    garbage = [*bench_frames(tick_us=0), *bench_frames(tick_us=4_000_000_000), *bench_frames(day=1),
               *bench_frames(tod_us=1_000_000_000_000), *bench_frames(day=day + 1, run_id=7),
               *bench_frames()]                       # the config in force again: fine
    fsw.cycle(100_000, 1, garbage)
    assert fsw.epoch_jd_utc == jd0 and fsw.tick_us == tick0
    assert dict(fsw.rejected) == {"BENCH_CONFIG:tick_period_out_of_range": 2,
                                  "BENCH_CONFIG:epoch_outside_onboard_time_table": 1,
                                  "BENCH_EPOCH:time_of_day_beyond_day": 1,
                                  "BENCH_CONFIG:disagrees_with_config_in_force": 1,
                                  "BENCH_EPOCH:disagrees_with_epoch_in_force": 1}
    assert fsw.counters["frames_rejected"] == 6 and fsw.telemetry["frames_rejected"] == 6
    assert fsw.degraded and fsw.health()[1]["degraded"] == 1
    fsw.cycle(T_US, 100, gps_frames())
    assert np.linalg.norm(fsw.ekf.x[:3] - R_GCRF) < 16.0


# ------------------------------------------------------------------ GPS

@pytest.mark.parametrize("spoil, reason", [
    (dict(r_scale=0.5), "position_outside_leo_band"),            # 3400 km from the centre
    (dict(r_scale=1.5), "position_outside_leo_band"),            # 3800 km altitude
    (dict(v_scale=0.2), "speed_outside_orbit_band"),             # 1.5 km/s
    (dict(v_scale=2.0), "speed_outside_orbit_band"),             # 15 km/s > escape 10.8 km/s
    (dict(tow_ms=604_800_000), "time_of_week_beyond_week"),
    (dict(week=1000), "gps_time_outside_onboard_time_table"),   # 1999
    (dict(tow_offset_ms=10_000), "gps_time_disagrees_with_bench_clock"),
])
def test_gps_fix_outside_its_bands_is_refused_and_the_device_marked_stale(spoil, reason):
    fsw = FlightSoftware(FswConfig(), CODEC)
    fsw.cycle(T_US, 100, bench_frames() + gps_frames(**spoil))
    assert fsw.ekf is None and "gps" not in fsw.samples
    assert dict(fsw.rejected) == {f"GPS_TIME:{reason}": 1}
    assert health_mask(fsw) >> STALE_BIT["gps"] & 1
    assert any(f"GPS_TIME:{reason}" in text for _, text in fsw.events)
    fsw.cycle(T_US, 100, gps_frames())                    # a good fix of the same epoch is taken
    assert fsw.ekf is not None


def test_a_good_fix_passes_every_band():
    fsw = FlightSoftware(FswConfig(), CODEC)
    fsw.cycle(T_US, 100, bench_frames() + gps_frames())
    assert fsw.rejected == {} and np.linalg.norm(fsw.ekf.x[:3] - R_GCRF) < 16.0


# ------------------------------------------------------------------ magnetometer, Sun sensor, wheels

@pytest.mark.parametrize("b_nT", [(120_000.0, 0.0, 0.0), (60_000.0, 60_000.0, 0.0), (0.0, 0.0, 0.0)])
def test_magnetometer_field_no_earth_has_is_refused_stale_sample_kept(b_nT):
    """|B| above 80 000 nT (the strongest surface field, ~67 000 nT, plus margin) or
    below 1000 nT: refused; the last good sample stays; MAG shows stale in FSW_HEALTH
    for sensor_timeout_s (5 s) after the last refusal, then clears."""
    fsw = FlightSoftware(FswConfig(), CODEC)
    fsw.cycle(0, 0, [mag_frame((20_000.0, -5_000.0, 30_000.0), 0)])
    held = fsw.samples["mag"]
    fsw.cycle(100_000, 1, [mag_frame(b_nT, 1)])
    assert fsw.samples["mag"] is held
    assert dict(fsw.rejected) == {"MAG:field_magnitude_not_geomagnetic": 1}
    assert health_mask(fsw) >> STALE_BIT["mag"] & 1 and fsw.degraded
    for k in range(2, 60):
        fsw.cycle(k * 100_000, k, [mag_frame((20_000.0, -5_000.0, 30_000.0), k)])
        bit = health_mask(fsw) >> STALE_BIT["mag"] & 1
        assert bit == (k * 0.1 - 0.1 < 5.0 - 1e-9)


def test_an_invalid_magnetometer_frame_is_the_devices_word_not_a_refusal():
    fsw = FlightSoftware(FswConfig(), CODEC)
    fsw.cycle(0, 0, [mag_frame((0.0, 0.0, 0.0), 0, valid=0)])
    assert fsw.rejected == {} and fsw.counters["invalid"] == 1


def test_sun_angle_beyond_the_horizon_and_wheel_beyond_rating_are_refused():
    fsw = FlightSoftware(FswConfig(), CODEC)
    fss = CODEC.from_physical("FSS", {"alpha": 95.0, "beta": 3.0})
    fss.update(intensity=200, epoch_mod=0, seq=0, valid=1, in_fov=1, eclipse=0, fault=0)
    # 650 rad/s rated: 1300 rad/s is the most a tachometer of it can read
    tach = CODEC.from_physical("TACH_0", {"w_0": 10.0, "w_1": 1500.0, "w_2": 0.0})
    tach.update(epoch_mod=0, seq=0, valid=1, fault=0)
    fsw.cycle(0, 0, [frame("FSS", fss), frame("TACH_0", tach)])
    assert dict(fsw.rejected) == {"FSS:sun_angle_beyond_sensor_horizon": 1, "TACH_0:wheel_speed_beyond_rating": 1}
    assert "fss" not in fsw.samples and "tach" not in fsw.samples
    mask = health_mask(fsw)
    assert mask >> STALE_BIT["fss"] & 1 and mask >> STALE_BIT["tach"] & 1


# ------------------------------------------------------------------ the cycle guard

def test_clean_recorded_run_has_no_refusal_and_no_fault():
    """Validation of good input must not touch it: the clean run refuses nothing."""
    _, ticks, fsw = recorded_run()
    assert fsw.counters["cycles"] == len(ticks)
    assert fsw.rejected == {} and fsw.faults == {}
    assert fsw.counters["estimator_faults"] == fsw.counters["software_errors"] == 0


def test_nonfinite_orbit_estimate_is_undone_counted_and_the_filter_restarted(monkeypatch):
    """A predict that returns NaN: the estimate before the stage is kept (bit for bit),
    counted, the cycle degraded; FAULTS_TO_RESET cycles in a row restart the EKF from
    the next GPS fix and send the spacecraft to safe."""
    fsw = replay(40)
    real_predict = core.orbit_ekf.predict

    def nan_predict(spec, state, *args, **kw):
        real_predict(spec, state, *args, **kw)
        state.x = state.x * math.nan
    monkeypatch.setattr(core.orbit_ekf, "predict", nan_predict)
    _, ticks, _ = recorded_run()
    x_before, p_before = fsw.ekf.x.copy(), fsw.ekf.P.copy()
    fsw.cycle(*ticks[40])
    assert np.array_equal(fsw.ekf.x, x_before) and np.array_equal(fsw.ekf.P, p_before)
    assert fsw.counters["nonfinite_state"] == 1 and fsw.faults[("orbit", "nonfinite_state")] == 1
    assert fsw.degraded
    for k in range(41, 40 + FAULTS_TO_RESET):
        fsw.cycle(*ticks[k])
    assert fsw.ekf is None and fsw.mode == MODE_ID["safe"]
    assert any("orbit: estimator restarted" in text for _, text in fsw.events)
    monkeypatch.setattr(core.orbit_ekf, "predict", real_predict)
    for k in range(40 + FAULTS_TO_RESET, 70):
        fsw.cycle(*ticks[k])
    assert fsw.ekf is not None and np.isfinite(fsw.ekf.x).all()


def test_a_programming_error_is_counted_logged_and_answered_with_zero_commands(monkeypatch):
    """An exception that no input explains (a TypeError in the controller) must not end
    the flight software, nor vanish: counted as a software error, its type and place in
    the events (first, then every tenfold), its traceback kept; the cycle answers with
    zero torques, no thrust, and goes safe."""
    fsw = replay(40)
    _, ticks, _ = recorded_run()

    def broken(*args):
        raise TypeError("unsupported operand")
    monkeypatch.setattr(fsw.control, "step", broken)
    cmds = dict(fsw.cycle(*ticks[40]))
    assert cmds["WHEEL_TORQUE_CMD_0"]["torque_0"] == 0 and cmds["THRUST_CMD"]["on"] == 0
    assert cmds["MTQ_CMD"]["dipole_x"] == 0
    assert fsw.counters["software_errors"] == 1 and fsw.mode == MODE_ID["safe"]
    assert "TypeError: unsupported operand" in fsw.last_error
    for k in range(41, 52):
        fsw.cycle(*ticks[k])
    logged = [text for _, text in fsw.events if text.startswith("control failed")]
    assert logged == ["control failed x1: TypeError at broken:" + logged[0].rsplit(":", 1)[1],
                      "control failed x10: TypeError at broken:" + logged[0].rsplit(":", 1)[1]]
    assert fsw.counters["software_errors"] == 12 and fsw.telemetry["fsw_faults"] == 12


def test_quest_on_collinear_vectors_keeps_the_estimate_and_counts_it(monkeypatch):
    """Sun parallel to the field: QUEST itself divides by zero on such a pair (shown
    below); the cycle skips it (one field update instead) and counts it."""
    with pytest.raises(ZeroDivisionError):
        quest(np.array([[1.0, 0, 0], [1.0, 0, 0]]), np.array([[0, 1.0, 0], [0, 1.0, 0]]), np.array([1.0, 1.0]))
    fsw = replay(40)
    _, ticks, _ = recorded_run()
    t_us = ticks[40][0]
    t_s = t_us * 1e-6
    u = np.array([0.6, 0.0, 0.8])
    monkeypatch.setattr(fsw.estimation, "references", lambda t, clock: (u, 3e-5 * u))
    fsw.samples["mag"] = Sample(t_s, 3e-5 * u, True)
    fsw.samples["fss"] = Sample(t_s, u.copy(), True)
    monkeypatch.setattr(fsw.drivers, "ingest", lambda *a: None)
    fsw.cycle(t_us, ticks[40][1], ())
    assert fsw.q_quest is None and fsw.faults[("attitude", "collinear_vectors")] == 1
    assert np.isfinite(fsw.att.q_ib).all() and fsw.counters["estimator_faults"] == 0
