"""The flight-software process: the bus loop around `FlightSoftware`, MAVLink, logs.

This is what runs on the flight computer (`python -m firmware_sim`): it opens the
CAN bus by configuration, answers the plant's lockstep (protocols.lockstep), runs
one `FlightSoftware.cycle()` per tick, sends telemetry and serves parameters and
signed commands over MAVLink, and logs its state to `fsw.parquet` as it goes. On
SIGTERM or SIGINT it finishes its logs and exits 0.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

from firmware_sim.config import MODES, FswConfig
from firmware_sim.core import FlightSoftware
from firmware_sim.log import RowLog
from protocols.can_codec import CanCodec
from protocols.lockstep import LockstepClient
from protocols.transport import FramePipe, open_bus

MAV_CMD_DO_SET_MODE = 176


class FswRunner:
    """Glue between the lockstep client, the flight software, MAVLink and the log."""

    def __init__(self, fsw: FlightSoftware, log: RowLog | None = None, log_every: int = 1, mavlink=None):
        self.fsw = fsw
        self.codec = fsw.codec
        self.log = log
        self.log_every = max(1, int(log_every))
        self.mav = mavlink
        self._events_sent = 0
        self._last_tm_s = -math.inf

    def on_tick(self, tick) -> list:
        """LockstepClient callback: one cycle, its command frames."""
        cmds = self.fsw.cycle(tick.t_us, tick.tick_mod, tick.frames)
        self.after_cycle(tick.t_us)
        return [self.codec.encode(name, raw) for name, raw in cmds]

    def after_cycle(self, t_us: int) -> None:
        fsw = self.fsw
        tick = t_us // fsw.tick_us
        if self.log is not None and tick % self.log_every == 0:
            self.log.append(dict(fsw.telemetry, tick=int(tick)))
        if self.mav is not None:
            self._mavlink(t_us * 1e-6)

    def status(self) -> tuple[int, int]:
        return self.fsw.mode, int(self.fsw.degraded)

    def _mavlink(self, t_s: float) -> None:
        fsw, mav = self.fsw, self.mav
        mav.custom_mode = fsw.mode
        mav.poll()
        while self._events_sent < len(fsw.events):
            _, text = fsw.events[self._events_sent]
            mav.send_statustext(text[:50])
            self._events_sent += 1
        if t_s - self._last_tm_s >= 1.0:  # 1 Hz telemetry in sim time
            self._last_tm_s = t_s
            if fsw.att is not None:
                mav.send_attitude(fsw.att.q_ib, [0.0, 0.0, 0.0])

    def heartbeat(self, pipe, uptime_s: float, dropped: int) -> None:
        """FSW_HEARTBEAT: the plant waits for the first one before tick 0."""
        malformed = sum(self.codec.stats.values())
        pipe.send([self.codec.encode("FSW_HEARTBEAT", {"uptime_s": int(uptime_s), "frames_dropped": min(dropped, 65535),
                                                       "malformed": min(int(malformed), 65535)})])

    def close(self) -> None:
        if self.log is not None:
            self.log.close()
        if self.mav is not None:
            self.mav.close()


def attach_mavlink(fsw: FlightSoftware, url: str, tlog_path: Path | None, key_hex: str | None):
    """MAVLink endpoint with the flight software's gains as parameters and signed mode commands."""
    from protocols import mavlink_link as ml
    tlog = ml.TlogWriter(tlog_path) if tlog_path else None
    key = bytes.fromhex(key_hex) if key_hex else None
    params = ml.ParamTable()
    mav = ml.MavlinkEndpoint(url, secret_key=key, params=params, tlog=tlog)
    c = fsw.cfg

    def set_gain(name, value):
        import dataclasses
        field = {"ATT_KP": "kp_Nm", "ATT_KD": "kd_Nms", "ENERGY_GAIN": "energy_gain"}[name]
        fsw.cfg = dataclasses.replace(fsw.cfg, **{field: float(value)})

    for name, value in (("ATT_KP", c.kp_Nm), ("ATT_KD", c.kd_Nms), ("ENERGY_GAIN", c.energy_gain)):
        params.add(name, float(value), set_gain)

    def set_mode(msg):
        mode = int(msg.param2)
        if not 0 <= mode < len(MODES):
            return ml.mavlink.MAV_RESULT_DENIED
        fsw._enter(MODES[mode], fsw.counters["cycles"] * fsw.tick_us * 1e-6, "ground command")
        return ml.mavlink.MAV_RESULT_ACCEPTED

    mav.register_command(MAV_CMD_DO_SET_MODE, set_mode, changes_spacecraft=True)
    return mav


def warm_up(cfg: FswConfig, codec: CanCodec) -> None:
    """Exercise every algorithm once on a scratch instance, so that compiled kernels are
    loaded (or compiled, on a fresh machine) before the first real tick: tick 0 must
    not be late."""
    FlightSoftware(cfg, codec).warm_up()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m firmware_sim", description=__doc__.splitlines()[0])
    ap.add_argument("--can", required=True, help="python-can transport, e.g. socketcan:vcan0, remote:127.0.0.1:PORT")
    ap.add_argument("--config", help="flight-software configuration JSON (FswConfig)")
    ap.add_argument("--mavlink", default=None, help="MAVLink URL, e.g. udpout:127.0.0.1:14550 (off if absent)")
    ap.add_argument("--signing-key", default=None, help="MAVLink 2 signing key, 64 hex digits")
    ap.add_argument("--out", default=None, help="directory for fsw.parquet and mavlink.tlog")
    ap.add_argument("--log-every", type=int, default=1, help="log one cycle in N")
    args = ap.parse_args(argv)
    cfg = FswConfig.load(args.config) if args.config else FswConfig()
    codec = CanCodec()
    fsw = FlightSoftware(cfg, codec)
    out = Path(args.out) if args.out else None
    log = RowLog(out / "fsw.parquet") if out else None
    mav = attach_mavlink(fsw, args.mavlink, out / "mavlink.tlog" if out else None, args.signing_key) \
        if args.mavlink else None
    runner = FswRunner(fsw, log, args.log_every, mav)
    bus = open_bus(args.can)
    pipe = FramePipe(bus, ignore_ids=codec.ids_sent_by("FSW"))
    client = LockstepClient(pipe, codec, runner.on_tick, runner.status)
    stop = {"now": False}

    def _stop(signum, frame):
        stop["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    warm_up(cfg, codec)
    t0 = time.monotonic()
    next_hb = t0
    try:
        while not stop["now"]:
            now = time.monotonic()
            if now >= next_hb:
                runner.heartbeat(pipe, now - t0, client.stats["sample_frames_lost"] + client.stats["missed_ticks"])
                next_hb = now + 1.0
            client.poll(timeout_s=0.2)
    finally:
        runner.close()
        bus.shutdown()
    print(f"flight software stopped: {fsw.counters['cycles']} cycles, lockstep {dict(client.stats)}",
          file=sys.stderr)
    return 0

