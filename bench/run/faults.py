"""The fault layer of a run: the plan applied at tick boundaries, and the bus faults around the link.

`FaultLayer` takes a scenario's [[faults]] (bench.scenario.faults) and, at the start
of each tick (`at_tick`), arms the faults that start then and disarms those that end:
a device fault is handed to its device (`Sensor.add_fault`, `ActuatorDevice.add_fault`,
which apply it themselves), a bus fault stays here. The bus faults act on the frames
as they cross the bus: `to_fsw` on the sensor frames a tick carries to the flight
software, `to_devices` on the command frames that come back, before the actuator
devices hear them (loss at a rate, bit flips in the payload, added delay and jitter in
whole ticks, a babbling node flooding an id and starving lower-priority ids, a node
gone bus-off). The layer sits in the runner's tick loop, where `hil`, `inprocess` and
`direct` all pass with the same (message, raw signals) lists, so a fault plan gives
the same flight-software input in the three modes; its random draws come from one
stream per planned fault, seeded by the run seed and the fault's index only. A
bit-flipped frame is the one a receiver would decode: decoded again through the
codec, and lost (counted) where its raw values leave the wire contract's limits, as a
receiver drops it. The process faults of a hil run act on the processes the runner
hands over (`ProcessTargets`): the flight software killed (SIGKILL) or hung (SIGSTOP,
continued after `resume_after_s` wall seconds unless the watchdog restarted it first),
its radio switched off and on again (firmware_sim.ground.Radio: SIGUSR1 / SIGUSR2, told
again to a life the watchdog started meanwhile), the bus relay killed; the lockstep,
the watchdog and the runner's end reasons then show what a real failure would.
Every fault armed is one record (`records`) of faults.parquet (bench.outputs.faults)
and a count in the summary (`summary`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import threading
from collections import Counter

import numpy as np

from bench.scenario import Problem, ScenarioError
from bench.scenario.faults import PROCESS_UNITS, SENSOR_UNITS, sensor_messages
from protocols.can_codec import CanCodec
from protocols.lockstep import COMMAND_MESSAGES
from sensors.base import stable_hash
from sensors.faults import SENSOR_MESSAGES

TO_FSW, TO_DEVICES = "to_fsw", "to_devices"
# the bundled flight software's radio switch (firmware_sim.process): the ground link
# lost, and back
RADIO_DOWN, RADIO_UP = signal.SIGUSR1, signal.SIGUSR2


def _signal(pid: int, sig) -> bool:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.kill(pid, sig)
        return True
    return False


def check_plan(scn, spacecraft, opts=None) -> None:
    """Refuse, before a run starts, a fault the built spacecraft cannot carry: a wheel
    or thruster that is not fitted, rods on a spacecraft without them, a tachometer
    channel beyond its wheels; and a process fault the run's mode and transport have
    no process for (`opts`: the run's options, which may change both)."""
    problems = _process_problems(scn, opts) if opts is not None else []
    n_wheels, n_thrusters = len(spacecraft.wheels), len(spacecraft.thrusters)
    for n, f in enumerate(scn.faults):
        p = f.resolved()
        key = f"faults.{n}.parameters"
        if f.unit == "wheel_drive" and p["wheel"] >= n_wheels:
            problems.append(Problem(f"{key}.wheel", f"wheel {p['wheel']} is not fitted ({n_wheels} wheels in "
                                                    f"{scn.spacecraft.file}) — give wheel = 0..{n_wheels - 1}"))
        if f.unit == "thruster_unit" and p["thruster"] >= n_thrusters:
            problems.append(Problem(f"{key}.thruster", f"thruster {p['thruster']} is not fitted ({n_thrusters} "
                                                       f"thrusters in {scn.spacecraft.file})"))
        if f.unit == "mtq_driver" and spacecraft.magnetorquers is None:
            problems.append(Problem(f"faults.{n}.unit", f"the spacecraft has no magnetorquers "
                                                        f"({scn.spacecraft.file}) — drop the fault"))
        if f.unit == "tach":
            bad = [a for a in p.get("axes") or () if a >= n_wheels]
            if bad:
                problems.append(Problem(f"{key}.axes", f"tachometer channels {bad} have no wheel ({n_wheels} "
                                                       f"wheels) — give channels 0..{n_wheels - 1}"))
            if f.type == "bias_step" and isinstance(p["bias"], list) and len(p["bias"]) not in (1, n_wheels):
                problems.append(Problem(f"{key}.bias", f"{len(p['bias'])} values for {n_wheels} wheels — give "
                                                       f"one value or {n_wheels}"))
    if problems:
        raise ScenarioError(str(scn.source or "<scenario>"), problems)


def _process_problems(scn, opts) -> list[Problem]:
    """A process fault needs the process: the flight software as a process (hil), its
    radio the bundled one's (a foreign one's MAVLink is its own), the relay the bench's."""
    from bench.run.options import resolve_transport
    mode = opts.mode or scn.run.mode
    foreign = bool(opts.fsw_command or scn.fsw.command)
    problems = []
    for n, f in enumerate(scn.faults):
        if f.unit not in PROCESS_UNITS:
            continue
        if mode != "hil":
            problems.append(Problem(f"faults.{n}.unit", f"{f.unit} {f.type} needs the flight software as a process "
                                                        f"of its own: run.mode = \"hil\" (not {mode!r})"))
        elif f.unit == "ground_link" and foreign:
            problems.append(Problem(f"faults.{n}.unit", "ground_link lost acts on the bundled flight software's "
                                                        "radio; a foreign one (fsw.command) owns its MAVLink — drop "
                                                        "the fault"))
        elif f.unit == "bus_server" and not resolve_transport(scn, opts, mode)[2]:
            problems.append(Problem(f"faults.{n}.unit", "bus_server killed needs the relay the bench starts "
                                                        "(run.transport = \"remote\" or \"auto\" where no "
                                                        "SocketCAN exists), not another server or a kernel bus"))
    return problems


class ProcessTargets:
    """What a process fault acts on, as the runner knows it: `fsw()` the flight
    software's process now (the watchdog replaces it), `server` the bus relay
    (protocols.transport.RemoteServer) or None."""

    def __init__(self, fsw, server=None):
        self.fsw, self.server = fsw, server


class _ProcessFault:
    """One process fault armed: what it did and to which process."""

    def __init__(self, index: int, unit: str, kind: str, params: dict):
        self.index, self.unit, self.kind, self.p = index, unit, kind, params
        self.pid: int | None = None
        self.affected = 0
        self.timer: threading.Timer | None = None


class _BusFault:
    """One bus fault armed: its checked parameters, its stream, its queue and counts."""

    def __init__(self, index: int, kind: str, params: dict, run_seed: int):
        self.index, self.kind, self.p = index, kind, params
        ss = np.random.SeedSequence(run_seed, spawn_key=(stable_hash("bus"), stable_hash("fault"), index))
        self.rng = np.random.Generator(np.random.PCG64(ss))
        self.queue: list = []           # delay: (due tick, order, direction, frame)
        self.order = 0
        self.counts: Counter = Counter()

    def hits(self, direction: str, name: str) -> bool:
        want = self.p.get("direction", "both")
        if want != "both" and want != direction:
            return False
        messages = self.p.get("messages")
        return messages is None or name in messages


class _Injected:
    """A plan entry made from an injection (what `_arm` and the records read of one)."""

    def __init__(self, unit: str, type_: str, start_s: float):
        self.unit, self.type, self.start_s, self.end_s = unit, type_, start_s, None


class FaultLayer:
    """The plan of one run, armed and disarmed at tick boundaries; the bus faults on the frames."""

    def __init__(self, plan, *, suite, actuators, run_seed: int, tick_us: int):
        self.suite, self.actuators = suite, actuators
        self.run_seed, self.tick_us = int(run_seed), int(tick_us)
        self.codec = CanCodec()   # its own: its decode counts are the layer's, not the run's
        self.plan = []
        for n, entry in enumerate(plan):
            start = -(-int(round(entry.start_s * 1e6)) // self.tick_us)
            end = None if entry.end_s is None else -(-int(round(entry.end_s * 1e6)) // self.tick_us)
            self.plan.append((n, entry, entry.resolved(), start, end))
        self.armed: dict[int, object] = {}       # plan index -> ArmedFault or _BusFault
        self.bus: list[_BusFault] = []           # armed now, in plan order
        self._bus_all: list[_BusFault] = []      # every one armed so far (their counts)
        self.rows: list[dict] = []
        self._row_of: dict[int, dict] = {}
        self._owner = {m: u for u, ms in SENSOR_MESSAGES.items() for m in ms}
        self._sensor_messages = sensor_messages()
        self.processes: ProcessTargets | None = None   # set by the runner in hil (process faults)
        self._radio: _ProcessFault | None = None         # the ground link lost, while it is

    # -- the schedule -------------------------------------------------------------------
    def inject(self, tick: int, unit: str, type_: str, params: dict) -> None:
        """A fault injected during the run (a signed MAV_CMD_INJECT_FAILURE,
        bench.run.inject), checked already: planned to start at `tick`, armed by
        `at_tick` like a planned one; it lasts to the end of the run."""
        entry = _Injected(unit, type_, tick * self.tick_us * 1e-6)
        self.plan.append((len(self.plan), entry, dict(params), tick, None))

    def at_tick(self, tick: int, t_us: int) -> None:
        """Arm the faults starting at this tick and disarm those ending at it (before the
        sensors sample and the devices act)."""
        for n, entry, params, start, end in self.plan:
            if end is not None and tick == end and n in self.armed:
                self._disarm(n, entry, t_us)
            if tick == start and (end is None or end > start):
                self._arm(n, entry, params, t_us)
        if self._radio is not None:
            self._radio_down(self._radio)   # a flight software restarted meanwhile has its radio up

    def _arm(self, n: int, entry, params: dict, t_us: int) -> None:
        if entry.unit in SENSOR_UNITS:
            fault = self.suite[entry.unit].add_fault(n, entry.type, params)
        elif entry.unit == "bus":
            fault = _BusFault(n, entry.type, params, self.run_seed)
            self.bus.append(fault)
            self._bus_all.append(fault)
        elif entry.unit in PROCESS_UNITS:
            fault = self._process_fault(n, entry.unit, entry.type, params)
        else:
            fault = self.actuators[entry.unit].add_fault(n, entry.type, params)
        self.armed[n] = fault
        row = {"index": n, "unit": entry.unit, "type": entry.type, "t_start_s": t_us * 1e-6, "t_end_s": math.nan,
               "planned_start_s": entry.start_s,
               "planned_end_s": math.nan if entry.end_s is None else entry.end_s,
               "parameters": json.dumps(params, sort_keys=True), "affected": 0}
        self.rows.append(row)
        self._row_of[n] = row

    def _disarm(self, n: int, entry, t_us: int) -> None:
        fault = self.armed.pop(n)
        if entry.unit in SENSOR_UNITS:
            self.suite[entry.unit].remove_fault(n)
        elif entry.unit == "bus":
            self.bus.remove(fault)
        elif entry.unit in PROCESS_UNITS:
            self._process_clear(fault)
        else:
            self.actuators[entry.unit].remove_fault(n)
        row = self._row_of[n]
        row["t_end_s"] = t_us * 1e-6
        row["affected"] = self._affected(fault)

    @staticmethod
    def _affected(fault) -> int:
        if isinstance(fault, _BusFault):
            return int(sum(fault.counts.values()))
        return int(getattr(fault, "affected", 0))

    # -- the processes ----------------------------------------------------------------------
    def _process_fault(self, n: int, unit: str, kind: str, params: dict) -> _ProcessFault:
        """Kill or stop the flight software, cut its radio, or kill the relay: signals
        to the process, which reacts as it would to the real failure (the lockstep sees
        no answer, the watchdog restarts, the bus ends)."""
        f = _ProcessFault(n, unit, kind, params)
        targets = self.processes
        if targets is None:   # check_plan refuses these outside hil; an injection cannot make them
            return f
        if unit == "bus_server":
            proc = targets.server.proc if targets.server is not None else None
            if proc is not None and proc.poll() is None:
                f.pid = proc.pid
                _signal(proc.pid, signal.SIGKILL)
                f.affected = 1
            return f
        proc = targets.fsw()
        if proc is None or proc.poll() is not None:
            return f
        f.pid = proc.pid
        if unit == "ground_link":
            self._radio = f
            self._radio_down(f)
        elif kind == "crash":
            _signal(f.pid, signal.SIGKILL)
            f.affected = 1
        else:   # hang
            _signal(f.pid, signal.SIGSTOP)
            f.affected = 1
            if params.get("resume_after_s") is not None:
                f.timer = threading.Timer(params["resume_after_s"], self._resume, args=(f,))
                f.timer.daemon = True
                f.timer.start()
        return f

    def _radio_down(self, f: _ProcessFault) -> None:
        """Tell the flight software's life now that its radio is off, once per life."""
        proc = self.processes.fsw() if self.processes is not None else None
        if proc is None or proc.poll() is not None or (f.affected and proc.pid == f.pid):
            return
        if _signal(proc.pid, RADIO_DOWN):
            f.pid = proc.pid
            f.affected += 1

    def _resume(self, f: _ProcessFault) -> None:
        proc = self.processes.fsw() if self.processes is not None else None
        if proc is not None and proc.pid == f.pid and proc.poll() is None:   # not replaced by the watchdog
            _signal(f.pid, signal.SIGCONT)

    def _process_clear(self, f: _ProcessFault) -> None:
        if f.unit == "ground_link":
            self._radio = None
            proc = self.processes.fsw() if self.processes is not None else None
            if proc is not None and proc.poll() is None:
                _signal(proc.pid, RADIO_UP)
        elif f.kind == "hang":
            if f.timer is not None:
                f.timer.cancel()
            self._resume(f)

    def close(self) -> None:
        """Cancel the timers of hangs still armed (the run is ending)."""
        for f in self.armed.values():
            if isinstance(f, _ProcessFault) and f.timer is not None:
                f.timer.cancel()

    # -- the bus --------------------------------------------------------------------------
    def to_fsw(self, tick: int, frames: list) -> list:
        """The sensor frames of this tick as the flight software receives them."""
        return self._cross(tick, TO_FSW, frames) if self.bus else frames

    def to_devices(self, tick: int, commands: list) -> list:
        """The command frames of this tick as the actuator devices hear them."""
        return self._cross(tick, TO_DEVICES, commands) if self.bus else commands

    def _cross(self, tick: int, direction: str, frames: list) -> list:
        for f in self.bus:
            frames = getattr(self, f"_{f.kind}")(f, tick, direction, frames)
        return frames

    def _loss(self, f: _BusFault, tick: int, direction: str, frames: list) -> list:
        out = []
        for name, raw in frames:
            if f.hits(direction, name) and f.rng.random() < f.p["rate"]:
                f.counts["lost"] += 1
                continue
            out.append((name, raw))
        return out

    def _bit_flip(self, f: _BusFault, tick: int, direction: str, frames: list) -> list:
        out = []
        codec = self.codec
        for name, raw in frames:
            if not f.hits(direction, name) or not (f.p["rate"] >= 1.0 or f.rng.random() < f.p["rate"]):
                out.append((name, raw))
                continue
            payload = bytearray(codec.encode_payload(name, raw))
            n_bits = len(payload) * 8
            for bit in f.rng.choice(n_bits, size=min(f.p["bits"], n_bits), replace=False).tolist():
                payload[bit // 8] ^= 1 << (bit % 8)
            decoded = codec.decode_payload(codec.ids[name], bytes(payload))
            if decoded is None:   # outside the contract's limits: the receiver drops it
                f.counts["undecodable"] += 1
                continue
            f.counts["flipped"] += 1
            out.append((name, dict(decoded.signals)))
        return out

    def _delay(self, f: _BusFault, tick: int, direction: str, frames: list) -> list:
        out = []
        for name, raw in frames:
            if not f.hits(direction, name):
                out.append((name, raw))
                continue
            delay_s = f.p["delay_s"] + (f.p["jitter_s"] * f.rng.random() if f.p["jitter_s"] > 0 else 0.0)
            ticks = -(-int(round(delay_s * 1e6)) // self.tick_us)
            if ticks <= 0:
                out.append((name, raw))
                continue
            f.counts["delayed"] += 1
            f.queue.append((tick + ticks, f.order, direction, (name, raw)))
            f.order += 1
        due = sorted(q for q in f.queue if q[0] <= tick and q[2] == direction)
        if due:
            f.queue = [q for q in f.queue if not (q[0] <= tick and q[2] == direction)]
            out.extend(q[3] for q in due)
        return out

    def _babbling(self, f: _BusFault, tick: int, direction: str, frames: list) -> list:
        message = f.p["message"]
        its_direction = TO_FSW if message in self._sensor_messages else TO_DEVICES
        if direction != its_direction:
            return frames
        babbled_id = self.codec.ids[message]
        if f.p["starve"]:
            kept = [fr for fr in frames if self.codec.ids[fr[0]] <= babbled_id]
            f.counts["starved"] += len(frames) - len(kept)
            frames = kept
        signals = self.codec.messages[message].signals
        for _ in range(f.p["frames_per_tick"]):
            frames.append((message, {s.name: int(f.rng.integers(s.raw_min, s.raw_max + 1)) for s in signals}))
            f.counts["babbled"] += 1
        return frames

    def _bus_off(self, f: _BusFault, tick: int, direction: str, frames: list) -> list:
        node = f.p["node"]
        if node in SENSOR_UNITS:
            if direction != TO_FSW:
                return frames
            silenced = set(SENSOR_MESSAGES[node])
        else:
            if direction != TO_DEVICES:
                return frames
            silenced = set(self.actuators[node].messages) & COMMAND_MESSAGES
        out = [fr for fr in frames if fr[0] not in silenced]
        f.counts["lost"] += len(frames) - len(out)
        return out

    # -- the records ------------------------------------------------------------------------
    def records(self) -> list[dict]:
        """One row per fault armed (faults.parquet); a fault still armed has t_end_s NaN."""
        for n, fault in self.armed.items():
            self._row_of[n]["affected"] = self._affected(fault)
        return [dict(r) for r in self.rows]

    def summary(self) -> dict:
        """The summary's counts: faults planned and injected, by unit.type, and the bus's frames."""
        rows = self.records()
        frames: Counter = Counter()
        for f in self._bus_all:
            frames.update(f.counts)
        by_type = Counter(f"{r['unit']}.{r['type']}" for r in rows)
        return {"planned": len(self.plan), "injected": len(rows), "active_at_end": len(self.armed),
                "by_unit_type": dict(sorted(by_type.items())),
                "affected": int(sum(r["affected"] for r in rows)),
                "bus_frames": {k: int(v) for k, v in sorted(frames.items())}}
