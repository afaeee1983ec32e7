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
interrupted run still leaves readable files, and `summary.json` says how it ended.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import shlex
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np

from bench.build import build_plant, build_sensors, fsw_config, spacecraft_of, tick_us_of
from bench.progress import Progress
from bench.scenario import Scenario
from firmware_sim.core import FlightSoftware
from firmware_sim.log import RowLog, finish_stream
from firmware_sim.process import FswRunner, warm_up
from plant import forces as plant_forces
from plant.environment.gravity import specific_energy_zonal
from protocols.can_codec import DBC_PATH, CanCodec
from protocols.lockstep import DirectLink, LockstepClient, LockstepServer
from protocols.transport import FramePipe, RemoteServer, best_transport, open_bus

BITRATE = 1_000_000


class RunAborted(Exception):
    """The run ends early; `reason` is the summary's end_reason."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason, self.detail = reason, detail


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
        self.frames += 1
        n = len(msg.data)
        self.bits += 8 * n + 44 + (34 + 8 * n - 1) // 4  # worst-case stuffed classic frame
        if self.f is not None:
            self.f.write(f"({t_s:.6f}) can0 {msg.arbitration_id:03X}#{bytes(msg.data).hex().upper()}\n")

    def close(self) -> None:
        if self.f is not None:
            self.f.close()
            self.f = None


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

    def _on_tick(self, tick_input) -> list:
        cmds = self.runner.fsw.cycle(tick_input.t_us, tick_input.tick_mod, tick_input.frames)
        self.runner.after_cycle(tick_input.t_us)
        self._last = tick_input, cmds
        return cmds

    def exchange(self, tick: int, t_us: int, samples: list) -> list:
        res = self.link.step(tick, t_us, samples)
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

    @property
    def stats(self) -> dict:
        return dict(self.link.stats)


class LoggingPipe:
    """A FramePipe that writes every frame it sends and receives to the candump log."""

    def __init__(self, pipe: FramePipe, can_log: CanLog):
        self.pipe, self.can_log = pipe, can_log
        self.bus = pipe.bus
        self.t_s = 0.0

    def send(self, frames) -> None:
        self.pipe.send(frames)
        for m in frames:
            self.can_log.write(self.t_s, m)

    def recv(self, timeout=0.0):
        msg = self.pipe.recv(timeout)
        if msg is not None:
            self.can_log.write(self.t_s, msg)
        return msg


class BusLink:
    """The plant's end of the lockstep on a python-can bus (inprocess or hil)."""

    def __init__(self, bus: can.BusABC, codec: CanCodec, plant, can_log: CanLog, realtime: float | None,
                 timeout_s: float = 0.5, fd: bool = False):
        self.codec, self.can_log = codec, can_log
        day, tod = epoch_config(plant)
        self.pipe = LoggingPipe(FramePipe(bus, ignore_ids=codec.ids_sent_by("PLANT"), fd_pack=fd), can_log)
        self.server = LockstepServer(self.pipe, codec, tick_us=plant.tick_us, epoch_mjd_day=day, epoch_tod_us=tod,
                                     timeout_s=timeout_s, max_retries=3, realtime_factor=realtime)
        self.unacked_since: float | None = None

    def exchange(self, tick: int, t_us: int, samples: list) -> list:
        frames = [self.codec.encode(name, raw) for name, raw in samples]
        self.pipe.t_s = t_us * 1e-6
        res = self.server.step(tick, t_us, frames)
        if res.acked:
            self.unacked_since = None
        elif self.unacked_since is None:
            self.unacked_since = time.monotonic()
        return [(d.name, dict(d.signals)) for d in res.commands.values()]

    def wait_for_peer(self, alive, timeout_s: float = 120.0) -> None:
        """Block until the flight software's first FSW_HEARTBEAT (it is ready for tick 0)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if not alive():
                raise RunAborted("fsw_crashed", "the flight software exited during start-up")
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


# ------------------------------------------------------------------------------ the run

@dataclass
class RunOptions:
    out_dir: Path
    mode: str | None = None
    transport: str | None = None
    realtime: float | None = None
    duration_s: float | None = None
    quiet: bool = False
    fsw_command: str | None = None
    report: bool = True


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
    for pkg in ("cubesat-bench", "mujoco", "numpy", "python-can", "cantools", "pymavlink", "pymsis", "pyerfa"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def _resolve_transport(scn: Scenario, opts: RunOptions, mode: str) -> tuple[str, str]:
    spec = opts.transport or scn.run.transport
    if mode == "inprocess":
        return "virtual:cubesat-inprocess", "inprocess mode: python-can's virtual bus inside this process"
    if spec in ("auto", None):
        return best_transport()
    return spec, "chosen by the scenario or --transport"


def run_scenario(scn: Scenario, opts: RunOptions) -> dict:
    """Run a scenario; returns the summary (also written to out_dir/summary.json)."""
    out = Path(opts.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mode = opts.mode or scn.run.mode
    duration = opts.duration_s if opts.duration_s is not None else scn.run.duration_s
    realtime = opts.realtime if opts.realtime is not None else scn.run.realtime_factor
    spec = spacecraft_of(scn)
    plant = build_plant(scn, spec)
    suite = build_sensors(scn, spec)
    cfg = fsw_config(scn, spec, suite)
    (out / "fsw_config.json").write_text(cfg.to_json())
    (out / "scenario.json").write_text(json.dumps(scn.to_dict(), indent=1, default=str))
    codec = CanCodec()
    tick_us = tick_us_of(scn)
    n_ticks = int(round(duration * 1e6 / tick_us))
    truth_every = max(1, int(round(scn.run.tick_hz / scn.output.truth_rate_hz)))
    fsw_every = max(1, int(round(scn.run.tick_hz / scn.output.fsw_rate_hz)))
    truth_log = RowLog(out / "truth.parquet")
    can_log = CanLog(out / "can.log" if scn.output.can_log else None)
    summary = {"scenario": scn.run.name, "scenario_hash": scn.scenario_hash(), "seed": scn.run.seed,
               "mode": mode, "fidelity": scn.run.fidelity, "versions": _versions(), "end_reason": "running"}
    procs: list[subprocess.Popen] = []
    server = None
    fsw_thread = None
    stop_thread = threading.Event()
    in_fsw = None
    link = None
    fsw_log = None
    t_wall0 = time.perf_counter()
    tick = 0
    delta_v = 0.0
    prop0 = plant.propellant_kg()
    end_reason, detail = "completed", ""
    progress = Progress(duration, quiet=opts.quiet)
    try:
        if mode == "direct":
            fsw = FlightSoftware(cfg, codec)
            fsw_log = RowLog(out / "fsw.parquet")
            in_fsw = FswRunner(fsw, fsw_log, fsw_every)
            link = DirectPlantLink(in_fsw, codec, plant, can_log)
            summary["transport"] = "none (direct)"
        else:
            tspec, why = _resolve_transport(scn, opts, mode)
            if tspec.startswith("remote") and opts.transport in (None, "auto", "remote") \
                    and scn.run.transport in ("auto", "remote"):
                server = RemoteServer().start()
                tspec = server.spec
            summary["transport"], summary["transport_reason"] = tspec, why
            bus = open_bus(tspec)
            link = BusLink(bus, codec, plant, can_log, realtime,
                           timeout_s=0.5 if mode == "hil" else 2.0)
            if mode == "inprocess":
                fsw = FlightSoftware(cfg, codec)
                fsw_log = RowLog(out / "fsw.parquet")
                in_fsw = FswRunner(fsw, fsw_log, fsw_every)
                fbus = open_bus(tspec)
                client = LockstepClient(FramePipe(fbus, ignore_ids=codec.ids_sent_by("FSW")), codec,
                                        in_fsw.on_tick, in_fsw.status)

                fpipe = client.pipe

                def serve():
                    warm_up(cfg, codec)
                    in_fsw.heartbeat(fpipe, 0.0, 0)
                    while not stop_thread.is_set():
                        client.poll(timeout_s=0.05)
                    fbus.shutdown()
                fsw_thread = threading.Thread(target=serve, name="fsw", daemon=True)
                fsw_thread.start()
                link.wait_for_peer(fsw_thread.is_alive)
            else:
                procs.append(_start_fsw(scn, opts, tspec, out, fsw_every))
                link.wait_for_peer(lambda: procs[0].poll() is None)
        progress.set_mode(mode)
        stop_alt = scn.run.stop_on_reentry_altitude_km
        for tick in range(n_ticks):
            t_us = plant.t_us
            truth = plant.truth()
            if tick % truth_every == 0:
                truth_log.append(truth_row(truth, plant))
            samples = suite.step(truth)
            try:
                cmds = link.exchange(tick, t_us, samples)
            except (can.CanError, OSError) as err:
                raise RunAborted("bus_failed", str(err)) from err
            _apply_commands(plant, suite, codec, cmds)
            if procs and (tick % 50 == 0 or isinstance(link, BusLink) and link.unacked_since is not None):
                _supervise(procs[0], link)
            m_before = plant.P[plant_forces.MASS]
            try:
                plant.step()
                delta_v += float(plant.thrusters.thrust_N.sum()) / m_before * plant.dt_s
            except Exception as err:  # noqa: BLE001 - the plant's failure ends the run, named
                raise RunAborted("plant_crashed", repr(err)) from err
            if stop_alt is not None and plant.altitude_m < stop_alt * 1e3:
                end_reason, detail = "reentry", f"altitude {plant.altitude_m / 1e3:.1f} km"
                tick += 1
                break
            if scn.run.stop_on_propellant_exhausted and spec.thrusters and plant.propellant_kg() <= 0.0:
                end_reason = "propellant_exhausted"
                tick += 1
                break
            progress.update(plant.t_us * 1e-6)
        else:
            tick = n_ticks
    except KeyboardInterrupt:
        end_reason, detail = "interrupted", "SIGINT"
    except RunAborted as err:
        end_reason, detail = err.reason, err.detail
    finally:
        progress.close(plant.t_us * 1e-6)
        stop_thread.set()
        if fsw_thread is not None:
            fsw_thread.join(5.0)
        for p in procs:
            _stop_process(p)
        if link is not None and isinstance(link, BusLink):
            link.pipe.bus.shutdown()
        if server is not None:
            server.stop()
        truth_log.close()
        if fsw_log is not None and in_fsw is not None:
            in_fsw.close()
        finish_stream(out / "fsw.arrows", out / "fsw.parquet")  # a killed flight software's log
        can_log.close()
    wall = time.perf_counter() - t_wall0
    sim = plant.t_us * 1e-6
    stats = link.stats if link is not None else {}
    summary.update({
        "end_reason": end_reason, "end_detail": detail, "sim_time_s": sim, "wall_time_s": wall,
        "realtime_factor": sim / wall if wall > 0 else math.inf, "ticks": int(plant.tick),
        "missed_ticks": int(stats.get("ticks", 0) - stats.get("acked", 0)),
        "lockstep": {k: int(v) for k, v in stats.items()},
        "can_frames": can_log.frames,
        "can_bus_load": can_log.bits / (sim * BITRATE) if sim > 0 else 0.0,
        "mavlink_messages": _count_tlog(out / "mavlink.tlog"),
    })
    from bench.metrics import run_metrics
    summary["metrics"] = run_metrics(out, scn, cfg, delta_v_mps=delta_v,
                                     propellant_used_kg=prop0 - plant.propellant_kg())
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    if opts.report and scn.output.plots:
        try:
            from bench.report import build_report
            build_report(out)
        except Exception as err:  # noqa: BLE001 - a failed plot must not lose the run
            (out / "report_error.txt").write_text(repr(err))
    return summary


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
    stderr = (out / "fsw_stderr.log").open("w")
    return subprocess.Popen(argv, env=env, stdout=stderr, stderr=subprocess.STDOUT,
                            start_new_session=True)


def _supervise(proc: subprocess.Popen, link: BusLink, hang_s: float = 3.0) -> None:
    """End the run within seconds when the flight-software process dies or stops answering."""
    if proc.poll() is not None:
        raise RunAborted("fsw_crashed", f"flight-software process exited with code {proc.returncode}")
    if link.unacked_since is not None and time.monotonic() - link.unacked_since > hang_s:
        raise RunAborted("fsw_hung", f"no tick acknowledged for {hang_s:.0f} s")


def _stop_process(p: subprocess.Popen, timeout_s: float = 5.0) -> None:
    if p.poll() is not None:
        return
    p.terminate()
    try:
        p.wait(timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait(timeout_s)

