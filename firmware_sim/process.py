"""The flight-software process: the bus loop around `FlightSoftware`, MAVLink, logs.

This is what runs on the flight computer (`python -m firmware_sim`): it opens the CAN
bus by configuration, answers the plant's lockstep (protocols.lockstep; in CAN FD
packs when the plant's ticks come packed), runs one `FlightSoftware.cycle()` per tick,
sends FSW_HEALTH once a second of sim time, and over MAVLink sends HEARTBEAT and
CURRENT_MODE (custom_mode = mode; at once on a mode change), SYS_STATUS (a bit per
device, health from the drivers' stale mask), ATTITUDE_QUATERNION and ATTITUDE,
GPS_RAW_INT and GLOBAL_POSITION_INT of the receiver's latest fix and every message of
the project dialect at 1 Hz of sim time, STATUSTEXT for every event, serves every float gain and
limit of FswConfig as a parameter (firmware_sim.params) and takes signed commands:
MAV_CMD_DO_SET_MODE and a burn (MAV_CMD_USER_1). Every value is checked against its
range, and a command against the state it would be applied in, before its one answer;
the signing key comes from a file only its user can read (never the command line), and
the MAVLink socket binds 127.0.0.1 unless told otherwise. Parameter sets and commands are
queued into the flight software and take effect at the start of its next cycle, so a
run depends on the cycles at which they arrived and on nothing else of the MAVLink
traffic. Between ticks it keeps serving the ground station (and a wall-clock heartbeat
while the plant is idle). It logs its state to `fsw.parquet` as it goes; on SIGTERM or
SIGINT it finishes its logs, prints its counters and exits 0. Its mavlink.tlog is
stamped on the mission clock (scenario epoch + sim time; ``--tlog-clock wall`` for the
wall clock). Once a second of sim time it writes the state a restart resumes from
(firmware_sim.nvm, `fsw_state.json`); started with `--restart N` after a watchdog reset it reads that state back first.
"""

from __future__ import annotations

import argparse
import json
import dataclasses
import gc
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np

from firmware_sim import manoeuvre as mnv
from firmware_sim import nvm
from firmware_sim import params as fsw_params
from firmware_sim.config import MODES, BurnConfig, FswConfig
from firmware_sim.core import STALE_BIT, FlightSoftware
from firmware_sim.log import RowLog
from firmware_sim.orbit.models import specific_energy
from protocols.can_codec import CanCodec
from protocols.lockstep import LockstepClient
from protocols.transport import FramePipe, echoes_own_frames, open_bus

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
PERSIST_PERIOD_US = 1_000_000     # the non-volatile state written once a second of sim time


class FswRunner:
    """Glue between the lockstep client, the flight software, MAVLink and the log.

    ``health_pipe`` (a FramePipe) gets one FSW_HEALTH frame per second of sim time;
    ``missed_ticks`` (a callable) feeds its missed-tick counter."""

    def __init__(self, fsw: FlightSoftware, log: RowLog | None = None, log_every: int = 1, mavlink=None,
                 health_pipe=None, missed_ticks=lambda: 0, state_path: Path | None = None):
        self.fsw = fsw
        # non-volatile memory (firmware_sim.nvm): the state a restart resumes from,
        # written every PERSIST_PERIOD_US of sim time
        self.state_path = state_path
        self._next_persist_us = 0
        self.codec = fsw.codec
        self.log = log
        self.log_every = max(1, int(log_every))
        self.mav = mavlink
        self.health_pipe = health_pipe
        self.missed_ticks = missed_ticks
        self._events_sent = 0
        self._next_tm_us = 0
        self._next_health_us = 0
        self._unfinished_t_us: int | None = None   # a cycle answered, not yet logged
        self._health_frame = None                  # FSW_HEALTH of that cycle, not yet sent
        self.last_cycle_wall = -math.inf
        self._mode_announced: int | None = None    # the mode the ground station last heard

    def on_tick(self, tick) -> list:
        """LockstepClient callback: one cycle, its command frames.  The cycle's log row
        and MAVLink traffic (`finish_cycle`) wait until the answer is on the bus, so the
        plant steps meanwhile instead of waiting for them; they run at the latest at
        the start of the next cycle, from the state this cycle left (nothing changes
        it in between: ground commands are only queued).  So does the cycle's
        FSW_HEALTH frame (its values taken now): sent before the answer it would cost
        the tick a bus write and a relay hop of its own."""
        self.finish_cycle()
        cmds = self.fsw.cycle(tick.t_us, tick.tick_mod, tick.frames)
        self._unfinished_t_us = tick.t_us
        if self.health_pipe is not None and tick.t_us >= self._next_health_us:
            self._next_health_us = tick.t_us - tick.t_us % TELEMETRY_PERIOD_US + TELEMETRY_PERIOD_US
            self._health_frame = self.codec.encode(*self.fsw.health(self.missed_ticks()))
        return [self.codec.encode(name, raw) for name, raw in cmds]

    def finish_cycle(self) -> None:
        """Send the last cycle's FSW_HEALTH (when due), log the cycle and serve MAVLink
        for it, if not done yet."""
        if self._health_frame is not None:
            frame, self._health_frame = self._health_frame, None
            self.health_pipe.send([frame])
        if self._unfinished_t_us is not None:
            t_us, self._unfinished_t_us = self._unfinished_t_us, None
            self.after_cycle(t_us)

    def after_cycle(self, t_us: int) -> None:
        """Log the cycle just run (one in log_every) and serve MAVLink for it."""
        fsw = self.fsw
        tick = t_us // fsw.tick_us
        if self.log is not None and tick % self.log_every == 0:
            self.log.append(dict(fsw.telemetry, tick=int(tick)))
        if self.state_path is not None and t_us >= self._next_persist_us:
            self._next_persist_us = t_us - t_us % PERSIST_PERIOD_US + PERSIST_PERIOD_US
            nvm.write(self.state_path, nvm.snapshot(fsw))
        if self.mav is not None:
            self.last_cycle_wall = time.monotonic()
            self._mavlink(t_us)

    def status(self) -> tuple[int, int]:
        return self.fsw.mode, int(self.fsw.degraded)

    def poll_idle(self) -> None:
        """Between ticks: serve the ground station (parameters, commands) and keep a
        wall-clock heartbeat while the plant is not ticking."""
        if self.mav is None:
            return
        if time.monotonic() - self.last_cycle_wall >= IDLE_HEARTBEAT_S:
            self.last_cycle_wall = time.monotonic()
            self._mav_heartbeat()
        self.mav.poll()

    def _mav_heartbeat(self) -> None:
        mav, fsw = self.mav, self.fsw
        mav.custom_mode = fsw.mode
        from protocols.mavlink_link import mavlink as D
        mav.system_status = D.MAV_STATE_CRITICAL if MODES[fsw.mode] == "safe" else D.MAV_STATE_ACTIVE
        mav.send_heartbeat()

    def _mavlink(self, t_us: int) -> None:
        fsw, mav = self.fsw, self.mav
        mav.custom_mode = fsw.mode
        mav.poll()
        while self._events_sent < len(fsw.events):
            _, text = fsw.events[self._events_sent]
            mav.send_statustext(text[:50])
            self._events_sent += 1
        due = t_us >= self._next_tm_us
        if due or fsw.mode != self._mode_announced:
            # a mode change is announced at once (the standard modes protocol asks it
            # of CURRENT_MODE); the rest waits for the 1 Hz telemetry in sim time
            self._mode_announced = fsw.mode
            self._mav_heartbeat()
            mav.send_current_mode()
        if due:
            self._next_tm_us = t_us - t_us % TELEMETRY_PERIOD_US + TELEMETRY_PERIOD_US
            self.send_telemetry(t_us)

    def sensor_bits(self) -> tuple[int, int, int]:
        """SYS_STATUS (present, enabled, health) bits of the devices and the onboard
        control, from the configuration and the last cycle's telemetry row."""
        fsw = self.fsw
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

    def _send_gps(self, t_us: int) -> None:
        """GPS_RAW_INT, GLOBAL_POSITION_INT and the exact CUBESAT_ORBIT_STATE (ECEF, source
        GPS) of the receiver's latest valid fix; GPS_RAW_INT without a fix when it is stale."""
        from protocols.mavlink_link import mavlink as D
        fsw, mav = self.fsw, self.mav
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

    def send_telemetry(self, t_us: int) -> None:
        """SYS_STATUS, ATTITUDE_QUATERNION and ATTITUDE, GPS_RAW_INT and GLOBAL_POSITION_INT,
        every dialect message, from the cycle's state."""
        from protocols.mavlink_link import mavlink as D
        fsw, mav = self.fsw, self.mav
        m = mav.mav
        c = fsw.cfg
        present, enabled, health = self.sensor_bits()
        malformed = _malformed(self.codec)
        mav.send_sys_status(sensors_present=present, sensors_enabled=enabled, sensors_health=health,
                            errors_comm=min(malformed, 65535))
        self._send_gps(t_us)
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

    def heartbeat(self, pipe, uptime_s: float, dropped: int) -> None:
        """FSW_HEARTBEAT: the plant waits for the first one before tick 0."""
        malformed = _malformed(self.codec)
        pipe.send([self.codec.encode("FSW_HEARTBEAT", {"uptime_s": int(uptime_s), "frames_dropped": min(dropped, 65535),
                                                       "malformed": min(int(malformed), 65535)})])

    def close(self) -> None:
        self.finish_cycle()
        if self.log is not None:
            self.log.close()
        if self.mav is not None:
            self.mav.close()


def last_gps_fix(fsw: FlightSoftware, t_s: float):
    """The receiver's latest valid fix (a core Sample: ECEF r, v, GPS seconds), None when
    there is none within sensor_timeout_s.  Not ``fresh("gps")``: the orbit EKF marks the
    fix it has taken as used (valid False) in the same cycle, so after a cycle ``fresh``
    seldom has one; a stored sample whose time is the driver's last valid one is a fix."""
    s = fsw.samples.get("gps")
    if s is None or fsw.last_valid_t.get("gps") != s.t_s or t_s - s.t_s > fsw.cfg.sensor_timeout_s:
        return None
    return s


def _malformed(codec: CanCodec) -> int:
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


def warm_up(cfg: FswConfig, codec: CanCodec) -> None:
    """Exercise every algorithm once on a scratch instance, so that compiled kernels are
    loaded (or compiled, on a fresh machine) before the first real tick: tick 0 must
    not be late."""
    FlightSoftware(cfg, codec).warm_up()


def _signing_key(ap: argparse.ArgumentParser, args) -> bytes | None:
    """The run's signing key from a private file; a clear usage error (exit 2) otherwise."""
    from protocols.mavlink_link import SigningKeyError, load_signing_key
    if args.signing_key is not None:
        ap.error("--signing-key: a key on the command line is visible to every user (ps); write it to a "
                 "file with mode 0600 and pass --signing-key-file PATH")
    if args.signing_key_file and args.signing_passphrase_file:
        ap.error("give one of --signing-key-file or --signing-passphrase-file, not both")
    try:
        if args.signing_key_file:
            return load_signing_key(args.signing_key_file)
        if args.signing_passphrase_file:
            return load_signing_key(args.signing_passphrase_file, passphrase=True)
    except SigningKeyError as e:
        ap.error(str(e))
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m firmware_sim", description=__doc__.splitlines()[0])
    ap.add_argument("--can", required=True, help="python-can transport, e.g. socketcan:vcan0, remote:127.0.0.1:PORT")
    ap.add_argument("--config", help="flight-software configuration JSON (FswConfig)")
    ap.add_argument("--mavlink", default=None, help="MAVLink URL, e.g. udpout:127.0.0.1:14550 (off if absent)")
    ap.add_argument("--mavlink-bind", default="127.0.0.1", metavar="ADDR",
                    help="local address of the outgoing MAVLink socket (default 127.0.0.1: nothing off the machine)")
    ap.add_argument("--system-id", type=int, default=1, help="MAVLink system id, 1..255 (default 1)")
    ap.add_argument("--signing-key-file", default=None, metavar="PATH",
                    help="MAVLink 2 signing key: a file of 64 hex digits, mode 0600")
    ap.add_argument("--signing-passphrase-file", default=None, metavar="PATH",
                    help="MAVLink 2 signing passphrase (key = SHA-256, as MAVProxy's signing setup): a file, mode 0600")
    # a key on the command line is readable by every user of the machine (ps, /proc)
    ap.add_argument("--signing-key", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help="directory for fsw.parquet and mavlink.tlog")
    ap.add_argument("--tlog-clock", choices=("sim", "wall"), default="sim",
                    help="mavlink.tlog stamps: sim = scenario epoch + sim time (default), wall = the wall clock")
    ap.add_argument("--log-every", type=int, default=1, help="log one cycle in N")
    ap.add_argument("--restart", type=int, default=0, metavar="N",
                    help="the Nth start after a watchdog reset: resume from OUT/fsw_state.json and log to "
                         "fsw.restart-N.parquet and mavlink.restart-N.tlog (0: a first start)")
    args = ap.parse_args(argv)
    if args.restart and not args.out:
        ap.error("--restart needs --out (the directory holding fsw_state.json)")
    key = _signing_key(ap, args)
    if not 1 <= args.system_id <= 255:
        ap.error(f"--system-id {args.system_id}: expected an integer in 1..255")
    cfg = FswConfig.load(args.config) if args.config else FswConfig()
    codec = CanCodec()
    fsw = FlightSoftware(cfg, codec)
    out = Path(args.out) if args.out else None
    life = f".restart-{args.restart}" if args.restart else ""
    if args.restart and (out / nvm.STATE_FILE).exists():
        try:
            nvm.restore(fsw, nvm.load(out / nvm.STATE_FILE))
        except (ValueError, KeyError, TypeError) as err:   # a bad file: from scratch, said so
            fsw.ledger.event(0.0, f"NVM state not restored: {err}"[:200])
    mav = None
    if args.mavlink:
        try:
            mav = attach_mavlink(fsw, args.mavlink, out / f"mavlink{life}.tlog" if out else None, key,
                                 system_id=args.system_id, bind_address=args.mavlink_bind,
                                 tlog_clock=args.tlog_clock)
        except ValueError as e:   # a bad URL or bind address: say so, no traceback
            ap.error(f"--mavlink {args.mavlink}: {e}")
        print(f"flight software: {mav.describe()}", file=sys.stderr, flush=True)
    log = RowLog(out / f"fsw{life}.parquet") if out else None
    bus = open_bus(args.can)
    # answers go out CAN FD packed when the plant's ticks come packed (the bench does
    # that for the bundled flight software on python-can-remote): one relayed frame
    # per answer instead of one per command
    pipe = FramePipe(bus, ignore_ids=codec.ids_sent_by("FSW"), fd_pack_like_peer=True)
    runner = FswRunner(fsw, log, args.log_every, mav, health_pipe=pipe,
                       state_path=out / nvm.STATE_FILE if out else None)
    client = LockstepClient(pipe, codec, runner.on_tick, runner.status, transport_echoes=echoes_own_frames(args.can))
    runner.missed_ticks = lambda: client.stats["missed_ticks"]
    stop = {"now": False}

    def _stop(signum, frame):
        stop["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    warm_up(cfg, codec)
    # everything built so far (the flight software, its compiled kernels and imports)
    # lives for the whole run: keep it out of the collector's full scans, which
    # otherwise walk all of it every few thousand allocations, inside some tick
    gc.collect()
    gc.freeze()
    t0 = time.monotonic()
    next_hb = t0
    try:
        while not stop["now"]:
            now = time.monotonic()
            if now >= next_hb:
                runner.heartbeat(pipe, now - t0, client.stats["sample_frames_lost"] + client.stats["missed_ticks"])
                next_hb = now + 1.0
            # short waits while a ground station is attached, so it is served between ticks
            answered = client.poll(timeout_s=0.2 if mav is None else 0.05)
            runner.finish_cycle()   # the answer is out: log and serve MAVLink while the plant steps
            if not answered:        # finish_cycle has just served the ground station
                runner.poll_idle()
    finally:
        runner.close()
        bus.shutdown()
    mav_stats = dict(mav.stats) if mav is not None else {}
    stats = flight_stats(fsw, client.stats, mav_stats)
    if out is not None:
        # the bench puts these in the run's summary (its own end of the bus cannot see them)
        tmp = out / "fsw_stats.json.part"
        tmp.write_text(json.dumps(stats, indent=1, sort_keys=True))
        tmp.replace(out / "fsw_stats.json")
    print(f"flight software stopped: {fsw.counters['cycles']} cycles, counters {fsw.counters}, "
          f"malformed frames {dict(codec.stats)}, lockstep {dict(client.stats)}, mavlink {mav_stats}",
          file=sys.stderr)
    return 0


def flight_stats(fsw: FlightSoftware, lockstep_stats, mavlink_stats) -> dict:
    """What the flight software counted of its input: cycle counters, frames refused by
    the codec and by the drivers' checks (by message and reason), estimator faults,
    its end of the lockstep contract and the ground link's refusals. Written as
    fsw_stats.json at exit; the bench reads it into summary.json under `fsw`."""
    return {"counters": {k: int(v) for k, v in fsw.counters.items()},
            "codec": {str(k): int(v) for k, v in fsw.codec.stats.items()},
            "rejected": {str(k): int(v) for k, v in fsw.rejected.items()},
            "faults": {str(k): int(v) for k, v in fsw.faults.items()},
            "lockstep": {str(k): int(v) for k, v in dict(lockstep_stats).items()},
            "mavlink": {str(k): int(v) for k, v in dict(mavlink_stats).items()}}

