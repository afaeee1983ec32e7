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
The MAVLink endpoint, the telemetry it sends and the radio switch (the ground link
lost: SIGUSR1 down, SIGUSR2 up) are firmware_sim.ground's.
"""

from __future__ import annotations

import argparse
import json
import gc
import math
import signal
import sys
import time
from pathlib import Path

from firmware_sim import nvm
from firmware_sim.config import FswConfig
from firmware_sim.core import FlightSoftware
from firmware_sim.ground import (IDLE_HEARTBEAT_S, MAV_CMD_BURN, MAV_CMD_DO_SET_MODE, TELEMETRY_PERIOD_US,
                                 Radio, attach_mavlink, epoch_unix_s, last_gps_fix, malformed_frames, mission_clock,
                                 send_heartbeat, send_telemetry, sensor_bits)
from firmware_sim.log import RowLog
from protocols.can_codec import CanCodec

# the ground link's names, from before it had a module of its own (firmware_sim.ground)
__all__ = ["FswRunner", "main", "flight_stats", "warm_up", "attach_mavlink", "MAV_CMD_BURN", "MAV_CMD_DO_SET_MODE",
           "epoch_unix_s", "last_gps_fix", "mission_clock", "PERSIST_PERIOD_US"]
from protocols.lockstep import LockstepClient
from protocols.transport import FramePipe, echoes_own_frames, open_bus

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
        self.radio = Radio()                       # the ground link (lost: firmware_sim.ground.Radio)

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
        if not self.radio.up:
            self.radio.drain(self.mav)
            return
        if time.monotonic() - self.last_cycle_wall >= IDLE_HEARTBEAT_S:
            self.last_cycle_wall = time.monotonic()
            send_heartbeat(self.fsw, self.mav)
        self.mav.poll()

    def sensor_bits(self) -> tuple[int, int, int]:
        return sensor_bits(self.fsw)

    def send_telemetry(self, t_us: int) -> None:
        send_telemetry(self.fsw, self.mav, t_us)

    def _mavlink(self, t_us: int) -> None:
        fsw, mav = self.fsw, self.mav
        if not self.radio.up:   # out of contact: the events and telemetry of this cycle are lost
            self.radio.drain(mav)
            self._events_sent = len(fsw.events)
            return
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
            send_heartbeat(fsw, mav)
            mav.send_current_mode()
        if due:
            self._next_tm_us = t_us - t_us % TELEMETRY_PERIOD_US + TELEMETRY_PERIOD_US
            self.send_telemetry(t_us)

    def heartbeat(self, pipe, uptime_s: float, dropped: int) -> None:
        """FSW_HEARTBEAT: the plant waits for the first one before tick 0."""
        malformed = malformed_frames(self.codec)
        pipe.send([self.codec.encode("FSW_HEARTBEAT", {"uptime_s": int(uptime_s), "frames_dropped": min(dropped, 65535),
                                                       "malformed": min(int(malformed), 65535)})])

    def close(self) -> None:
        self.finish_cycle()
        if self.log is not None:
            self.log.close()
        if self.mav is not None:
            self.mav.close()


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
    runner.radio.install()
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
    if runner.radio.outages:
        mav_stats.update(radio_outages=runner.radio.outages, radio_dropped=runner.radio.dropped)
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

