"""`cubesat-bench replay DIR`: regress flight code against a recorded run.

The run's `can.log` holds every frame of every tick in wire order: the plant's SYNC,
samples and TICK_END, then the flight software's commands and TICK_ACK. Replay feeds
the plant's frames of each tick to the current flight software (configured from the
run's `fsw_config.json`, optionally changed with `--set field=value`) and compares
what it answers, command by command and signal by signal, with what was recorded;
then its estimates with the recorded `fsw.parquet`. It prints the first divergence
(time, signal, recorded and replayed values) or "identical". An answer is matched to
its tick by its own stamps, so a real-time run's late answers (a missed deadline)
replay as recorded.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import can
import pandas as pd

from firmware_sim.config import FswConfig
from firmware_sim.core import FlightSoftware
from protocols.can_codec import CanCodec
from protocols.lockstep import COMMAND_MESSAGES, command_key


@dataclass
class ReplayResult:
    identical: bool
    message: str
    ticks: int
    first: dict | None = None


def _config(run_dir: Path, set_params: list[str]) -> FswConfig:
    cfg = FswConfig.load(run_dir / "fsw_config.json")
    changes = {}
    for item in set_params:
        key, sep, value = item.partition("=")
        if not sep or key not in FswConfig.__dataclass_fields__:
            raise ValueError(f"--set {item!r}: expected FIELD=VALUE with a field of the flight-software "
                             f"configuration (e.g. kp_Nm=3e-4)")
        changes[key] = json.loads(value)
    return dataclasses.replace(cfg, **changes) if changes else cfg


@dataclass
class _Tick:
    sync: object                     # the tick's SYNC (DecodedFrame)
    frames: list = field(default_factory=list)
    cmds: dict = field(default_factory=dict)
    closed: bool = False             # its TICK_END was sent
    answered: bool = False           # its TICK_ACK is in the log


# how many ticks after its own a late answer is still taken as its tick's (25.6 s at 10 Hz):
# the commands carry tick_mod mod 256, so an answer 256 ticks late could not be told apart
_ANSWER_WINDOW = 255


def _ticks(codec: CanCodec, path: Path):
    """Each tick of a candump log as the flight software saw it: its SYNC, the plant's
    frames up to its TICK_END, and the answer recorded for it. An answer is the tick's by
    its own stamps (commands: tick_mod mod 256; TICK_ACK: the SYNC's t_us), not by where
    it lies in the log: in a real-time run an answer that missed its deadline arrives
    during a later tick. Yields `_Tick`s in order, once no later frame can belong to them."""
    plant_ids = codec.ids_sent_by("PLANT")
    window: deque[_Tick] = deque()
    for msg in can.LogReader(str(path)):
        d = codec.decode(msg)
        if d is None:
            continue
        cur = window[-1] if window else None
        if d.name == "SYNC":
            if cur is not None and d.signals["t_us"] == cur.sync.signals["t_us"]:
                continue  # a resent SYNC: the same tick
            window.append(_Tick(d))
            while len(window) > _ANSWER_WINDOW:
                yield window.popleft()
        elif cur is None:
            continue
        elif d.name == "TICK_END":
            cur.closed = True
        elif msg.arbitration_id in plant_ids:
            if not cur.closed:
                cur.frames.append(d)
        elif d.name in COMMAND_MESSAGES:
            tick = _tick_of(window, lambda t: t.sync.signals["tick_mod"] % 256 == d.signals["tick_mod"])
            if tick is not None:
                tick.cmds.setdefault(command_key(d), d)  # a resent answer repeats the first
        elif d.name == "TICK_ACK":
            tick = _tick_of(window, lambda t: t.sync.signals["t_us"] == d.signals["t_us"])
            if tick is not None:
                tick.answered = True
    yield from window


def _tick_of(window: deque, is_it) -> _Tick | None:
    """The latest tick of the window an answer frame belongs to (None: older than the window)."""
    for tick in reversed(window):
        if is_it(tick):
            return tick
    return None


def _first_estimate_divergence(recorded: pd.DataFrame, replayed: list[dict]) -> dict | None:
    rep = pd.DataFrame(replayed)
    if rep.empty or recorded is None or "tick" not in recorded:
        return None
    j = recorded.merge(rep, on="tick", suffixes=("_rec", "_rep"))
    cols = [c for c in recorded.columns if c not in ("tick",) and c in rep.columns]
    for _, row in j.iterrows():
        for c in cols:
            a, b = row[f"{c}_rec"], row[f"{c}_rep"]
            same = (a == b) or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
            if not same:
                return {"t_s": float(row["t_s_rec"]), "signal": c, "recorded": a, "replayed": b}
    return None


def replay(run_dir: Path, set_params: list[str] = ()) -> ReplayResult:
    run_dir = Path(run_dir)
    log = run_dir / "can.log"
    if not log.exists():
        return ReplayResult(False, f"{log} not found: replay needs a run recorded with output.can_log = true", 0)
    codec = CanCodec()
    fsw = FlightSoftware(_config(run_dir, list(set_params)), codec)
    try:
        recorded_fsw = pd.read_parquet(run_dir / "fsw.parquet")
    except Exception:  # noqa: BLE001 - commands can still be compared
        recorded_fsw = None
    log_ticks = set(recorded_fsw["tick"]) if recorded_fsw is not None and "tick" in recorded_fsw else set()
    replayed_tm: list[dict] = []
    n = unanswered = 0
    for rec_tick in _ticks(codec, log):
        if not rec_tick.closed:
            continue  # the run ended while this tick's frames went out: the flight software never ran it
        sync, frames, recorded = rec_tick.sync, rec_tick.frames, rec_tick.cmds
        t_us, tick_mod = sync.signals["t_us"], sync.signals["tick_mod"]
        cmds = fsw.cycle(t_us, tick_mod, frames)
        tick = t_us // fsw.tick_us
        if tick in log_ticks:
            replayed_tm.append(dict(fsw.telemetry, tick=int(tick)))
        n += 1
        if not rec_tick.answered:
            # no answer of this tick reached the plant (the run ended first, or it was lost):
            # the flight software still ran the cycle, so the replay does, with nothing to compare
            unanswered += 1
            continue
        mine = {}
        for name, raw in cmds:
            key = ("THRUST_CMD", raw["thruster_id"]) if name == "THRUST_CMD" else name
            mine[key] = (name, raw)
        for key in sorted(set(mine) | set(recorded), key=str):
            rec = recorded.get(key)
            rep = mine.get(key)
            if rec is None or rep is None:
                which = "recorded" if rec is None else "replayed"
                return ReplayResult(False, f"first divergence at t = {t_us * 1e-6:.1f} s: {key} missing in the "
                                    f"{which} commands", n, {"t_s": t_us * 1e-6, "signal": str(key)})
            name = rep[0]
            for sig, value in rep[1].items():
                if rec.signals.get(sig) != value:
                    phys_rec = codec.to_physical(name, {sig: rec.signals[sig]})[sig]
                    phys_rep = codec.to_physical(name, {sig: value})[sig]
                    first = {"t_s": t_us * 1e-6, "signal": f"{name}.{sig}", "recorded": phys_rec,
                             "replayed": phys_rep}
                    return ReplayResult(False, f"first divergence at t = {t_us * 1e-6:.1f} s: {name}.{sig} "
                                        f"recorded {phys_rec:.6g}, replayed {phys_rep:.6g}", n, first)
    est = _first_estimate_divergence(recorded_fsw, replayed_tm)
    if est is not None:
        return ReplayResult(False, f"commands identical over {n} ticks; first estimate divergence at "
                            f"t = {est['t_s']:.1f} s: {est['signal']} recorded {est['recorded']}, "
                            f"replayed {est['replayed']}", n, est)
    tail = f" ({unanswered} ticks without a recorded answer: cycled, not compared)" if unanswered else ""
    return ReplayResult(True, f"identical: {n} ticks, every command and logged estimate{tail}", n)
