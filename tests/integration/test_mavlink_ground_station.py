"""The flight-software process as a stock ground station sees it: stock pymavlink (always)
and stock MAVProxy 1.8.75 (the `ground` extra; skipped, saying so, where it is not
installed) on UDP loopback, the process lockstepped by the test's plant (the `Plant` of
test_fsw_process: truth -> real sensor frames on a python-can-remote bus).

Checked against the plant's truth: GLOBAL_POSITION_INT / GPS_RAW_INT (geodetic WGS-84,
turned back into ECEF by the closed-form formula, Hofmann-Wellenhof et al. eq. 10.1, and
compared with the truth ECEF position within the receiver's noise), the down velocity
and the course over ground against the truth ECEF velocity in the local NED frame,
ATTITUDE against pymavlink's own Euler angles of ATTITUDE_QUATERNION, SYS_STATUS's
sensor bits (common.xml MAV_SYS_STATUS_SENSOR) before and after the GPS goes silent
for longer than the flight software's sensor_timeout_s (5 s), the modes by name
(HEARTBEAT / CURRENT_MODE custom_mode 1 = DETUMBLE; AVAILABLE_MODES), and mavlink.tlog
stamped on the mission clock (scenario epoch + sim time, within 1 ms: the epoch passes
through a Julian date, ~50 us). MAVProxy, given the shipped custom_mode_map.json in
~/.pymavlink and the run's passphrase in ~/.mavproxy/signing.keys (mavproxy_signing's
find_signing_passphrase), shows the mode by name, the 36 parameters and the position,
and changes the mode by name (`mode SUN_ACQ`, signed).
"""
from __future__ import annotations

import json
import math
import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.quaternion import Quaternion

from firmware_sim import params as fsw_params
from protocols.mavlink import cubesat as dialect
from firmware_sim.config import MODE_ID
from protocols.mavlink_link import CUSTOM_MODE_MAP_FILE, write_private_file
from protocols.transport import RemoteServer, open_bus
from tests.integration.test_fsw_process import Plant, _free_udp_port
from tests.unit.test_mavlink_standard_messages import ecef_of_geodetic, ned_axes

pytestmark = pytest.mark.bus
ROOT = Path(__file__).resolve().parents[2]
UNIX_EPOCH_JD = 2440587.5
GPS_NOISE_BOUND_M = 60.0      # receiver sigma 12.35 m (3-D) and its rounding: ~5 sigma
SENSOR_TIMEOUT_S = 5.0        # FswConfig.sensor_timeout_s
PASSPHRASE = secrets.token_urlsafe(24)


def _stop(proc, timeout_s: float = 10.0) -> None:
    """SIGTERM (SIGINT for MAVProxy, which handles it), then SIGKILL after the timeout."""
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(getattr(proc, "stop_signal", signal.SIGTERM))
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def _epoch_unix_s(plant) -> float:
    e = plant.plant.epoch
    return ((e.jd1_utc - UNIX_EPOCH_JD) + e.jd2_utc) * 86400.0


class Bench:
    """Plant, bus server and the flight-software process sending MAVLink to ``port``;
    every tick's truth kept by sim time, and a filter that can silence a device's frames."""

    def __init__(self, tmp_path: Path, port: int, passphrase: str | None = None):
        self.server = RemoteServer().start()
        self.bus = self.proc = None
        self.truth: dict[int, object] = {}
        self.drop_prefix: str | None = None
        try:
            self.bus = open_bus(self.server.spec)
            self.plant = Plant(self.bus, tmp_path)
            self.out = tmp_path
            signing = []
            if passphrase is not None:
                key_file = write_private_file(tmp_path / "signing_passphrase.txt", passphrase + "\n")
                signing = ["--signing-passphrase-file", str(key_file)]
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "firmware_sim", "--can", self.server.spec,
                 "--config", str(tmp_path / "fsw_config.json"), "--mavlink", f"udpout:127.0.0.1:{port}",
                 "--out", str(tmp_path), *signing],
                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=(tmp_path / "fsw_stderr.log").open("w"))
            self.plant.wait_for_fsw(self.proc)
        except BaseException:
            self.close()
            raise
        self.epoch_unix_s = _epoch_unix_s(self.plant)

    def step(self):
        p = self.plant
        truth = p.plant.truth()
        self.truth[p.plant.t_us] = truth
        frames = [p.codec.encode(n, raw) for n, raw in p.suite.step(truth)
                  if self.drop_prefix is None or not n.startswith(self.drop_prefix)]
        res = p.server.step(p.tick, p.plant.t_us, frames)
        p.actuators.apply([(d.name, dict(d.signals)) for d in res.commands.values()], p.plant.t_us)
        p.plant.step()
        p.tick += 1
        assert res.acked
        return res

    def truth_at(self, t_s: float):
        t_us = min(self.truth, key=lambda k: abs(k - t_s * 1e6))
        assert abs(t_us - t_s * 1e6) <= 50_000, "no truth at the fix time"
        return self.truth[t_us]

    def close(self) -> None:
        _stop(self.proc)
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None
        if self.server is not None:
            self.server.stop()
            self.server = None


@pytest.fixture
def pymavlink_session(tmp_path):
    port = _free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    gcs.mav = dialect.MAVLink(gcs, srcSystem=255, srcComponent=190)
    gcs.mav.robust_parsing = True
    gcs.first_byte = False
    bench = None
    try:
        bench = Bench(tmp_path, port)
        yield bench, gcs
    finally:
        if bench is not None:
            bench.close()
        gcs.close()


def _run(bench, gcs, ticks: int, into: list) -> None:
    for _ in range(ticks):
        bench.step()
        while (m := gcs.recv_match(blocking=False)) is not None:
            into.append(m)
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:
        m = gcs.recv_match(blocking=True, timeout=0.05)
        if m is not None:
            into.append(m)


def _of(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def _check_position(bench, pos, raw) -> None:
    """A GLOBAL_POSITION_INT and its GPS_RAW_INT against the truth at the fix time."""
    t_fix_s = raw.time_usec * 1e-6 - bench.epoch_unix_s
    truth = bench.truth_at(t_fix_s)
    lat, lon = pos.lat * 1e-7, pos.lon * 1e-7
    r = ecef_of_geodetic(lat, lon, pos.alt * 1e-3)
    assert np.linalg.norm(r - truth.r_ecef_m) < GPS_NOISE_BOUND_M
    assert (raw.lat, raw.lon, raw.alt_ellipsoid) == (pos.lat, pos.lon, pos.alt)
    north, east, down = ned_axes(lat, lon)
    v = np.asarray(truth.v_ecef_mps)
    assert pos.vz * 0.01 == pytest.approx(float(v @ down), abs=1.0)        # receiver: 0.09 m/s
    assert max(abs(pos.vx), abs(pos.vy)) == 32767                           # 7 km/s: saturated
    cog_deg = math.degrees(math.atan2(float(v @ east), float(v @ north))) % 360.0
    assert math.remainder(raw.cog * 0.01 - cog_deg, 360.0) == pytest.approx(0.0, abs=0.05)
    assert raw.fix_type == dialect.GPS_FIX_TYPE_3D_FIX and raw.vel == 65534


def test_stock_pymavlink_sees_position_attitude_modes_and_health(pymavlink_session):
    bench, gcs = pymavlink_session
    msgs: list = []
    _run(bench, gcs, 45, msgs)        # 4.5 s of sim time: telemetry at t = 0 .. 4 s
    hb = _of(msgs, "HEARTBEAT")
    assert hb and hb[-1].type == 45 and hb[-1].custom_mode == 1              # DETUMBLE
    assert _of(msgs, "CURRENT_MODE")[-1].custom_mode == 1

    positions, raws = _of(msgs, "GLOBAL_POSITION_INT"), _of(msgs, "GPS_RAW_INT")
    assert len(positions) >= 3 and len(positions) == len([r for r in raws if r.fix_type == 3])
    for pos, raw in zip(positions, [r for r in raws if r.fix_type == 3]):
        _check_position(bench, pos, raw)
    gps_ecef = [m for m in _of(msgs, "CUBESAT_ORBIT_STATE") if m.source == dialect.CUBESAT_SOURCE_GPS]
    assert gps_ecef and all(m.frame == dialect.CUBESAT_FRAME_ECEF_ITRF for m in gps_ecef)
    assert np.linalg.norm([gps_ecef[-1].vx, gps_ecef[-1].vy, gps_ecef[-1].vz]) == pytest.approx(7.2e3, rel=0.05)

    quats = {m.time_boot_ms: m for m in _of(msgs, "ATTITUDE_QUATERNION")}
    atts = _of(msgs, "ATTITUDE")
    assert len(atts) >= 3 and {a.time_boot_ms for a in atts} == set(quats)
    for a in atts:
        q = quats[a.time_boot_ms]
        ref = Quaternion([q.q1, q.q2, q.q3, q.q4]).euler
        assert all(abs(math.remainder(x - r, 2 * math.pi)) < 2e-6 for x, r in zip((a.roll, a.pitch, a.yaw), ref))
        assert (a.rollspeed, a.pitchspeed, a.yawspeed) == (q.rollspeed, q.pitchspeed, q.yawspeed)

    # SYS_STATUS: gyro 1, accel 2, mag 4, GPS 32, coarse Sun sensors 64 (OPTICAL_FLOW),
    # rate control 1024, attitude control 2048, wheels 32768 (MOTOR_OUTPUTS), AHRS 2^21,
    # thruster 2^30 (PROPULSION); in detumble the rate control is on, attitude control off
    sensors = 1 | 2 | 4 | 32 | 64 | 32768
    st = _of(msgs, "SYS_STATUS")[-1]
    assert st.onboard_control_sensors_present == sensors | 1024 | 2048 | (1 << 21) | (1 << 30)
    assert st.onboard_control_sensors_enabled == sensors | 1024 | (1 << 21) | (1 << 30)
    assert st.onboard_control_sensors_health & sensors == sensors
    # nothing not fitted reads as failed: no geofence (2^20), no airspeed sensor (16)
    assert st.onboard_control_sensors_health & ((1 << 20) | 16) == (1 << 20) | 16

    # the modes by name, on request (unsigned: a request only reads)
    gcs.mav.command_long_send(1, 1, dialect.MAV_CMD_REQUEST_MESSAGE, 0, dialect.MAVLINK_MSG_ID_AVAILABLE_MODES,
                              0, 0, 0, 0, 0, 0)
    modes = {}
    deadline = time.monotonic() + 10
    while len(modes) < 5 and time.monotonic() < deadline:
        m = gcs.recv_match(type="AVAILABLE_MODES", blocking=True, timeout=0.5)
        if m is not None:
            modes[m.custom_mode] = (m.mode_name, m.properties)
    assert modes == {0: ("SAFE", 0), 1: ("DETUMBLE", 0), 2: ("SUN_ACQ", 0), 3: ("NOMINAL", 0),
                     4: ("MANOEUVRE", dialect.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE)}

    # the GPS silent for longer than sensor_timeout_s: no position, GPS unhealthy
    bench.drop_prefix = "GPS_"
    msgs.clear()
    _run(bench, gcs, int(SENSOR_TIMEOUT_S * 10) + 20, msgs)
    st = _of(msgs, "SYS_STATUS")[-1]
    assert st.onboard_control_sensors_present & 32 and not st.onboard_control_sensors_health & 32
    assert st.onboard_control_sensors_health & (sensors & ~32) == sensors & ~32
    assert _of(msgs, "GPS_RAW_INT")[-1].fix_type == dialect.GPS_FIX_TYPE_NO_FIX
    last_pos = _of(msgs, "GLOBAL_POSITION_INT")[-1].time_boot_ms
    assert last_pos <= 1000 * (4.5 + SENSOR_TIMEOUT_S + 1.0)   # no position after the fix went stale

    # mavlink.tlog on the mission clock: each message at epoch + its sim time
    t_end_sim_s = bench.plant.plant.t_us * 1e-6
    bench.close()
    log = mavutil.mavlink_connection(str(bench.out / "mavlink.tlog"))
    log.mav = dialect.MAVLink(None)
    log.mav.robust_parsing = True
    log.first_byte = False
    stamps, checked = [], 0
    while (m := log.recv_match()) is not None:
        stamps.append(m._timestamp)
        if m.get_type() in ("ATTITUDE", "GLOBAL_POSITION_INT") and m.get_srcSystem() == 1:
            assert m._timestamp - bench.epoch_unix_s == pytest.approx(m.time_boot_ms * 1e-3, abs=1e-3)
            checked += 1
    assert checked >= 6 and stamps == sorted(stamps)
    assert stamps[0] >= bench.epoch_unix_s - 1e-3
    assert stamps[-1] - bench.epoch_unix_s <= t_end_sim_s + 1e-3   # never the wall clock's later time


def _mavproxy_or_skip() -> Path:
    path = Path(sys.executable).parent / "mavproxy.py"
    try:
        import MAVProxy  # noqa: F401
    except ImportError:
        pytest.skip("MAVProxy is not installed (pip install '.[ground]' installs MAVProxy 1.8.75)")
    if not path.exists():
        pytest.skip(f"MAVProxy is installed but its mavproxy.py is not beside {sys.executable}")
    return path


def test_stock_mavproxy_shows_mode_position_and_parameters(tmp_path):
    mavproxy = _mavproxy_or_skip()
    home = tmp_path / "home"
    (home / ".pymavlink").mkdir(parents=True)
    # the shipped mode map, where stock pymavlink looks for one (docs/interface.md)
    (home / ".pymavlink" / "custom_mode_map.json").write_text(CUSTOM_MODE_MAP_FILE.read_text())
    probe = tmp_path / "probe.json"
    port = _free_udp_port()
    # the run's passphrase where MAVProxy looks for one per link (mavproxy_signing's
    # ~/.mavproxy/signing.keys), never on a command line; the telemetry itself is unsigned
    (home / ".mavproxy").mkdir()
    write_private_file(home / ".mavproxy" / "signing.keys", f"udpin:127.0.0.1:{port} {PASSPHRASE}\n")
    (home / ".mavinit.scr").write_text("set allow_unsigned 1\n")
    env = {k: v for k, v in os.environ.items() if k not in ("MAVLINK_DIALECT", "MAVLINK20")}
    env.update(HOME=str(home), PYTHONPATH=str(ROOT), CUBESAT_PROBE_OUT=str(probe))
    stdout = tmp_path / "mavproxy_stdout.log"
    gcs = bench = None
    try:
        gcs = subprocess.Popen(
            [sys.executable, str(mavproxy), "--master", f"udpin:127.0.0.1:{port}", "--daemon",
             "--non-interactive", "--state-basedir", str(tmp_path / "mavproxy"),
             "--load-module", "tests.integration.mavproxy_probe"],
            cwd=tmp_path, env=env, stdin=subprocess.DEVNULL, stdout=stdout.open("w"), stderr=subprocess.STDOUT,
            start_new_session=True)
        gcs.stop_signal = signal.SIGINT
        (tmp_path / "bench").mkdir()
        bench = Bench(tmp_path / "bench", port, passphrase=PASSPHRASE)
        state, fixes = {}, 0
        deadline = time.monotonic() + 120
        # tick until MAVProxy holds the mode, every parameter and a position
        while time.monotonic() < deadline:
            for _ in range(10):
                bench.step()
            time.sleep(0.1)
            if probe.exists():
                state = json.loads(probe.read_text())
            # (GPS_RAW_INT and GLOBAL_POSITION_INT of one fix: the probe may run between the two)
            one_fix = state.get("position") and state.get("gps_raw") and \
                state["position"]["lat_degE7"] == state["gps_raw"]["lat_degE7"]
            if one_fix and len(state.get("params", [])) == len(fsw_params.PARAMS) \
                    and state.get("flightmode") == "DETUMBLE":
                break
        text = stdout.read_text()
        assert state, f"MAVProxy never ran the probe module:\n{text[-3000:]}"
        assert state["flightmode"] == "DETUMBLE", text[-3000:]
        assert state["mode_mapping"] == ["DETUMBLE", "MANOEUVRE", "NOMINAL", "SAFE", "SUN_ACQ"]
        assert "Mode DETUMBLE" in text and "Mode(1)" not in text
        assert "fence breach" not in text    # SYS_STATUS: no geofence is no breach
        assert set(state["params"]) == {p for p, _ in fsw_params.PARAMS}
        assert f"Received {len(fsw_params.PARAMS)} parameters" in text
        pos, raw = state["position"], state["gps_raw"]
        assert (raw["lat_degE7"], raw["lon_degE7"]) == (pos["lat_degE7"], pos["lon_degE7"])   # one fix
        r = ecef_of_geodetic(pos["lat_degE7"] * 1e-7, pos["lon_degE7"] * 1e-7, pos["alt_mm"] * 1e-3)
        fix_truth = bench.truth_at(raw["time_usec"] * 1e-6 - bench.epoch_unix_s)
        assert np.linalg.norm(r - fix_truth.r_ecef_m) < GPS_NOISE_BOUND_M

        # a mode by name from MAVProxy's own command line, signed with the run's key
        Path(str(probe) + ".cmd").write_text("mode SUN_ACQ\n")
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and state.get("flightmode") != "SUN_ACQ":
            bench.step()
            time.sleep(0.05)
            state = json.loads(probe.read_text())
        text = stdout.read_text()
        assert state["flightmode"] == "SUN_ACQ", text[-3000:]
        assert "Mode SUN_ACQ" in text
        assert bench.step().ack.signals["fsw_mode"] == MODE_ID["sun_point"]
    finally:
        if bench is not None:
            bench.close()
        _stop(gcs)
