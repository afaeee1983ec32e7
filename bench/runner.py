"""One run of a scenario: the plant's tick loop, the link to the flight software, the records.

The bench process owns the plant (the clock): each tick it takes the truth, lets the
sensor emulators produce their frames, hands them to the flight software over one of
three links, applies the commands that come back and steps the plant.

- `hil`: the flight software is a separate process (`python -m firmware_sim`, or a
  foreign command given with `--fsw`) on a real python-can bus (SocketCAN vcan0,
  python-can-remote over loopback, or a real adapter), lockstepped by
  `protocols.lockstep`; MAVLink telemetry goes to udp 127.0.0.1:14550.
- `inprocess`: the same flight software in a thread of this process, on python-can's
  `virtual` bus: same frames, same lockstep.
- `direct`: the flight-software core is handed the decoded samples without encoding.

All three give bit-identical flight-software outputs for the same scenario and seed
(sensors emit integers, the wire carries them losslessly). Records are written as
the run goes (crash-safe Arrow streams finished as Parquet, candump log), so an
interrupted run still leaves readable files, and `summary.json` says how it ended
(`end_reason`: completed, reentry, propellant_exhausted, interrupted, fsw_crashed,
fsw_hung, plant_crashed, bus_failed, bench_crashed). Every process and server the
run starts is stopped (terminate, then kill) however the run ends.
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import os
import secrets
import shlex
import signal
import subprocess
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from bench import express as express_mod
from bench.build import build_plant, build_sensors, fsw_config, spacecraft_of, tick_us_of
from bench.progress import Progress
from bench.scenario import Scenario
from firmware_sim.config import MODES
from firmware_sim.core import FlightSoftware
from firmware_sim.log import RowLog, finish_stream
from firmware_sim.process import FswRunner, warm_up
from plant import forces as plant_forces
from plant.constants import GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M
from plant.environment.gravity import specific_energy_zonal, specific_energy_zonal_kernel
from protocols.can_codec import DBC_PATH, CanCodec
from protocols.lockstep import DirectLink, LockstepClient, LockstepServer
from protocols.transport import FramePipe, RemoteServer, best_transport, die_with_parent, open_bus

BITRATE = 1_000_000
END_OK = ("completed", "reentry", "propellant_exhausted")


class RunAborted(Exception):
    """The run ends early; `reason` is the summary's end_reason."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason, self.detail = reason, detail


class RunOptionsError(ValueError):
    """Run options that cannot work together; raised before anything starts."""


# ------------------------------------------------------------------------------ records

def truth_row(truth, plant) -> dict:
    row = {"t_s": truth.t_us * 1e-6, "tick": truth.tick}
    for name, axes in (("r_eci_m", "xyz"), ("v_eci_mps", "xyz"), ("q_ib", "wxyz"), ("w_body_radps", "xyz"),
                       ("b_body_nT", "xyz"), ("sun_body_unit", "xyz"), ("f_ng_body_mps2", "xyz")):
        v = getattr(truth, name)
        for i, a in enumerate(axes):
            row[f"{name}_{a}"] = float(v[i])
    row["sun_fraction"] = float(truth.sun_fraction)
    row["altitude_m"] = float(truth.altitude_m)
    row["mass_kg"] = float(truth.mass_kg)
    row["propellant_kg"] = plant.propellant_kg()
    row["lat_deg"] = math.degrees(plant.llh[0])
    row["lon_deg"] = math.degrees(plant.llh[1])
    for k, w in enumerate(truth.wheel_speed_radps):
        row[f"wheel_speed_radps_{k}"] = float(w)
    for k, w in enumerate(truth.wheel_torque_Nm):
        row[f"wheel_torque_Nm_{k}"] = float(w)
    for k, w in enumerate(truth.thrust_N):
        row[f"thrust_N_{k}"] = float(w)
    row["energy_m2ps2"] = float(specific_energy_zonal(truth.r_eci_m, truth.v_eci_mps))
    return row


class CanLog:
    """Every frame as candump writes it (`(time) can0 ID#DATA`), time = sim time."""

    def __init__(self, path: Path | None):
        self.f = path.open("w") if path else None
        self.frames = 0
        self.bits = 0

    def write(self, t_s: float, msg: can.Message) -> None:
        self.write_all(t_s, (msg,))

    def write_all(self, t_s: float, msgs) -> None:
        """Frames sharing one time stamp (a tick's burst), with one write to the file."""
        self.frames += len(msgs)
        for msg in msgs:
            n = len(msg.data)
            self.bits += 8 * n + 44 + (34 + 8 * n - 1) // 4  # worst-case stuffed classic frame
        if self.f is not None:
            stamp = f"({t_s:.6f}) can0 "
            self.f.write("".join([f"{stamp}{m.arbitration_id:03X}#{m.data.hex().upper()}\n" for m in msgs]))

    def close(self) -> None:
        if self.f is not None:
            self.f.close()
            self.f = None


class TickProfile:
    """Wall time per phase of the tick loop, summed; `means_us()` per tick for the summary."""

    PHASES = ("truth", "sensors", "link", "plant_step")  # link includes the truth log (written meanwhile)

    def __init__(self):
        self.total_s = dict.fromkeys(self.PHASES, 0.0)
        self.ticks = 0          # ticks through the Python path
        self.express_s = 0.0    # wall time in express ticks (bench.express)

    def means_us(self) -> dict:
        n = max(self.ticks, 1)
        return {f"{k}_us": v / n * 1e6 for k, v in self.total_s.items()}


def _jitter_figures(late_s: list[float]) -> dict:
    """Tick-deadline jitter: each SYNC's send time against the absolute schedule
    t0 + k dt / f, with t0 the schedule's earliest-aligned tick (so the figures are
    lateness >= 0, whichever clock read started the schedule)."""
    if not late_s:
        return {}
    ms = (np.asarray(late_s) - min(late_s)) * 1e3
    return {"tick_jitter_p50_ms": float(np.percentile(ms, 50)), "tick_jitter_p99_ms": float(np.percentile(ms, 99)),
            "tick_jitter_max_ms": float(ms.max())}


# ------------------------------------------------------------------------------ links

def epoch_config(plant) -> tuple[int, int]:
    """(MJD day, UTC time of day in µs) of the scenario epoch, for BENCH_CONFIG/EPOCH."""
    e = plant.epoch
    mjd = (e.jd1_utc - 2400000.5) + e.jd2_utc
    day = math.floor(mjd)
    return int(day), int(round((mjd - day) * 86400e6))


class DirectPlantLink:
    """`direct` mode: the flight-software core on decoded samples, no encoding
    (protocols.lockstep.DirectLink builds exactly the input the wire would)."""

    def __init__(self, runner: FswRunner, codec: CanCodec, plant, can_log: CanLog):
        self.runner, self.codec, self.can_log = runner, codec, can_log
        day, tod = epoch_config(plant)
        self.link = DirectLink(codec, self._on_tick, tick_us=plant.tick_us, epoch_mjd_day=day, epoch_tod_us=tod,
                               status=runner.status)
        self.fsw_mode = 0
        self.cycle_s = 0.0  # wall time in the flight software's cycle (and its log), summed

    def _on_tick(self, tick_input) -> list:
        t0 = time.perf_counter()
        try:
            cmds = self.runner.fsw.cycle(tick_input.t_us, tick_input.tick_mod, tick_input.frames)
            self.runner.after_cycle(tick_input.t_us)
        except Exception as err:  # noqa: BLE001 - the flight software's failure ends the run, named
            raise RunAborted("fsw_crashed", f"flight software raised {err!r}") from err
        self.cycle_s += time.perf_counter() - t0
        self._last = tick_input, cmds
        return cmds

    def exchange(self, tick: int, t_us: int, samples: list, bookkeeping=None) -> list:
        if bookkeeping is not None:
            bookkeeping()
        res = self.link.step(tick, t_us, samples)
        self.fsw_mode = res.ack.signals["fsw_mode"]
        if self.can_log.f is not None:  # the frames a bus would have carried, in wire order
            tick_input, cmds = self._last
            enc, t_s = self.codec.encode, t_us * 1e-6
            wire = [enc("SYNC", dict(tick_input.sync.signals))]
            wire += [enc(f.name, f.signals) for f in tick_input.frames]
            wire.append(enc("TICK_END", {"tick_mod": tick % 65536, "n_frames": min(len(tick_input.frames), 255),
                                         "t_lo_us": t_us % (1 << 32)}))
            wire += [enc(name, raw) for name, raw in cmds]
            wire.append(enc("TICK_ACK", dict(res.ack.signals)))
            for m in wire:
                self.can_log.write(t_s, m)
        return [(d.name, d.signals) for d in res.commands.values()]

    def check_peer(self) -> None:
        """The flight software runs inside `exchange`; its failures are raised there."""

    @property
    def stats(self) -> dict:
        return dict(self.link.stats)


class LoggingPipe:
    """A FramePipe that writes every frame it sends and receives to the candump log, and
    notes the wall-clock instant each tick's first SYNC leaves (real-time jitter)."""

    def __init__(self, pipe: FramePipe, can_log: CanLog, sync_id: int):
        self.pipe, self.can_log = pipe, can_log
        self.bus = pipe.bus
        self.sync_id = sync_id
        self.t_s = 0.0
        self.sync_sent_at: float | None = None  # monotonic time of this tick's first SYNC
        self.while_waiting = None                # callable run once this tick's burst is sent

    def send(self, frames) -> None:
        first = self.sync_sent_at is None and frames and frames[0].arbitration_id == self.sync_id
        if first:
            self.sync_sent_at = time.monotonic()
        self.pipe.send(frames)
        self.can_log.write_all(self.t_s, frames)
        if first and self.while_waiting is not None:
            # the flight software is computing its answer now: the plant's bookkeeping
            # (truth log) runs in that time instead of before the SYNC
            work, self.while_waiting = self.while_waiting, None
            work()

    def recv(self, timeout=0.0):
        msg = self.pipe.recv(timeout)
        if msg is not None:
            self.can_log.write(self.t_s, msg)
        return msg


def _sleep_precisely(wait_s: float, spin_s: float = 0.002) -> None:
    """Sleep, then spin the last `spin_s`: a plain sleep on a busy machine wakes up to
    several ms late, which would be the real-time jitter."""
    end = time.monotonic() + wait_s
    if wait_s > spin_s:
        time.sleep(wait_s - spin_s)
    while time.monotonic() < end:
        pass


class BusLink:
    """The plant's end of the lockstep on a python-can bus (inprocess or hil).

    `alive()` says whether the flight software (process or thread) still runs; a tick
    left unacknowledged makes `exchange` look at it at once, so a crash or a hang ends
    the run within seconds instead of after every retry of every later tick.
    """

    def __init__(self, bus: can.BusABC, codec: CanCodec, plant, can_log: CanLog, realtime: float | None,
                 timeout_s: float = 0.5, fd: bool = False, hang_s: float = 3.0):
        self.codec, self.can_log = codec, can_log
        day, tod = epoch_config(plant)
        self.pipe = LoggingPipe(FramePipe(bus, ignore_ids=codec.ids_sent_by("PLANT"), fd_pack=fd), can_log,
                                codec.ids["SYNC"])
        self.server = LockstepServer(self.pipe, codec, tick_us=plant.tick_us, epoch_mjd_day=day, epoch_tod_us=tod,
                                     timeout_s=timeout_s, max_retries=3, realtime_factor=realtime,
                                     sleep=self._pace)
        self.realtime = realtime
        self.hang_s = hang_s
        self.alive = lambda: True
        self.describe_death = lambda: "the flight software stopped"
        self.unacked_since: float | None = None
        self.fsw_mode = 0
        # real-time schedule as the lockstep keeps it: tick k due at t0 + (k - k0) dt / f, t0 = the first SYNC
        self._rt_t0: float | None = None
        self._rt_k0 = 0
        self.late_s: list[float] = []

    def _pace(self, wait_s: float) -> None:
        """Real-time pacing at the start of a tick only: the lockstep also waits out the
        rest of a tick once answered, but then the plant's work for the next tick would
        start at the deadline and make every SYNC late by it; waiting before the SYNC
        (the schedule t0 + k dt/f is the same) lets that work use the slack instead."""
        if self.pipe.sync_sent_at is None:
            _sleep_precisely(wait_s)

    def finish_pacing(self, n_ticks_run: int) -> None:
        """A real-time run lasts its sim time / factor: wait out the last tick."""
        if self.realtime and self._rt_t0 is not None:
            end = self._rt_t0 + (n_ticks_run - self._rt_k0) * self.server.tick_us * 1e-6 / self.realtime
            _sleep_precisely(end - time.monotonic())

    def exchange(self, tick: int, t_us: int, samples: list, bookkeeping=None) -> list:
        """One tick on the bus; `bookkeeping()` runs while the flight software computes."""
        frames = [self.codec.encode(name, raw) for name, raw in samples]
        self.pipe.t_s = t_us * 1e-6
        self.pipe.sync_sent_at = None
        self.pipe.while_waiting = bookkeeping
        started = time.monotonic()
        res = self.server.step(tick, t_us, frames)
        if self.realtime and self.pipe.sync_sent_at is not None:
            if self._rt_t0 is None:
                self._rt_t0, self._rt_k0 = self.pipe.sync_sent_at, tick
            due = self._rt_t0 + (tick - self._rt_k0) * self.server.tick_us * 1e-6 / self.realtime
            self.late_s.append(self.pipe.sync_sent_at - due)
        if self.pipe.while_waiting is not None:  # never sent (cannot happen on a working bus)
            self.pipe.while_waiting, work = None, self.pipe.while_waiting
            work()
        if res.acked:
            self.unacked_since = None
            self.fsw_mode = res.ack.signals["fsw_mode"]
        else:
            if self.unacked_since is None:
                self.unacked_since = started
            self.check_peer()
        return [(d.name, dict(d.signals)) for d in res.commands.values()]

    def check_peer(self) -> None:
        """Raise RunAborted when the flight software died or stopped answering."""
        if not self.alive():
            raise RunAborted("fsw_crashed", self.describe_death())
        if self.unacked_since is not None and time.monotonic() - self.unacked_since > self.hang_s:
            raise RunAborted("fsw_hung", f"no tick acknowledged for {self.hang_s:.0f} s")

    def wait_for_peer(self, timeout_s: float = 120.0) -> None:
        """Block until the flight software's first FSW_HEARTBEAT (it is ready for tick 0)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if not self.alive():
                raise RunAborted("fsw_crashed", f"during start-up: {self.describe_death()}")
            msg = self.pipe.recv(0.2)
            if msg is None:
                continue
            d = self.codec.decode(msg)
            if d is not None and d.name == "FSW_HEARTBEAT":
                return
        raise RunAborted("fsw_hung", f"no FSW_HEARTBEAT within {timeout_s:.0f} s of start-up")

    @property
    def stats(self) -> dict:
        return dict(self.server.stats)


# ------------------------------------------------------------------------------ options

@dataclass
class RunOptions:
    """How to run a scenario; None keeps the scenario's value.

    `server_impl`: the relay the bench starts when the transport is python-can-remote:
    "hub" (protocols.can_hub, the default: same protocol and clients as python-can-remote's
    server, a single-threaded relay measured 1.5-2x faster per tick, see docs/interface.md)
    or "can_remote" (`python -m can_remote`). `fd_pack`: send each tick's plant frames
    packed in CAN FD frames (docs/interface.md); None = on for the bundled flight software
    on python-can-remote, off for foreign flight code (which need not unpack them).
    """

    out_dir: Path
    mode: str | None = None
    transport: str | None = None
    realtime: float | None = None
    duration_s: float | None = None
    quiet: bool = False
    fsw_command: str | None = None
    report: bool = True
    server_impl: str = "hub"
    fd_pack: bool | None = None
    hang_s: float = 3.0
    startup_timeout_s: float = 120.0
    # direct mode: quiet ticks of an orbit-only mission in one compiled loop
    # (bench.express; bit-identical to the Python path)
    express: bool = True


def check_options(scn: Scenario, opts: RunOptions) -> None:
    """Refuse option combinations that cannot work, before any process or file exists."""
    mode = opts.mode or scn.run.mode
    if mode not in ("hil", "inprocess", "direct"):
        raise RunOptionsError(f"run.mode: {mode!r} is not one of hil, inprocess, direct")
    realtime = opts.realtime if opts.realtime is not None else scn.run.realtime_factor
    if realtime is not None and not realtime > 0:
        raise RunOptionsError(f"--realtime: the factor must be > 0, got {realtime}")
    if realtime is not None and mode == "direct":
        raise RunOptionsError("--realtime: real-time pacing is the lockstep's on a bus; use --mode hil or inprocess")
    if (opts.fsw_command or scn.fsw.command) and mode != "hil":
        raise RunOptionsError("--fsw: foreign flight software runs as a separate process: use --mode hil")
    if opts.duration_s is not None and not opts.duration_s > 0:
        raise RunOptionsError(f"--duration: must be > 0 s, got {opts.duration_s}")
    if opts.server_impl not in ("hub", "can_remote"):
        raise RunOptionsError(f"server_impl: {opts.server_impl!r} is not 'hub' or 'can_remote'")


def _apply_commands(plant, suite, codec: CanCodec, cmds: list) -> None:
    n = plant.n_wheels
    mode = plant.wheel_cmd.mode.copy()
    value = plant.wheel_cmd.value.copy()
    for name, raw in cmds:
        if name.startswith("WHEEL_TORQUE_CMD_") or name.startswith("WHEEL_SPEED_CMD_"):
            base = 3 * int(name[-1])
            speed = "SPEED" in name
            p = codec.to_physical(name, raw)
            mask = int(raw.get("enable_mask", 7))
            for k in range(3):
                i = base + k
                if i < n:
                    on = (mask >> k) & 1
                    mode[i] = 1 if speed else 0
                    value[i] = (p[f"speed_{i}"] if speed else p[f"torque_{i}"]) if on else 0.0
        elif name == "THRUST_CMD":
            p = codec.to_physical(name, raw)
            i = int(raw["thruster_id"])
            if i < len(plant.spec.thrusters):
                plant.command_thruster(i, bool(raw["on"]), p["thrust"])
        elif name == "MTQ_CMD":
            p = codec.to_physical(name, raw)
            d = np.array([p["dipole_x"], p["dipole_y"], p["dipole_z"]]) if raw.get("enable", 1) else np.zeros(3)
            plant.command_dipole(d)
            try:
                suite["mag"].set_dipole_Am2(d)
            except KeyError:
                pass
    plant.command_wheels(mode, value)


def _versions() -> dict:
    import importlib.metadata as md
    out = {"python": sys.version.split()[0]}
    for pkg in ("cubesat-bench", "mujoco", "numpy", "python-can", "python-can-remote", "cantools", "pymavlink",
                "pymsis", "pyerfa"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def _resolve_transport(scn: Scenario, opts: RunOptions, mode: str) -> tuple[str, str, bool]:
    """(spec, why, the bench starts a python-can-remote relay for it)."""
    spec = opts.transport or scn.run.transport
    if mode == "inprocess":
        return "virtual:cubesat-inprocess", "inprocess mode: python-can's virtual bus inside this process", False
    if spec in ("auto", None):
        spec, why = best_transport()
        return spec, why, spec.startswith("remote")
    # "remote" without an address: the bench serves it; "remote:HOST:PORT" is someone else's server
    return spec, "chosen by the scenario or --transport", spec.strip() in ("remote", "remote:")


# ------------------------------------------------------------------------------ process control

def _stop_process(p: subprocess.Popen, timeout_s: float = 5.0) -> None:
    if p.poll() is not None:
        return
    p.terminate()
    with contextlib.suppress(OSError):
        p.send_signal(signal.SIGCONT)  # a stopped (hung) process acts on SIGTERM only once resumed
    try:
        p.wait(timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait(timeout_s)


@contextlib.contextmanager
def _signals_as_interrupt(received: list, in_loop: list):
    """SIGINT and SIGTERM end the run as interrupted (so a terminated bench still stops
    its processes and finishes its files), and are noted in `received`: a Ctrl-C at a
    terminal also reaches the bus relay, whose end must not be taken for a bus failure.
    Before the tick loop a signal raises KeyboardInterrupt at once; inside it, the loop
    checks `received` at the next tick boundary, so a signal never lands between a frame
    and its log line (the candump log and the frame count stay equal)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_signal(signum, frame):
        received.append(signal.Signals(signum).name)
        if not in_loop:
            raise KeyboardInterrupt(received[-1])
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def _shielded():
    """No SIGINT / SIGTERM while the run cleans up: a second Ctrl-C must not leave a
    server running or a Parquet file half written."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _start_fsw(scn: Scenario, opts: RunOptions, tspec: str, out: Path, fsw_every: int) -> subprocess.Popen:
    key = secrets.token_hex(32)
    (out / "signing_key.hex").write_text(key + "\n")
    url = scn.fsw.mavlink_url
    if url.startswith("udp:"):
        url = "udpout:" + url[4:]  # the flight software sends to the ground station's port
    env = dict(os.environ, CUBESAT_BENCH_CAN=tspec, CUBESAT_BENCH_CONFIG=str(out / "fsw_config.json"),
               CUBESAT_BENCH_OUT=str(out), CUBESAT_BENCH_DBC=str(DBC_PATH))
    command = opts.fsw_command or scn.fsw.command
    if command:
        argv = shlex.split(command.format(can=tspec, config=out / "fsw_config.json", out=out))
    else:
        argv = [sys.executable, "-m", "firmware_sim", "--can", tspec, "--config", str(out / "fsw_config.json"),
                "--out", str(out), "--log-every", str(fsw_every), "--mavlink", url, "--signing-key", key]
    with (out / "fsw_stderr.log").open("w") as stderr:
        # its own session: a Ctrl-C at the terminal reaches the bench only, which then
        # stops the flight software in order (SIGTERM: it finishes its logs)
        return subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL, stdout=stderr, stderr=subprocess.STDOUT,
                                start_new_session=True, preexec_fn=die_with_parent)


def _bench_fsw_thread(cfg, codec, tspec: str, runner: FswRunner, stop: threading.Event, failure: list):
    """`inprocess`: the bundled flight software answering the lockstep in a thread."""
    fbus = open_bus(tspec)
    client = LockstepClient(FramePipe(fbus, ignore_ids=codec.ids_sent_by("FSW")), codec, runner.on_tick,
                            runner.status)

    def serve():
        try:
            warm_up(cfg, codec)
            runner.heartbeat(client.pipe, 0.0, 0)
            while not stop.is_set():
                client.poll(timeout_s=0.05)
        except Exception as err:  # noqa: BLE001 - reported as the run's end_reason
            failure.append(f"flight software raised {err!r}")
        finally:
            fbus.shutdown()
    return threading.Thread(target=serve, name="fsw", daemon=True)


def _write_empty_table(path: Path) -> None:
    """A readable, empty fsw.parquet when the flight software logged nothing (killed before
    its first batch, or foreign code that keeps its own logs)."""
    pq.write_table(pa.table({"tick": pa.array([], pa.int64()), "t_s": pa.array([], pa.float64())}), str(path))


# ------------------------------------------------------------------------------ the run

def run_scenario(scn: Scenario, opts: RunOptions) -> dict:
    """Run a scenario; returns the summary (also written to out_dir/summary.json).

    Raises RunOptionsError (before creating anything) for options that cannot work
    together; every other failure ends the run with a named end_reason and readable files.
    """
    check_options(scn, opts)
    t_wall0 = time.perf_counter()
    mode = opts.mode or scn.run.mode
    duration = opts.duration_s if opts.duration_s is not None else scn.run.duration_s
    realtime = opts.realtime if opts.realtime is not None else scn.run.realtime_factor
    spec = spacecraft_of(scn)  # a bad spacecraft file is refused before the output directory exists
    plant = build_plant(scn, spec)
    suite = build_sensors(scn, spec)
    cfg = fsw_config(scn, spec, suite)
    out = Path(opts.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fsw_config.json").write_text(cfg.to_json())
    (out / "scenario.json").write_text(json.dumps(scn.to_dict(), indent=1, default=str))
    for stale in ("summary.json", "fsw.parquet", "fsw.arrows", "bench_error.txt", "report_error.txt"):
        (out / stale).unlink(missing_ok=True)  # a reused directory must not mix two runs
    codec = CanCodec()
    tick_us = tick_us_of(scn)
    n_ticks = int(round(duration * 1e6 / tick_us))
    truth_every = max(1, int(round(scn.run.tick_hz / scn.output.truth_rate_hz)))
    fsw_every = max(1, int(round(scn.run.tick_hz / scn.output.fsw_rate_hz)))
    foreign = bool(opts.fsw_command or scn.fsw.command)
    truth_log = RowLog(out / "truth.parquet")
    can_log = CanLog(out / "can.log" if scn.output.can_log else None)
    summary = {"scenario": scn.run.name, "scenario_hash": scn.scenario_hash(), "seed": scn.run.seed,
               "mode": mode, "fidelity": scn.run.fidelity, "versions": _versions(), "end_reason": "running"}
    procs: list[subprocess.Popen] = []
    express = None
    stop_energy = _target_energy(cfg) if scn.run.stop_on_target_energy else None
    server = None
    fsw_thread = None
    stop_thread = threading.Event()
    thread_failure: list[str] = []
    in_fsw = None
    link = None
    profile = TickProfile()
    delta_v = 0.0
    prop0 = plant.propellant_kg()
    end_reason, detail = "completed", ""
    progress = None
    t_loop0 = t_loop1 = None
    perf = time.perf_counter
    signals: list[str] = []
    in_loop: list = []
    with _signals_as_interrupt(signals, in_loop):
        try:
            if mode == "direct":
                in_fsw = FswRunner(FlightSoftware(cfg, codec), RowLog(out / "fsw.parquet"), fsw_every)
                link = DirectPlantLink(in_fsw, codec, plant, can_log)
                summary["transport"] = "none (direct)"
                warm_up(cfg, codec)  # compiled kernels loaded before tick 0, as the other modes do
                why_not = express_mod.eligible(plant, suite, in_fsw.fsw) if opts.express else "switched off"
                if why_not is None and scn.output.can_log:
                    why_not = "can.log requested (every frame is written from the Python path)"
                if why_not is None:
                    express = express_mod.ExpressTicks(plant, suite, in_fsw.fsw, link,
                                                       stop_alt_km=scn.run.stop_on_reentry_altitude_km,
                                                       stop_on_propellant=scn.run.stop_on_propellant_exhausted,
                                                       stop_energy_m2ps2=stop_energy)
                summary["express"] = "on" if why_not is None else f"off: {why_not}"
            else:
                tspec, why, serve = _resolve_transport(scn, opts, mode)
                if serve:
                    server = RemoteServer(impl=opts.server_impl).start()
                    tspec = server.spec
                    why += f" Relay: {'protocols.can_hub' if opts.server_impl == 'hub' else 'python -m can_remote'}."
                summary["transport"], summary["transport_reason"] = tspec, why
                fd = opts.fd_pack if opts.fd_pack is not None else (tspec.startswith("remote") and not foreign)
                summary["fd_pack"] = bool(fd)
                try:
                    bus = open_bus(tspec)
                except (can.CanError, OSError, ValueError) as err:
                    raise RunAborted("bus_failed", f"cannot open {tspec}: {err}") from err
                link = BusLink(bus, codec, plant, can_log, realtime, timeout_s=0.5 if mode == "hil" else 1.0,
                               fd=fd, hang_s=opts.hang_s)
                if mode == "inprocess":
                    in_fsw = FswRunner(FlightSoftware(cfg, codec), RowLog(out / "fsw.parquet"), fsw_every)
                    fsw_thread = _bench_fsw_thread(cfg, codec, tspec, in_fsw, stop_thread, thread_failure)
                    link.alive = fsw_thread.is_alive
                    link.describe_death = lambda: thread_failure[0] if thread_failure else "the thread ended"
                    fsw_thread.start()
                else:
                    proc = _start_fsw(scn, opts, tspec, out, fsw_every)
                    procs.append(proc)
                    summary["fsw_command"] = shlex.join(proc.args) if foreign else "python -m firmware_sim (bundled)"
                    link.alive = lambda: proc.poll() is None
                    link.describe_death = lambda: (f"flight-software process exited with code {proc.returncode} "
                                                   f"(see fsw_stderr.log)")
                link.wait_for_peer(opts.startup_timeout_s)
            stop_alt = scn.run.stop_on_reentry_altitude_km
            # everything built so far lives for the whole run: keep it out of the collector's
            # scans, which otherwise walk the plant, the flight software and their imports
            gc.collect()
            gc.freeze()
            progress = Progress(duration, quiet=opts.quiet)  # its RTF and ETA: the tick loop's
            t_loop0 = perf()
            in_loop.append(True)
            tick = -1
            while tick + 1 < n_ticks:
                tick += 1
                if signals:
                    raise KeyboardInterrupt(signals[-1])
                if express is not None and express.ready():
                    # express ticks: a tick that logs or starts a 10 s period runs alone (its
                    # truth row before it, its flight-software row after it), the quiet
                    # ticks up to the next such tick in one call
                    t0 = perf()
                    if tick % truth_every == 0:
                        truth_log.append(truth_row(plant.truth(), plant))
                    span = _quiet_span(tick, n_ticks, truth_every, fsw_every, plant.tick_us) or 1
                    n_done, code = express.run(tick, span, len(link.link._config.due(plant.t_us)), delta_v)
                    tick += n_done - 1
                    in_fsw.after_cycle(plant.t_us - plant.tick_us)   # logs if the last tick is a log tick
                    delta_v = float(express.F[express_mod.F_DELTA_V])
                    profile.express_s += perf() - t0
                    if code == express_mod.STOP_REENTRY:
                        end_reason, detail = "reentry", f"altitude {plant.altitude_m / 1e3:.1f} km"
                        break
                    if code == express_mod.STOP_PROPELLANT:
                        end_reason = "propellant_exhausted"
                        break
                    if code == express_mod.STOP_TARGET_ENERGY:
                        end_reason, detail = "target_energy", f"energy {stop_energy:.1f} m^2/s^2 reached"
                        break
                    progress.update(plant.t_us * 1e-6)
                    continue
                t0 = perf()
                try:
                    t_us = plant.t_us
                    truth = plant.truth()
                    t1 = perf()
                    samples = suite.step(truth)
                except Exception as err:  # noqa: BLE001 - the plant's failure ends the run, named
                    raise RunAborted("plant_crashed", f"truth or sensors at tick {tick}: {err!r}") from err
                t2 = perf()
                log_truth = (lambda: truth_log.append(truth_row(truth, plant))) if tick % truth_every == 0 else None
                try:
                    cmds = link.exchange(tick, t_us, samples, log_truth)
                except (can.CanError, OSError) as err:
                    raise RunAborted("bus_failed", f"at tick {tick}: {err!r}") from err
                t3 = perf()
                if tick % 50 == 0:
                    link.check_peer()
                m_before = plant.P[plant_forces.MASS]
                try:
                    _apply_commands(plant, suite, codec, cmds)
                    plant.step()
                except Exception as err:  # noqa: BLE001 - the plant's failure ends the run, named
                    raise RunAborted("plant_crashed", f"step at tick {tick}: {err!r}") from err
                delta_v += float(plant.thrusters.thrust_N.sum()) / m_before * plant.dt_s
                t4 = perf()
                tp = profile.total_s
                tp["truth"] += t1 - t0
                tp["sensors"] += t2 - t1
                tp["link"] += t3 - t2
                tp["plant_step"] += t4 - t3
                profile.ticks += 1
                if stop_alt is not None and plant.altitude_m < stop_alt * 1e3:
                    end_reason, detail = "reentry", f"altitude {plant.altitude_m / 1e3:.1f} km"
                    break
                if scn.run.stop_on_propellant_exhausted and spec.thrusters and plant.propellant_kg() <= 0.0:
                    end_reason = "propellant_exhausted"
                    break
                if stop_energy is not None and _orbit_energy(plant) <= stop_energy:
                    end_reason, detail = "target_energy", f"energy {stop_energy:.1f} m^2/s^2 reached"
                    break
                if tick == n_ticks - 1 and isinstance(link, BusLink):
                    link.finish_pacing(n_ticks)
                progress.mode = MODES[link.fsw_mode] if 0 <= link.fsw_mode < len(MODES) else f"mode {link.fsw_mode}"
                progress.update(plant.t_us * 1e-6)
        except KeyboardInterrupt as err:
            end_reason, detail = "interrupted", str(err) or "SIGINT"
        except RunAborted as err:
            end_reason, detail = ("interrupted", f"{signals[0]} ({err})") if signals else (err.reason, err.detail)
        except Exception as err:  # noqa: BLE001 - a bench bug must still leave the run's files
            end_reason, detail = "bench_crashed", repr(err)
            (out / "bench_error.txt").write_text(traceback.format_exc())
        finally:
            with _shielded():
                t_loop1 = perf()
                gc.unfreeze()
                _finish(out, progress, plant, stop_thread, fsw_thread, procs, link, server, truth_log, in_fsw,
                        can_log)
    with _shielded():
        summary.update(_figures(out, scn, plant, link, can_log, profile, realtime, t_wall0, t_loop0, t_loop1))
        summary["end_reason"], summary["end_detail"] = end_reason, detail
        from bench.metrics import run_metrics
        summary["metrics"] = run_metrics(out, scn, cfg, delta_v_mps=delta_v,
                                         propellant_used_kg=prop0 - plant.propellant_kg(),
                                         end_reason=end_reason, sim_time_s=plant.t_us * 1e-6)
        (out / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    if opts.report and scn.output.plots:
        _render_key_instants(out, spec)
        try:
            from bench.report import build_report
            build_report(out)
        except Exception as err:  # noqa: BLE001 - a failed plot must not lose the run
            (out / "report_error.txt").write_text(repr(err))
    return summary


def _render_key_instants(out: Path, spec) -> None:
    """MuJoCo pictures of the spacecraft at the start, at each mode change and at the end."""
    import pandas as pd
    from plant.render import RenderingUnavailable, render_views
    try:
        truth = pd.read_parquet(out / "truth.parquet", columns=["t_s", "q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"])
    except Exception:  # noqa: BLE001 - no truth, no pictures
        return
    if truth.empty:
        return
    times = [float(truth["t_s"].iloc[0])]
    try:
        fsw = pd.read_parquet(out / "fsw.parquet", columns=["t_s", "mode_name"])
        change = fsw["mode_name"].ne(fsw["mode_name"].shift())
        times += [float(t) for t in fsw.loc[change, "t_s"].iloc[1:4]]
    except Exception:  # noqa: BLE001 - a foreign flight software may log nothing
        pass
    times.append(float(truth["t_s"].iloc[-1]))
    idx = sorted({int((truth["t_s"] - t).abs().idxmin()) for t in times})
    q = truth.loc[idx, ["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    try:
        paths = render_views(spec, list(q), out, prefix="render_")
        (out / "render_times.json").write_text(json.dumps(
            {p.name: float(truth.loc[i, "t_s"]) for p, i in zip(paths, idx)}))
    except RenderingUnavailable as err:
        (out / "render_unavailable.txt").write_text(str(err) + "\n")
    except Exception as err:  # noqa: BLE001 - pictures never cost a run
        (out / "render_unavailable.txt").write_text(repr(err) + "\n")


def _finish(out, progress, plant, stop_thread, fsw_thread, procs, link, server, truth_log, in_fsw, can_log):
    """Stop everything the run started and close every record; each step runs even when
    an earlier one fails (the run is already ending)."""
    steps = [lambda: progress is not None and progress.close(plant.t_us * 1e-6), stop_thread.set,
             lambda: fsw_thread is not None and fsw_thread.join(5.0)]
    steps += [lambda p=p: _stop_process(p) for p in procs]
    steps += [lambda: isinstance(link, BusLink) and link.pipe.bus.shutdown(),
              lambda: server is not None and server.stop(),
              truth_log.close,
              lambda: finish_stream(out / "truth.arrows", out / "truth.parquet"),
              lambda: in_fsw is not None and in_fsw.close(),
              lambda: finish_stream(out / "fsw.arrows", out / "fsw.parquet"),  # a killed flight software's log
              lambda: (out / "fsw.parquet").exists() or _write_empty_table(out / "fsw.parquet"),
              lambda: (out / "truth.parquet").exists() or _write_empty_table(out / "truth.parquet"),
              can_log.close]
    errors = []
    for step in steps:
        try:
            step()
        except Exception:  # noqa: BLE001 - keep closing the rest
            errors.append(traceback.format_exc())
    if errors:
        (out / "cleanup_errors.txt").write_text("\n".join(errors))


def _figures(out, scn, plant, link, can_log, profile, realtime, t_wall0, t_loop0, t_loop1) -> dict:
    wall = time.perf_counter() - t_wall0
    sim = plant.t_us * 1e-6
    loop = (t_loop1 - t_loop0) if t_loop0 is not None else 0.0
    stats = link.stats if link is not None else {}
    fig = {
        "sim_time_s": sim, "wall_time_s": wall,
        "startup_wall_s": (t_loop0 - t_wall0) if t_loop0 is not None else wall, "loop_wall_s": loop,
        # achieved real-time factor of the tick loop (start-up and the final report excluded)
        "realtime_factor": sim / loop if loop > 0 else 0.0,
        "ticks": int(plant.tick),
        "missed_ticks": int(stats.get("ticks", 0) - stats.get("acked", 0)),
        "lockstep": {k: int(v) for k, v in stats.items()},
        "can_frames": can_log.frames,
        "can_bus_load": can_log.bits / (sim * BITRATE) if sim > 0 else 0.0,
        "mavlink_messages": _count_tlog(out / "mavlink.tlog"),
        "tick_profile_us": profile.means_us(),
    }
    express_ticks = int(plant.tick) - profile.ticks
    if profile.express_s > 0 and express_ticks > 0:
        fig["express_ticks"] = express_ticks
        fig["tick_profile_us"]["express_tick_us"] = profile.express_s / express_ticks * 1e6
    if isinstance(link, DirectPlantLink):  # the flight software's share of link_us
        fig["tick_profile_us"]["fsw_cycle_us"] = link.cycle_s / max(profile.ticks, 1) * 1e6
    if realtime:
        fig["realtime"] = {"requested_factor": realtime, "achieved_factor": fig["realtime_factor"],
                           "overruns": int(stats.get("overruns", 0)),
                           **_jitter_figures(link.late_s if isinstance(link, BusLink) else [])}
    return fig


def _target_energy(cfg) -> float:
    """J2-J6 energy of the flight software's target orbit (plant's zonal model)."""
    x = np.concatenate([np.asarray(cfg.target_r_eci_m, float), np.asarray(cfg.target_v_eci_mps, float)])
    return float(specific_energy_zonal_kernel(x, GM_EARTH_M3PS2, R_EQ_EGM96_M, J_ZONAL_EGM96))


def _orbit_energy(plant) -> float:
    """J2-J6 energy of the truth now (the same kernel the express ticks call)."""
    r, v = plant.com_state()
    return float(specific_energy_zonal_kernel(np.concatenate([r, v]), GM_EARTH_M3PS2, R_EQ_EGM96_M,
                                              J_ZONAL_EGM96))


def _quiet_span(tick: int, n_ticks: int, truth_every: int, fsw_every: int, tick_us: int) -> int:
    """How many ticks from `tick` on may run as express ticks: up to the next tick that
    logs a row or starts a 10 s period (BENCH_CONFIG / BENCH_EPOCH, the onboard
    reference window), which the Python path runs (0 if `tick` is one)."""
    per = express_mod.CONFIG_PERIOD_US
    if tick == 0:
        return 0
    # first tick of the next period: the first k > tick - 1 with k·tick_us in a later period
    boundary_us = (((tick - 1) * tick_us) // per + 1) * per
    next_cfg = -(-boundary_us // tick_us)
    nxt = min(n_ticks, next_cfg, -(-tick // truth_every) * truth_every, -(-tick // fsw_every) * fsw_every)
    return max(0, nxt - tick)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def _count_tlog(path: Path) -> int:
    if not path.exists():
        return 0
    try:
        from pymavlink import mavutil
        conn = mavutil.mavlink_connection(str(path))
        n = 0
        while conn.recv_match(blocking=False) is not None:
            n += 1
        conn.close()
        return n
    except Exception:  # noqa: BLE001 - a count, not a requirement
        return 0
