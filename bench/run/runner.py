"""One run of a scenario: the plant's tick loop, the link to the flight software, the records.

The bench process owns the plant (the clock): each tick it takes the truth, lets the
sensor emulators produce their frames, hands them to the flight software over one of
three links, passes the command frames that come back to the actuator devices
(`sensors.actuator_suite`, which decode them) and steps the plant.

- `hil`: the flight software is a separate process (`python -m firmware_sim`, or a
  foreign command given with `--fsw`) on a real python-can bus (SocketCAN vcan0,
  python-can-remote over loopback, or a real adapter), lockstepped by
  `protocols.lockstep`; MAVLink telemetry goes to udp 127.0.0.1:14550.
- `inprocess`: the same flight software in a thread of this process, on python-can's
  `virtual` bus: same frames, same lockstep.
- `direct`: the flight-software core is handed the decoded samples without encoding.

All three give bit-identical flight-software outputs for the same scenario and seed
(sensors emit integers, the wire carries them losslessly). The loop ends on one list
of stop conditions (`bench.run.stops`: interrupt, supervision of the flight software,
re-entry, propellant, target energy, duration), which the express ticks of `direct`
evaluate through the same compiled predicates. Records are written as
the run goes (crash-safe Arrow streams finished as Parquet, candump log), so an
interrupted run still leaves readable files, and `summary.json` says how it ended
(`end_reason`: completed, reentry, propellant_exhausted, interrupted, fsw_crashed,
fsw_hung, plant_crashed, plant_diverged, bus_failed, bench_crashed; a run whose bench
was killed is given `killed` by `cubesat-bench recover`). Every process and server the
run starts is stopped (its whole process group: SIGTERM, then SIGKILL) however the run
ends, and every wait on the way out has a time limit.
"""

from __future__ import annotations

import gc
import json
import shlex
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

import can
import numpy as np

from bench.run import express as express_mod
from bench.run.build import (build_actuators, build_plant, build_sensors, fsw_config, fsw_end_detail, fsw_end_mode,
                             spacecraft_of, tick_us_of)
from bench.run.faults import FaultLayer, ProcessTargets, check_plan
from bench.run.progress import Progress
from bench.scenario import Scenario
from bench.outputs.records import (CanLog, TickProfile, count_tlog, epoch_unix_us, jitter_figures, truth_row,
                                   write_empty_table)
from bench.run.links import BusLink, DirectPlantLink, RunAborted, open_link
from bench.run.options import RunOptions, check_options, resolve_transport
from bench.run.outdir import prepare_out_dir
from bench.run.processes import Watchdog, fsw_thread_of, shielded, signals_as_interrupt, start_fsw, stop_process
from bench.run.stops import (PlantStops, StopList, duration_stop, fsw_declared_stop, interrupt_stop,
                             supervision_stop)
from firmware_sim.config import MODES
from firmware_sim.core import FlightSoftware
from firmware_sim.log import RowLog, finish_stream
from firmware_sim.process import FswRunner, flight_stats, warm_up
from plant.plant import PlantDiverged
from protocols.can_codec import CanCodec
from protocols.lockstep import CLIENT_VIOLATIONS, SERVER_VIOLATIONS
from protocols.transport import RemoteServer, echoes_own_frames, open_bus

BITRATE = 1_000_000
# the ends a scenario asks for (its duration, or one of its own stop conditions): exit status 0
END_OK = ("completed", "reentry", "propellant_exhausted", "target_energy", "fsw_target_reached")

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

# ------------------------------------------------------------------------------ the run

def run_scenario(scn: Scenario, opts: RunOptions) -> dict:
    """Run a scenario; returns the summary (also written to out_dir/summary.json).

    Raises, before creating anything, RunOptionsError for options that cannot work
    together, ScenarioError for a scenario whose parts cannot be built (bench.scenario.
    check_parts) and OutDirError for an output folder that cannot be used (bench.run.
    outdir); every other failure ends the run with a named end_reason and readable files.
    """
    check_options(scn, opts)
    t_wall0 = time.perf_counter()
    mode = opts.mode or scn.run.mode
    duration = opts.duration_s if opts.duration_s is not None else scn.run.duration_s
    realtime = opts.realtime if opts.realtime is not None else scn.run.realtime_factor
    progress = Progress(duration, quiet=opts.quiet)   # start-up stages now, the bar from the first tick
    progress.stage(f"building the plant ({scn.run.fidelity}, {scn.spacecraft.file}) and its sensors")
    spec = spacecraft_of(scn)  # a bad spacecraft file is refused before the output directory exists
    check_plan(scn, spec, opts)   # as is a fault the spacecraft (or the run's processes) cannot carry
    plant = build_plant(scn, spec)
    suite = build_sensors(scn, spec)
    cfg = fsw_config(scn, spec, suite)
    out = prepare_out_dir(opts.out_dir, opts.overwrite)  # empty or cleared: two runs never mix
    (out / "fsw_config.json").write_text(cfg.to_json())
    (out / "scenario.json").write_text(json.dumps(scn.to_dict(), indent=1, default=str))
    codec = CanCodec()
    actuators = build_actuators(spec, plant, suite, codec)  # each device decodes its own command frames
    faults = FaultLayer(scn.faults, suite=suite, actuators=actuators, run_seed=scn.run.seed,
                        tick_us=tick_us_of(scn)) if scn.faults else None
    tick_us = tick_us_of(scn)
    n_ticks = int(round(duration * 1e6 / tick_us))
    truth_every = max(1, int(round(scn.run.tick_hz / scn.output.truth_rate_hz)))
    fsw_every = max(1, int(round(scn.run.tick_hz / scn.output.fsw_rate_hz)))
    foreign = bool(opts.fsw_command or scn.fsw.command)
    truth_log = RowLog(out / "truth.parquet")
    can_log = CanLog(out / "can.log" if scn.output.can_log else None, epoch_unix_us(plant.epoch))
    summary = {"scenario": scn.run.name, "scenario_hash": scn.scenario_hash(), "seed": scn.run.seed,
               "mode": mode, "fidelity": scn.run.fidelity, "versions": _versions(), "end_reason": "running"}
    procs: list[subprocess.Popen] = []
    express = None
    plant_stops = PlantStops.of(plant, reentry_altitude_km=scn.run.stop_on_reentry_altitude_km,
                                on_propellant=scn.run.stop_on_propellant_exhausted,
                                **({"target_r_eci_m": cfg.target_r_eci_m, "target_v_eci_mps": cfg.target_v_eci_mps}
                                   if scn.run.stop_on_target_energy else {}))
    stop_fsw_mode = fsw_end_mode(cfg)   # the mode the flight software reports its phase's end with
    server = None
    fsw_thread = None
    fsw_lockstep = None   # the inprocess flight software's end of the lockstep counters
    stop_thread = threading.Event()
    thread_failure: list[str] = []
    in_fsw = None
    watchdog = None
    injection = None   # the bench's MAV_CMD_INJECT_FAILURE endpoint (hil, bench.run.inject)
    link = None
    profile = TickProfile()
    prop0 = plant.propellant_kg()
    end_reason, detail = "completed", ""
    t_loop0 = t_loop1 = None
    perf = time.perf_counter
    signals: list[str] = []
    in_loop: list = []
    with signals_as_interrupt(signals, in_loop):
        try:
            if mode == "direct":
                in_fsw = FswRunner(FlightSoftware(cfg, codec), RowLog(out / "fsw.parquet"), fsw_every)
                link = open_link("direct", in_fsw, codec, plant, can_log)
                summary["transport"] = "none (direct)"
                progress.stage("loading the flight software's compiled kernels")
                warm_up(cfg, codec)  # compiled kernels loaded before tick 0, as the other modes do
                why_not = express_mod.eligible(plant, suite, in_fsw.fsw) if opts.express else "switched off"
                if why_not is None and faults is not None:
                    why_not = "faults planned (the fault layer runs on the Python path)"
                if why_not is None and scn.output.can_log:
                    why_not = "can.log requested (every frame is written from the Python path)"
                if why_not is None:
                    express = express_mod.ExpressTicks(plant, suite, in_fsw.fsw, link, plant_stops)
                summary["express"] = "on" if why_not is None else f"off: {why_not}"
            else:
                tspec, why, serve = resolve_transport(scn, opts, mode)
                if serve:
                    progress.stage("starting the bus relay")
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
                link = open_link("bus", bus, codec, plant, can_log, realtime, timeout_s=0.5 if mode == "hil" else 1.0,
                               fd=fd, hang_s=opts.hang_s, transport_echoes=echoes_own_frames(tspec))
                if server is not None:
                    link.relay_problem = server.problem
                if mode == "inprocess":
                    in_fsw = FswRunner(FlightSoftware(cfg, codec), RowLog(out / "fsw.parquet"), fsw_every)
                    fsw_thread, fsw_lockstep = fsw_thread_of(cfg, codec, tspec, in_fsw, stop_thread, thread_failure)
                    link.alive = fsw_thread.is_alive
                    link.describe_death = lambda: thread_failure[0] if thread_failure else "the thread ended"
                    progress.stage("starting the flight software (a thread on the virtual bus)")
                    fsw_thread.start()
                else:
                    progress.stage("starting the flight-software process")
                    proc = start_fsw(scn, opts, tspec, out, fsw_every, summary)
                    procs.append(proc)
                    summary["fsw_command"] = shlex.join(proc.args) if foreign else "python -m firmware_sim (bundled)"
                    link.alive = lambda: proc.poll() is None
                    link.describe_death = lambda: (f"flight-software process exited with code {proc.returncode} "
                                                   f"(see fsw_stderr.log)")
                    if scn.fsw.watchdog_s > 0:   # restarted when it dies or hangs (bench.run.processes.Watchdog)
                        watchdog = Watchdog(lambda n: start_fsw(scn, opts, tspec, out, fsw_every, restart=n), proc,
                                            scn.fsw.watchdog_s, procs, out)
                        link.alive, link.hang_s = watchdog.alive, scn.fsw.watchdog_s
                        link.describe_death = lambda: (f"flight-software process exited with code "
                                                       f"{watchdog.proc.returncode} (see fsw_stderr.log)")
                        link.recover = lambda why: watchdog.recover(link, plant.t_us * 1e-6, why)
                    if summary.get("mavlink", {}).get("ground_url", "").startswith("udp"):
                        from bench.run.inject import InjectionLink
                        try:
                            injection = InjectionLink(summary["mavlink"])
                            summary["mavlink"]["inject_url"] = injection.url
                        except (OSError, ValueError) as err:   # the run goes on without it, said so
                            summary["mavlink"]["inject_url"] = f"off: {err}"
                if faults is not None and mode == "hil":   # process faults (bench.run.faults)
                    faults.processes = ProcessTargets(lambda: watchdog.proc if watchdog is not None else proc, server)
                if realtime:
                    progress.stage("compiling the plant's tick (real time: before the first deadline)")
                    _warm_plant(scn, spec, codec)   # meanwhile the flight software warms up its own
                progress.stage("waiting for the flight software's first heartbeat (its compiled kernels loading)")
                link.wait_for_peer(opts.startup_timeout_s)
            # the run's end conditions, one list for the Python ticks (and, through the same
            # compiled predicates, the express ticks): bench.run.stops
            stops = StopList([interrupt_stop(signals), supervision_stop(link), *plant_stops.stops(),
                              *fsw_declared_stop(link, stop_fsw_mode, lambda: fsw_end_detail(in_fsw.fsw if in_fsw else None)),
                              duration_stop(n_ticks)])
            # everything built so far lives for the whole run: keep it out of the collector's
            # scans, which otherwise walk the plant, the flight software and their imports
            gc.collect()
            gc.freeze()
            progress.stage(f"running {n_ticks} ticks ({mode})")
            progress.start()  # its RTF and ETA: the tick loop's
            t_loop0 = perf()
            in_loop.append(True)
            tick = -1
            while tick + 1 < n_ticks:
                tick += 1
                stops.check("start", tick, plant)
                if express is not None and express.ready():
                    # express ticks: a tick that logs or starts a 10 s period runs alone (its
                    # truth row before it, its flight-software row after it), the quiet
                    # ticks up to the next such tick in one call
                    t0 = perf()
                    if tick % truth_every == 0:
                        truth_log.append(truth_row(plant.truth(), plant))
                    span = _quiet_span(tick, n_ticks, truth_every, fsw_every, plant.tick_us) or 1
                    n_done, code = express.run(tick, span, link.link.take_config_frames(plant.t_us))
                    tick += n_done - 1
                    declared = stop_fsw_mode is not None and express.end_check()   # before its row is logged
                    in_fsw.after_cycle(plant.t_us - plant.tick_us)   # logs if the last tick is a log tick
                    profile.express_s += perf() - t0
                    if code == express_mod.STOP_PLANT:
                        end_reason, detail = plant_stops.describe(express.plant_code, plant)
                        break
                    if declared:
                        end_reason, detail = "fsw_target_reached", fsw_end_detail(in_fsw.fsw)
                        break
                    progress.update(plant.t_us * 1e-6)
                    continue
                t0 = perf()
                try:
                    t_us = plant.t_us
                    if injection is not None and tick % 10 == 0:   # signed injections, once a second of sim time
                        for unit, kind, params in injection.poll():
                            if faults is None:
                                faults = FaultLayer([], suite=suite, actuators=actuators, run_seed=scn.run.seed,
                                                    tick_us=plant.tick_us)
                            faults.inject(tick, unit, kind, params)
                    if faults is not None:
                        faults.at_tick(tick, t_us)
                    truth = plant.truth()
                    t1 = perf()
                    samples = suite.step(truth)
                    if faults is not None:
                        samples = faults.to_fsw(tick, samples)
                except Exception as err:  # noqa: BLE001 - the plant's failure ends the run, named
                    raise RunAborted("plant_crashed", f"truth or sensors at tick {tick}: {err!r}") from err
                t2 = perf()
                log_truth = (lambda: truth_log.append(truth_row(truth, plant))) if tick % truth_every == 0 else None
                try:
                    cmds = link.exchange(tick, t_us, samples, log_truth)
                except (can.CanError, OSError) as err:
                    raise RunAborted("bus_failed", f"at tick {tick}: {err!r}") from err
                if faults is not None:
                    cmds = faults.to_devices(tick, cmds)
                t3 = perf()
                stops.check("exchange", tick, plant)
                try:
                    actuators.apply(cmds, t_us)
                    plant.step()
                except Exception as err:  # noqa: BLE001 - the plant's failure ends the run, named
                    raise RunAborted("plant_crashed", f"step at tick {tick}: {err!r}") from err
                t4 = perf()
                tp = profile.total_s
                tp["truth"] += t1 - t0
                tp["sensors"] += t2 - t1
                tp["link"] += t3 - t2
                tp["plant_step"] += t4 - t3
                profile.ticks += 1
                ended = stops.check("step", tick, plant)
                if ended is not None:
                    if ended[0] == "completed" and isinstance(link, BusLink):
                        link.finish_pacing(n_ticks)
                    end_reason, detail = ended
                    break
                progress.mode = MODES[link.fsw_mode] if 0 <= link.fsw_mode < len(MODES) else f"mode {link.fsw_mode}"
                progress.update(plant.t_us * 1e-6)
            # the state after the last step is no tick's start: without this row truth.parquet
            # would end one logging interval short of the run (a 1-day run reading 0.9931 d)
            truth_log.append(truth_row(plant.truth(), plant))
        except KeyboardInterrupt as err:
            end_reason, detail = "interrupted", str(err) or "SIGINT"
        except (RunAborted, PlantDiverged) as err:
            diverged = err if isinstance(err, PlantDiverged) else err.__cause__
            if signals:
                end_reason, detail = "interrupted", f"{signals[0]} ({err})"
            elif isinstance(diverged, PlantDiverged):
                end_reason = "plant_diverged"
                detail = f"tick {diverged.tick} (t = {diverged.t_s:.1f} s): {diverged.state}"
                summary["diverged"] = {"tick": diverged.tick, "t_s": diverged.t_s, "state": diverged.state}
            else:
                end_reason, detail = err.reason, err.detail
        except Exception as err:  # noqa: BLE001 - a bench bug must still leave the run's files
            end_reason, detail = "bench_crashed", repr(err)
            (out / "bench_error.txt").write_text(traceback.format_exc())
        finally:
            with shielded():
                t_loop1 = perf()
                gc.unfreeze()
                _finish(out, progress, plant, stop_thread, fsw_thread, procs, link, server, truth_log, in_fsw,
                        can_log)
    with shielded():
        summary.update(_figures(out, scn, plant, link, can_log, profile, realtime, t_wall0, t_loop0, t_loop1))
        summary["fsw"] = _flight_software_stats(out, in_fsw, fsw_lockstep, foreign)
        summary["actuators"] = actuators.telemetry()
        if watchdog is not None:
            summary["watchdog"] = {"period_s": watchdog.period_s, "restarts": watchdog.restarts}
        if injection is not None:
            summary["injection"] = injection.summary()
            injection.close()
        if faults is not None:
            from bench.outputs.faults import write_faults
            faults.close()
            write_faults(out, faults.records())
            summary["faults"] = faults.summary()
        summary["contract_violations"] = violations = _contract_violations(summary)
        ended_as = end_reason   # what the run itself ended on (its figures, e.g. a fall time, follow it)
        if violations["total"] and end_reason in END_OK:
            # frames against the contract (spoofed, stray or on another node's ids) were on the
            # bus: the run may have flown on them, so it does not end as a clean one
            detail = (f"the run would have ended as {end_reason}{f' ({detail})' if detail else ''}; "
                      f"{violations['total']} frames against the bus contract: "
                      + ", ".join(f"{end}.{k} = {n}" for end in ("plant", "fsw")
                                  for k, n in sorted(violations[end].items())))
            end_reason = "contract_violations"
        summary["end_reason"], summary["end_detail"] = end_reason, detail
        from bench.outputs.metrics import run_metrics
        summary["metrics"] = run_metrics(out, scn, cfg, delta_v_mps=plant.delta_v_mps,
                                         propellant_used_kg=prop0 - plant.propellant_kg(),
                                         end_reason=ended_as, sim_time_s=plant.t_us * 1e-6)
        (out / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    if opts.report and scn.output.plots:
        from bench.outputs.pictures import render_run_pictures
        render_run_pictures(out, spec)
        try:
            from bench.outputs.report import build_report
            build_report(out)
        except Exception as err:  # noqa: BLE001 - a failed plot must not lose the run
            (out / "report_error.txt").write_text(repr(err))
    return summary


def _flight_software_stats(out: Path, in_fsw, fsw_lockstep, foreign: bool) -> dict:
    """The flight software's own counts of its input (firmware_sim.process.flight_stats):
    read from the process's fsw_stats.json in hil, from the instance in inprocess and
    direct; a foreign flight software reports none."""
    if in_fsw is not None:
        return flight_stats(in_fsw.fsw, fsw_lockstep or {}, {})
    path = out / "fsw_stats.json"
    if foreign and not path.exists():
        return {"note": "a foreign flight software reports no counts (fsw_stats.json absent)"}
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as err:
        return {"note": f"fsw_stats.json not readable ({err}): the flight software did not finish in order"}


def _contract_violations(summary: dict) -> dict:
    """Frames against the lockstep contract counted at each end (protocols.lockstep's
    SERVER_VIOLATIONS at the plant, CLIENT_VIOLATIONS at the flight software)."""
    plant = {k: int(summary.get("lockstep", {}).get(k, 0)) for k in SERVER_VIOLATIONS}
    fsw = {k: int((summary.get("fsw", {}).get("lockstep") or {}).get(k, 0)) for k in CLIENT_VIOLATIONS}
    plant, fsw = {k: n for k, n in plant.items() if n}, {k: n for k, n in fsw.items() if n}
    return {"total": sum(plant.values()) + sum(fsw.values()), "plant": plant, "fsw": fsw}


def _warm_plant(scn, spec, codec) -> None:
    """Run one tick on a throwaway plant, its sensors and actuators: the first call of a
    compiled kernel compiles it or loads it from the cache (about 3 s for the 6dof tick),
    once per process; in a real-time run that would fall inside the first deadlines and
    make the first tens of ticks late. The run's own objects are not touched."""
    plant = build_plant(scn, spec)
    suite = build_sensors(scn, spec)
    actuators = build_actuators(spec, plant, suite, codec)
    suite.step(plant.truth())
    actuators.apply([], plant.t_us)
    plant.step()
    truth_row(plant.truth(), plant)


def _finish(out, progress, plant, stop_thread, fsw_thread, procs, link, server, truth_log, in_fsw, can_log):
    """Stop everything the run started and close every record; each step runs even when
    an earlier one fails (the run is already ending)."""
    steps = [lambda: progress.close(plant.t_us * 1e-6), stop_thread.set,
             lambda: fsw_thread is not None and fsw_thread.join(5.0)]
    steps += [lambda p=p: stop_process(p) for p in procs]
    steps += [lambda: link is not None and link.close(),
              lambda: server is not None and server.stop(),
              truth_log.close,
              lambda: finish_stream(out / "truth.arrows", out / "truth.parquet"),
              lambda: in_fsw is not None and in_fsw.close(),
              lambda: finish_stream(out / "fsw.arrows", out / "fsw.parquet"),  # a killed flight software's log
              lambda: (out / "fsw.parquet").exists() or write_empty_table(out / "fsw.parquet"),
              lambda: (out / "truth.parquet").exists() or write_empty_table(out / "truth.parquet"),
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
        # the bench's end of the bus: frames it sent and received (what can.log must hold)
        "bus_pipe": {k: int(v) for k, v in link.pipe.stats.items()} if isinstance(link, BusLink) else {},
        "can_frames": can_log.frames,
        "can_bus_load": can_log.bits / (sim * BITRATE) if sim > 0 else 0.0,
        "mavlink_messages": count_tlog(out / "mavlink.tlog"),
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
                           **jitter_figures(link.late_s if isinstance(link, BusLink) else [])}
    return fig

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
