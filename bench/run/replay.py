"""`cubesat-bench replay DIR`: regress flight code against a recorded run.

The run's `can.log` holds every frame of every tick in wire order: the plant's SYNC,
samples and TICK_END, then the flight software's commands and TICK_ACK. Replay feeds
the plant's frames of each tick to the current flight software (configured from the
run's `fsw_config.json`, optionally changed with `--set field=value`) and compares
what it answers, command by command and signal by signal, with what was recorded;
then its estimates with the recorded `fsw.parquet`. It prints the first divergence
(time, signal, recorded and replayed values) or "identical".
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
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


def _ticks(codec: CanCodec, path: Path):
    """(sync, plant frames, recorded commands) per tick, from a candump log."""
    plant_ids = codec.ids_sent_by("PLANT")
    sync = None
    frames: list = []
    cmds: dict = {}
    closed = False
    for msg in can.LogReader(str(path)):
        d = codec.decode(msg)
        if d is None:
            continue
        if d.name == "SYNC":
            if sync is not None and d.signals["t_us"] == sync.signals["t_us"]:
                continue  # a resent SYNC: the same tick
            if sync is not None and closed:
                yield sync, frames, cmds
            sync, frames, cmds, closed = d, [], {}, False
        elif d.name == "TICK_END":
            closed = True
        elif sync is None:
            continue
        elif msg.arbitration_id in plant_ids:
            if not closed:
                frames.append(d)
        elif d.name in COMMAND_MESSAGES:
            cmds.setdefault(command_key(d), d)  # a resent answer repeats the first
    if sync is not None and closed:
        yield sync, frames, cmds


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
    n = 0
    for sync, frames, recorded in _ticks(codec, log):
        t_us, tick_mod = sync.signals["t_us"], sync.signals["tick_mod"]
        cmds = fsw.cycle(t_us, tick_mod, frames)
        tick = t_us // fsw.tick_us
        if tick in log_ticks:
            replayed_tm.append(dict(fsw.telemetry, tick=int(tick)))
        n += 1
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
    return ReplayResult(True, f"identical: {n} ticks, every command and logged estimate", n)
