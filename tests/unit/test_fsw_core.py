"""The flight-software cycle (firmware_sim.core.FlightSoftware) in a closed loop.

The loop here is the bench's `direct` mode in miniature: plant truth → the real sensor
suite → protocols.lockstep.DirectLink (the exact frames a bus would carry) →
`FlightSoftware.cycle` → actuator commands → plant. References are named per test:
the mode sequence of DESIGN.md / the scenario, the sensor time-out of FswConfig, the
independent IAU 2006/2000A frame transformation of plant.environment.frames (pyerfa),
and the parameter-protocol limits of MAVLink (common.xml PARAM_SET: 16-char ids).
`Loop` is shared with test_fsw_core_burn.py.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from bench.run.build import (build_actuators, build_sensors, environment_of, fsw_config, initial_state, spacecraft_of,
                             tick_us_of)
from bench.run.links import epoch_config
from bench.scenario import load_scenario
from firmware_sim import params as fsw_params
from firmware_sim.config import MODE_ID, FswConfig
from firmware_sim.core import STALE_BIT, FlightSoftware
from plant.environment import frames as plant_frames
from plant.environment.time import Epoch
from plant.plant import Plant
from protocols.can_codec import CanCodec, DecodedFrame
from protocols.lockstep import DirectLink

ROOT = Path(__file__).resolve().parents[2]
QUICKSTART = ROOT / "scenarios" / "quickstart.toml"


def scenario(*overrides: str):
    return load_scenario(QUICKSTART, ["run.mode=\"direct\"", *overrides])


class Loop:
    """One closed-loop run; `step()` is one tick; names in `dropped` never reach the FSW."""

    def __init__(self, scn, cfg_changes: dict | None = None, spec=None, fidelity: str | None = None,
                 pointing_error_q=None):
        self.scn = scn
        self.spec = spec or spacecraft_of(scn)
        r0, v0 = initial_state(scn)
        att = scn.attitude
        self.plant = Plant(self.spec, environment_of(scn), Epoch.from_iso(scn.epoch.utc), r0, v0,
                           q_ib=att.q_ib_unit, w_body_radps=np.radians(att.w_body_degps),
                           tick_us=tick_us_of(scn), fidelity=fidelity or scn.run.fidelity,
                           seed=scn.run.seed, pointing_error_q=pointing_error_q)
        self.suite = build_sensors(scn, self.spec)
        self.cfg = replace(fsw_config(scn, self.spec, self.suite), **(cfg_changes or {}))
        self.codec = CanCodec()
        self.actuators = build_actuators(self.spec, self.plant, self.suite, self.codec)
        self.fsw = FlightSoftware(self.cfg, self.codec)
        day, tod = epoch_config(self.plant)
        self.link = DirectLink(self.codec, self._on_tick, tick_us=self.plant.tick_us, epoch_mjd_day=day,
                               epoch_tod_us=tod, status=lambda: (self.fsw.mode, int(self.fsw.degraded)))
        self.tick = 0
        self.dropped: set[str] = set()
        self.telemetry: list[dict] = []
        self.answers: list[list] = []
        self.truths: list = []

    def _on_tick(self, tick_input):
        cmds = self.fsw.cycle(tick_input.t_us, tick_input.tick_mod, tick_input.frames)
        self.answers.append(cmds)
        self.telemetry.append(dict(self.fsw.telemetry))
        return cmds

    def step(self) -> None:
        truth = self.plant.truth()
        self.truths.append(truth)
        samples = [(n, raw) for n, raw in self.suite.step(truth) if n not in self.dropped]
        res = self.link.step(self.tick, self.plant.t_us, samples)
        self.actuators.apply([(d.name, d.signals) for d in res.commands.values()], self.plant.t_us)
        self.plant.step()
        self.tick += 1

    def run(self, n: int) -> None:
        for _ in range(n):
            self.step()


def _mode_names(loop: Loop) -> list[str]:
    """The modes entered, in order (the first one included)."""
    out = [loop.telemetry[0]["mode_name"]]
    for row in loop.telemetry[1:]:
        if row["mode_name"] != out[-1]:
            out.append(row["mode_name"])
    return out


# a slow tumble with the solar-panel normal (+y) near the Sun (+x ECI at the March
# equinox epoch of the quickstart): q_ib = R_z(−90°)
SLOW_TUMBLE = ("attitude.w_body_degps=[0.2,-0.15,0.1]", "attitude.q_ib=[0.70710678,0.0,0.0,-0.70710678]")


def test_detumble_sun_point_nominal_sequence_with_the_plant_in_the_loop():
    """Reference: the mode sequence of the scenario (detumble → sun_point → nominal,
    DESIGN.md / scenarios/quickstart.toml) with the switching rules of FswConfig: a
    rate below detumble_exit_rate_radps (0.5°/s) held hold_s, then the Sun axis within
    sun_point_ok_rad (5°) held hold_s with an orbit estimate. hold_s = 5 s keeps it short;
    the 6-DOF plant starts at 0.29°/s, so detumble must end at 5.0–5.2 s."""
    loop = Loop(scenario(*SLOW_TUMBLE), dict(hold_s=5.0))
    loop.run(400)
    assert _mode_names(loop) == ["detumble", "sun_point", "nominal"]
    t_sun = next(r["t_s"] for r in loop.telemetry if r["mode_name"] == "sun_point")
    assert 5.0 <= t_sun <= 5.2
    t_nom = next(r["t_s"] for r in loop.telemetry if r["mode_name"] == "nominal")
    # the Sun axis really is on the Sun (truth) when nominal is entered: within 6°
    k = next(i for i, r in enumerate(loop.telemetry) if r["mode_name"] == "nominal")
    tr = loop.truths[k]
    axis_eci = plant_quat_to_dcm(tr.q_ib) @ np.asarray(loop.cfg.sun_axis_body)
    sun_eci = plant_quat_to_dcm(tr.q_ib) @ tr.sun_body_unit
    assert math.degrees(math.acos(np.clip(axis_eci @ sun_eci, -1, 1))) < 6.0
    assert t_nom > t_sun + 5.0
    # every tick got its full command set (wheels, magnetorquers, thruster)
    assert all(len(a) == 3 for a in loop.answers)


def plant_quat_to_dcm(q) -> np.ndarray:
    from plant.plant import quat_to_matrix
    return quat_to_matrix(np.asarray(q, float))


def test_magnetometer_lost_keeps_the_rate_marks_degraded_and_goes_safe():
    """Reference: FswConfig.sensor_timeout_s (5 s) and the FSW_HEALTH stale bit of the
    magnetometer (protocols/cubesat.dbc: bit 1). The magnetometer's frames stop at
    t0 = 10 s: the cycle still answers every tick with its three command frames,
    `degraded` is set within the 1 s freshness limit, the mode is safe once the
    time-out has passed (t0 + 5 s, within one tick), and the health bit is up."""
    loop = Loop(scenario(*SLOW_TUMBLE), dict(hold_s=5.0))
    loop.run(100)
    assert not loop.fsw.degraded
    loop.dropped.add("MAG")
    loop.run(80)
    tm = loop.telemetry
    assert all(len(a) == 3 for a in loop.answers)
    t_deg = next(r["t_s"] for r in tm[100:] if r["degraded"])
    assert t_deg <= 10.0 + 1.0 + 0.11
    t_safe = next(r["t_s"] for r in tm[100:] if r["mode_name"] == "safe")
    assert t_safe == pytest.approx(10.0 - 0.1 + loop.cfg.sensor_timeout_s, abs=0.11)
    assert tm[-1]["mode_name"] == "safe"
    name, raw = loop.fsw.health()
    assert name == "FSW_HEALTH" and raw["mode"] == MODE_ID["safe"] and raw["degraded"] == 1
    assert raw["stale_sensor_mask"] == 1 << STALE_BIT["mag"]
    # the health frame encodes against the DBC
    assert loop.codec.decode(loop.codec.encode(name, raw)).signals["stale_sensor_mask"] == 2


def _same(a: list[dict], b: list[dict]) -> bool:
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        if ra.keys() != rb.keys():
            return False
        for k in ra:
            x, y = ra[k], rb[k]
            if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
                continue
            if x != y:
                return False
    return True


def test_two_identical_runs_give_identical_telemetry_and_commands():
    """Reference: DESIGN.md, 'the same scenario and seed must give bit-identical
    flight-software outputs': two runs, compared value for value (NaN = NaN), and a
    third with another sensor seed must differ (the comparison can fail)."""
    runs = []
    for seed in (1, 1, 2):
        loop = Loop(scenario(*SLOW_TUMBLE, f"run.seed={seed}"), dict(hold_s=5.0))
        loop.run(120)
        runs.append(loop)
    assert _same(runs[0].telemetry, runs[1].telemetry)
    assert runs[0].answers == runs[1].answers
    assert not _same(runs[0].telemetry, runs[2].telemetry)


def _gps_frames(codec: CanCodec, week: int, tow_ms: int, r_ecef, v_ecef, epoch_mod: int) -> list[DecodedFrame]:
    def frame(name, phys, extra):
        raw = codec.from_physical(name, phys) if phys else {}
        raw.update(extra)
        return DecodedFrame(name, MappingProxyType(raw), codec.ids[name], 0.0)
    return [frame("GPS_TIME", {}, dict(week=week, tow_ms=tow_ms, epoch_mod=epoch_mod, seq=0, valid=1, fix=2, fault=0)),
            frame("GPS_POS_XY", {"x": r_ecef[0], "y": r_ecef[1]}, {}),
            frame("GPS_POS_Z_VX", {"z": r_ecef[2], "vx": v_ecef[0]}, {}),
            frame("GPS_VEL_YZ", {"vy": v_ecef[1], "vz": v_ecef[2]}, {})]


@pytest.mark.parametrize("with_bench_epoch", [True, False])
def test_gps_driver_reproduces_a_known_ecef_fix_in_eci(with_bench_epoch):
    """Reference: plant.environment.frames (pyerfa, IAU 2006/2000A, UT1 = UTC, no polar
    motion) for a GCRF state at 2025-03-20 12:00:10 UTC turned into its ITRF fix; the
    GPS driver (GPS week/TOW of GPS_TIME → firmware_sim.onboard.frames.gps_fix_to_eci)
    must give it back within the onboard rotation's stated bound of 0.5″
    (firmware_sim.onboard.frames): 0.5″ × 6.8e6 m = 16 m, 0.5″ × 7.7 km/s = 0.019 m/s,
    plus the DBC quantisation (1 cm, 1 mm/s). Without the bench epoch the flight
    software takes its time from the receiver, with the same accuracy."""
    epoch = Epoch.from_iso("2025-03-20T12:00:00Z")
    t_us = 10_000_000
    jd1, jd2 = epoch.jd_utc_parts(t_us)
    r_gcrf = np.array([6778137.0 * 0.6, 6778137.0 * 0.64, 6778137.0 * 0.48])
    v_gcrf = np.array([-4700.0, 1500.0, 3900.0])
    R, Rdot = plant_frames.gcrf_to_itrf(jd1, jd2)
    r_itrf, v_itrf = plant_frames.state_gcrf_to_itrf(r_gcrf, v_gcrf, R, Rdot)
    week, tow_s = epoch.gps_week_tow(t_us)
    codec = CanCodec()
    fsw = FlightSoftware(FswConfig(), codec)
    frames = _gps_frames(codec, week, int(round(tow_s * 1000)), r_itrf, v_itrf, epoch_mod=100 % 256)
    if with_bench_epoch:
        mjd = (epoch.jd1_utc - 2400000.5) + epoch.jd2_utc
        day = math.floor(mjd)
        frames = [DecodedFrame("BENCH_CONFIG", MappingProxyType({"tick_us": 100_000, "epoch_mjd_day": day}),
                               codec.ids["BENCH_CONFIG"], 0.0),
                  DecodedFrame("BENCH_EPOCH", MappingProxyType({"epoch_tod_us": int(round((mjd - day) * 86400e6)),
                                                                "run_id": 0}), codec.ids["BENCH_EPOCH"], 0.0),
                  *frames]
    fsw.cycle(t_us, 100, frames)
    assert fsw.ekf is not None
    assert np.linalg.norm(fsw.ekf.x[:3] - r_gcrf) < 16.0
    assert np.linalg.norm(fsw.ekf.x[3:] - v_gcrf) < 0.019 + 0.002
    assert fsw.jd_utc(10.0) == pytest.approx(jd1 + jd2, abs=1e-3 / 86400)


def test_every_float_gain_and_limit_has_a_parameter():
    """Reference: MAVLink PARAM_SET/PARAM_VALUE (common.xml): param_id is char[16].
    Every float field of FswConfig has exactly one parameter, ids unique and ≤ 16."""
    names = [p for p, _ in fsw_params.PARAMS]
    fields = [f for _, f in fsw_params.PARAMS]
    assert sorted(fields) == sorted(fsw_params.float_fields())
    assert len(set(names)) == len(names) and all(len(n) <= 16 for n in names)


def test_param_set_and_mode_command_take_effect_at_the_next_cycle():
    """Reference: the command rule of the flight-software process (queued, applied at
    the start of the next cycle): the gain and the derived controller constants change
    only after the following cycle; a commanded mode likewise."""
    loop = Loop(scenario(*SLOW_TUMBLE), dict(hold_s=5.0))
    loop.run(5)
    fsw = loop.fsw
    kp0 = fsw.cfg.kp_Nm
    fsw.queue("param", fsw_params.FIELD_OF["ATT_KP"], 2.5 * kp0)
    fsw.queue("set_mode", "nominal")
    assert fsw.cfg.kp_Nm == kp0 and fsw.ctrl_spec.kp_Nm == kp0 and fsw.mode == MODE_ID["detumble"]
    loop.run(1)
    assert fsw.cfg.kp_Nm == pytest.approx(2.5 * kp0, rel=1e-12)
    assert fsw.ctrl_spec.kp_Nm == pytest.approx(2.5 * kp0, rel=1e-12)
    assert fsw.mode == MODE_ID["nominal"]
    assert any("ground command" in text for _, text in fsw.events)


def test_thrust_level_held_at_10_hz_and_gps_taken_at_1_hz():
    """Reference: seed thesis 000 §3.1–3.2 as configured (10 Hz thrust command, zero-order
    hold; 1 Hz GPS updates of the orbit EKF). With a 20 Hz tick the energy controller's
    level changes only on 100 ms boundaries although its input changes every tick, and
    GPS fixes offered at 2 Hz update the filter once a second."""
    from firmware_sim.orbit import ekf as orbit_ekf
    from firmware_sim.orbit.models import specific_energy
    r = np.array([6778137.0, 0.0, 0.0])
    v = np.array([0.0, 4763.0, 6016.0])
    fsw = FlightSoftware(FswConfig(mode_sequence=("nominal",)), CanCodec())
    fsw.tick_us = 50_000
    fsw.ekf = orbit_ekf.OrbitEkfState.initial(0.0, r, v)
    fsw.control.set_energy_target(specific_energy(r, v, fsw.force) + 20.0)
    levels = []
    for k in range(8):
        fsw.ekf.x[3:] = v * (1.0 + 2e-8 * k)    # the energy deficit shrinks every tick
        fsw.control.step(k * 0.05, k * 50_000, "nominal", fsw.drivers, fsw.estimation, None, fsw.tick_us)
        levels.append(fsw.thrust_cmd_N)
    assert levels[0] == levels[1] and levels[2] == levels[3] and levels[4] == levels[5]
    assert levels[0] > levels[2] > levels[4] > levels[6]
    # GPS at 2 Hz: one update a second
    codec = CanCodec()
    fsw = FlightSoftware(FswConfig(), codec)
    epoch = Epoch.from_iso("2025-03-20T12:00:00Z")
    for k in range(41):                       # 4 s at 10 Hz, a fix every 5 ticks
        t_us = k * 100_000
        frames = []
        if k % 5 == 0:
            jd1, jd2 = epoch.jd_utc_parts(t_us)
            R, Rdot = plant_frames.gcrf_to_itrf(jd1, jd2)
            r_k, v_k = r + v * (k * 0.1), v
            ri, vi = plant_frames.state_gcrf_to_itrf(r_k, v_k, R, Rdot)
            week, tow = epoch.gps_week_tow(t_us)
            frames = _gps_frames(codec, week, int(round(tow * 1000)), ri, vi, epoch_mod=k % 256)
        fsw.cycle(t_us, k, frames)
    assert fsw.counters["gps_fixes"] == 9
    assert fsw.counters["gps_updates"] == 4   # t = 1, 2, 3, 4 s (t = 0 initialises the filter)
