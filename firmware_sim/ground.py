"""The flight software's ground link: the MAVLink endpoint, its telemetry and its radio.

Owns what the flight computer says and hears on MAVLink: `attach_mavlink` builds the
endpoint that serves every float gain and limit of FswConfig as a parameter
(firmware_sim.params) and takes the signed mode and burn commands, each checked in
full before its one answer and queued into the flight software for its next cycle;
`send_heartbeat`, `send_telemetry` and `send_gps` turn a cycle's state into HEARTBEAT,
SYS_STATUS (a bit per device, health from the drivers' stale mask), ATTITUDE_QUATERNION
and ATTITUDE, GPS_RAW_INT and GLOBAL_POSITION_INT and the project dialect; `Radio` is
the link's on/off switch (the ground link lost: nothing sent, everything received
dropped unread), worked by SIGUSR1 / SIGUSR2 from the bench's fault layer. The bus
loop around all this is firmware_sim.process.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import time
from pathlib import Path

import numpy as np

from firmware_sim import manoeuvre as mnv
from firmware_sim import params as fsw_params
from firmware_sim.config import MODES, BurnConfig, FswConfig
from firmware_sim.core import STALE_BIT, FlightSoftware
from firmware_sim.orbit.models import specific_energy
from protocols.can_codec import CanCodec

MAV_CMD_DO_SET_MODE = 176
# A burn: param1 duration [s], param2 thrust [N], param3 direction (0 along, 1 anti,
# 2 normal, 3 antinormal), param4 kind (0 along_track, 1 raan, 2 spinup),
# param5 start delay [s] after the last cycle (0: one slew lead, FswConfig.burn_lead_s)
MAV_CMD_BURN = 31010   # MAV_CMD_USER_1
TELEMETRY_PERIOD_US = 1_000_000   # 1 Hz in sim time
IDLE_HEARTBEAT_S = 1.0            # wall-clock heartbeat while no tick arrives
UNIX_EPOCH_JD = 2440587.5         # 1970-01-01T00:00 UTC as a Julian date
# SYS_STATUS onboard_control_sensors_* bits (common.xml MAV_SYS_STATUS_SENSOR) of each
# device the flight software reads, its health its driver's stale bit (FSW_HEALTH).
# common.xml has no bit for a Sun sensor: the closest are the optical ones, the fine
# Sun sensor (a direction from an image of the Sun) as VISION_POSITION and the coarse
# Sun sensors (photocurrents) as OPTICAL_FLOW; the reaction wheels are MOTOR_OUTPUTS,
# their health that of their tachometers, the only wheel telemetry the flight software reads.
_SENSOR_BITS = {"gyro": 1, "accel": 2, "mag": 4, "gps": 32, "fss": 128, "css": 64, "tach": 32768}
SENSOR_BIT_PROPULSION = 1 << 30            # the thruster (no health telemetry: healthy when fitted)
SENSOR_BIT_AHRS = 1 << 21                  # the attitude filter: healthy while it has an estimate
SENSOR_BIT_RATE_CONTROL = 1024             # ANGULAR_RATE_CONTROL: detumble
SENSOR_BIT_ATTITUDE_CONTROL = 2048         # ATTITUDE_STABILIZATION: Sun, nominal and burn pointing
_ATTITUDE_CONTROL_MODES = ("sun_point", "nominal", "manoeuvre")
SENSOR_BITS_DEFINED = (1 << 31) - 1        # every MAV_SYS_STATUS_SENSOR bit but EXTENSION_USED

def send_heartbeat(fsw: FlightSoftware, mav) -> None:
    """HEARTBEAT with the mode as custom_mode; CRITICAL in safe mode."""
    mav.custom_mode = fsw.mode
    from protocols.mavlink_link import mavlink as D
    mav.system_status = D.MAV_STATE_CRITICAL if MODES[fsw.mode] == "safe" else D.MAV_STATE_ACTIVE
    mav.send_heartbeat()


def sensor_bits(fsw: FlightSoftware) -> tuple[int, int, int]:
    """SYS_STATUS (present, enabled, health) bits of the devices and the onboard
    control, from the configuration and the last cycle's telemetry row."""
    c, tm = fsw.cfg, fsw.telemetry
    stale = int(tm.get("stale_sensor_mask", 0))
    present = health = 0
    for k, bit in _SENSOR_BITS.items():
        if k in c.sensors_fitted and (k != "tach" or len(c.wheel_axes_body) > 0):
            present |= bit
            if not stale >> STALE_BIT[k] & 1:
                health |= bit
    enabled = present
    if c.thrust_max_N > 0:
        present |= SENSOR_BIT_PROPULSION
        enabled |= SENSOR_BIT_PROPULSION
        health |= SENSOR_BIT_PROPULSION
    if c.adcs != "external":
        present |= SENSOR_BIT_AHRS | SENSOR_BIT_RATE_CONTROL | SENSOR_BIT_ATTITUDE_CONTROL
        enabled |= SENSOR_BIT_AHRS
        if math.isfinite(tm.get("q_est_w", math.nan)):
            health |= SENSOR_BIT_AHRS
        mode = tm.get("mode_name", MODES[fsw.mode])
        on = (SENSOR_BIT_RATE_CONTROL if mode == "detumble" else 0) | \
            (SENSOR_BIT_ATTITUDE_CONTROL if mode in _ATTITUDE_CONTROL_MODES else 0)
        enabled |= on
        if not tm.get("degraded", False):
            health |= on
    # what is not fitted reports no error (health 1, as ArduPilot does): stock tools
    # flag a clear bit whether or not its device is present (MAVProxy's fence and
    # warning modules: "fence breach" on a spacecraft without a geofence)
    health |= SENSOR_BITS_DEFINED & ~present
    return present, enabled, health

def send_gps(fsw: FlightSoftware, mav, t_us: int) -> None:
    """GPS_RAW_INT, GLOBAL_POSITION_INT and the exact CUBESAT_ORBIT_STATE (ECEF, source
    GPS) of the receiver's latest valid fix; GPS_RAW_INT without a fix when it is stale."""
    from protocols.mavlink_link import mavlink as D
    c = fsw.cfg
    if "gps" not in c.sensors_fitted:
        return
    epoch = epoch_unix_s(fsw)
    fix = last_gps_fix(fsw, t_us * 1e-6)
    boot_ms = (t_us // 1000) & 0xFFFFFFFF
    if fix is None:
        mav.send_gps(None, None, time_usec=int(round(((epoch or 0.0) + t_us * 1e-6) * 1e6)), time_boot_ms=boot_ms)
        return
    rv = fix.value
    # GPS_RAW_INT.time_usec: Unix time of the fix on the mission clock (since boot
    # while the epoch is unknown; the message tells the two apart by magnitude)
    t_fix_us = int(round(((epoch or 0.0) + fix.t_s) * 1e6))
    mav.send_gps(rv[0:3], rv[3:6], time_usec=t_fix_us, time_boot_ms=boot_ms,
                 sigma_r_m=c.gps_sigma_r_m, sigma_v_mps=c.gps_sigma_v_mps)
    mav.send(mav.mav.cubesat_orbit_state_encode(int(round(fix.t_s * 1e6)), *map(float, rv[0:6]),
                                                D.CUBESAT_FRAME_ECEF_ITRF, D.CUBESAT_SOURCE_GPS))

def send_telemetry(fsw: FlightSoftware, mav, t_us: int) -> None:
    """SYS_STATUS, ATTITUDE_QUATERNION and ATTITUDE, GPS_RAW_INT and GLOBAL_POSITION_INT,
    every dialect message, from the cycle's state."""
    from protocols.mavlink_link import mavlink as D
    m = mav.mav
    c = fsw.cfg
    present, enabled, health = sensor_bits(fsw)
    malformed = malformed_frames(fsw.codec)
    mav.send_sys_status(sensors_present=present, sensors_enabled=enabled, sensors_health=health,
                        errors_comm=min(malformed, 65535))
    send_gps(fsw, mav, t_us)
    if fsw.att is not None:
        mav.send_attitude(fsw.att.q_ib, fsw.w_body_radps, time_boot_ms=(t_us // 1000) & 0xFFFFFFFF)
        sd = np.sqrt(np.maximum(np.diag(fsw.att.P)[:3], 0.0))
        mav.send(m.cubesat_attitude_est_encode(t_us, _f4(fsw.att.q_ib), _f3(3.0 * sd), _f3(fsw.att.bias_radps),
                                               math.nan, D.CUBESAT_SOURCE_ATTITUDE_FILTER))
    if fsw.q_quest is not None:
        mav.send(m.cubesat_attitude_est_encode(t_us, _f4(fsw.q_quest), _f3(3.0 * fsw.quest_sigma_rad),
                                               [0.0, 0.0, 0.0], float(fsw.quest_loss), D.CUBESAT_SOURCE_QUEST))
    if fsw.ekf is not None:
        x, P = fsw.ekf.x, fsw.ekf.P
        mav.send(m.cubesat_orbit_state_encode(t_us, *map(float, x), D.CUBESAT_FRAME_ECI_GCRF, D.CUBESAT_SOURCE_ORBIT_EKF))
        nis = fsw.last_gps_update.nis if fsw.last_gps_update is not None else math.nan
        d = np.diag(P)
        mav.send(m.cubesat_orbit_ekf_encode(t_us, *map(float, x), _f3(d[:3]), _f3(d[3:]), [math.nan] * 3,
                                            [math.nan] * 3, float(nis), D.CUBESAT_FRAME_ECI_GCRF))
        e = float(specific_energy(x[:3], x[3:], fsw.force))
        e_t = fsw.energy_spec.target_energy_m2ps2 if fsw.energy_spec is not None else math.nan
        mav.send(m.cubesat_energy_encode(t_us, e, e - e_t, (e - e_t) / abs(e_t), D.CUBESAT_SOURCE_ORBIT_EKF))
    n = min(fsw.n_wheels, 6)
    speed = [float(fsw.wheel_speed_radps[k]) if k < n else 0.0 for k in range(6)]
    torque = [float(fsw.wheel_torque_cmd[k]) if k < n else 0.0 for k in range(6)]
    mav.send(m.cubesat_wheels_encode(t_us, speed, [math.nan] * 6, torque, [1 if k < n else 0 for k in range(6)], n))
    run = fsw.burn if fsw.burn is not None else fsw.last_burn
    est = mnv.best_estimate(run) if run is not None else None
    thrust_est = est.thrust_N if est is not None else math.nan
    dv = thrust_est * run.ticks_fired * fsw.tick_us * 1e-6 / fsw.mass_kg() if est is not None else math.nan
    mav.send(m.cubesat_thrust_encode(t_us, float(fsw.thrust_cmd_N if fsw.thrust_on else 0.0), float(thrust_est),
                                     float(est.sigma_N) if est is not None else math.nan, float(dv),
                                     c.thruster_id, int(fsw.thrust_on)))


def last_gps_fix(fsw: FlightSoftware, t_s: float):
    """The receiver's latest valid fix (a core Sample: ECEF r, v, GPS seconds), None when
    there is none within sensor_timeout_s.  Not ``fresh("gps")``: the orbit EKF marks the
    fix it has taken as used (valid False) in the same cycle, so after a cycle ``fresh``
    seldom has one; a stored sample whose time is the driver's last valid one is a fix."""
    s = fsw.samples.get("gps")
    if s is None or fsw.last_valid_t.get("gps") != s.t_s or t_s - s.t_s > fsw.cfg.sensor_timeout_s:
        return None
    return s


def malformed_frames(codec: CanCodec) -> int:
    """Frames the codec dropped (unknown id, wrong length, out of range, ...)."""
    return int(sum(n for k, n in codec.stats.items() if k != "decoded"))


def _f3(v) -> list:
    return [float(v[i]) for i in range(3)]


def _f4(v) -> list:
    return [float(v[i]) for i in range(4)]


def epoch_unix_s(fsw: FlightSoftware) -> float | None:
    """The scenario epoch as Unix seconds, None until the bench's epoch frames (or the
    first GPS fix) have set it."""
    jd = fsw.jd_utc(0.0)
    return (jd - UNIX_EPOCH_JD) * 86400.0 if math.isfinite(jd) else None


def mission_clock(fsw: FlightSoftware):
    """Unix seconds of the flight software's last cycle on the mission clock (scenario
    epoch + sim time), None while the epoch is unknown."""
    def clock() -> float | None:
        epoch = epoch_unix_s(fsw)
        return None if epoch is None else epoch + float(fsw.telemetry.get("t_s", 0.0))
    return clock


def attach_mavlink(fsw: FlightSoftware, url: str, tlog_path: Path | None, key: bytes | None, *,
                   system_id: int = 1, bind_address: str = "127.0.0.1", tlog_clock: str = "sim"):
    """MAVLink endpoint serving every float gain and limit of FswConfig as a parameter
    (firmware_sim.params, each with its range) and the signed mode and burn commands,
    all checked in full before they are answered and queued into the flight software
    for its next cycle.  The tlog is stamped on the mission clock (``tlog_clock="sim"``:
    a log viewer plots a run over its sim time) or the wall clock (``"wall"``: to lay
    it beside a live capture of the same link)."""
    from protocols import mavlink_link as ml
    D = ml.mavlink
    if tlog_clock not in ("sim", "wall"):
        raise ValueError(f"tlog clock {tlog_clock!r}: expected \"sim\" or \"wall\"")
    tlog = None
    if tlog_path:
        tlog = ml.TlogWriter(tlog_path, clock=mission_clock(fsw) if tlog_clock == "sim" else time.time)
    ranges = fsw_params.ranges(fsw.cfg)   # fixed at start: a series of sets cannot walk a bound away

    def pending_cfg() -> FswConfig:
        """The configuration the next cycle will run with (queued parameter sets applied)."""
        queued = {args[0]: args[1] for kind, *args in fsw.pending if kind == "param"}
        return dataclasses.replace(fsw.cfg, **queued) if queued else fsw.cfg

    def consistency(name, value):
        return fsw_params.consistency_refusal(name, value, pending_cfg())

    table = ml.ParamTable(check=consistency)
    # heartbeats are sent by the runner (1 Hz sim time, or wall time while idle)
    mav = ml.MavlinkEndpoint(url, system_id=system_id, secret_key=key, params=table, tlog=tlog,
                             heartbeat_period_s=0.0, bind_address=bind_address)

    def set_param(name, value):
        fsw.queue("param", fsw_params.FIELD_OF[name], float(value))

    for name, value in fsw_params.values(fsw.cfg):
        lo, hi = ranges[name]
        table.add(name, value, set_param, lo=lo, hi=hi)

    def pending_mode() -> str:
        modes = [args[0] for kind, *args in fsw.pending if kind == "set_mode"]
        return modes[-1] if modes else MODES[fsw.mode]

    def set_mode(cmd):
        why = _integer_refusal("mode", cmd.param2, len(MODES) - 1)
        if why is not None:
            return D.MAV_RESULT_DENIED, why
        mode = int(cmd.param2)
        if MODES[mode] == "manoeuvre":
            return D.MAV_RESULT_DENIED, "mode 4 (manoeuvre) is entered by a burn command"
        fsw.queue("set_mode", MODES[mode])
        return D.MAV_RESULT_ACCEPTED

    def burn(cmd):
        limits = fsw_params.burn_field_ranges(pending_cfg())
        for field, value in (("duration_s", cmd.param1), ("thrust_N", cmd.param2), ("delay_s", cmd.param5)):
            why = ml.range_refusal(f"burn {field}", value, *limits[field])
            if why is not None:
                return D.MAV_RESULT_DENIED, why
        for label, value, top in (("direction", cmd.param3, 3), ("kind", cmd.param4, 2)):
            why = _integer_refusal(f"burn {label}", value, top)
            if why is not None:
                return D.MAV_RESULT_DENIED, why
        # the state the next cycle applies the command in: refused now rather than
        # accepted now and rejected then (one answer, a true one)
        mode = pending_mode()
        if fsw.burn is not None or any(kind == "burn" for kind, *_ in fsw.pending):
            return D.MAV_RESULT_TEMPORARILY_REJECTED, "burn refused: a burn is already planned"
        if fsw.ekf is None:
            return D.MAV_RESULT_TEMPORARILY_REJECTED, "burn refused: no orbit estimate yet"
        if mode in ("safe", "detumble"):
            return D.MAV_RESULT_TEMPORARILY_REJECTED, f"burn refused: not pointing (mode {mode})"
        delay = float(cmd.param5)
        # from the last cycle's time: the same command at the same cycle plans the same burn
        start = fsw.t_s + (delay if delay > 0 else fsw.cfg.burn_lead_s)
        fsw.queue("burn", BurnConfig(duration_s=float(cmd.param1), thrust_N=float(cmd.param2), start_s=start,
                                     direction=mnv.DIRECTION_CODE[int(cmd.param3)],
                                     kind=mnv.KIND_CODE[int(cmd.param4)]))
        return D.MAV_RESULT_ACCEPTED

    mav.register_command(MAV_CMD_DO_SET_MODE, set_mode, changes_spacecraft=True)
    mav.register_command(MAV_CMD_BURN, burn, changes_spacecraft=True)
    # the modes by name (the dialect's CUBESAT_MODE, whose values are the indices of
    # MODES: tests/unit/test_mavlink_standard_messages.py); the manoeuvre mode is entered
    # by a burn command, not selected
    names = ml.mode_names()
    mav.available_modes = [ml.ModeInfo(k, names.get(k, MODES[k].upper()), D.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
                                        if MODES[k] == "manoeuvre" else 0) for k in range(len(MODES))]
    return mav


def _integer_refusal(label: str, value: float, top: int) -> str | None:
    """Why ``value`` is not one of the codes 0..top, or None."""
    if math.isfinite(value) and value == int(value) and 0 <= value <= top:
        return None
    return f"{label} = {value:.4g} refused: expected an integer 0..{top}"




class Radio:
    """The ground link's switch: `up` False while the link is lost. SIGUSR1 takes it
    down, SIGUSR2 brings it back (the bench's ground_link fault); while down nothing is
    sent and what arrives is read and dropped, as a receiver out of contact never
    hears it. `dropped` counts those datagrams, `outages` the times it went down."""

    DOWN, UP = signal.SIGUSR1, signal.SIGUSR2

    def __init__(self):
        self.up = True
        self.dropped = 0
        self.outages = 0

    def install(self) -> None:
        def down(signum, frame):
            if self.up:
                self.outages += 1
            self.up = False

        def up(signum, frame):
            self.up = True
        signal.signal(self.DOWN, down)
        signal.signal(self.UP, up)

    def drain(self, mav) -> None:
        """Read and drop what is waiting on the endpoint's socket."""
        port = getattr(mav.conn, "port", None)
        recv = getattr(port, "recv", None) or mav.conn.recv
        for _ in range(1000):
            try:
                data = recv(65535) if port is not None else recv()
            except (BlockingIOError, InterruptedError, OSError):
                return
            if not data:
                return
            self.dropped += 1
