"""What the flight computer keeps in non-volatile memory, and how a restart takes it back.

A flight computer reset by its watchdog does not start from scratch: it reads back
the state it last wrote to non-volatile memory. `snapshot(fsw)` is that state, as
plain JSON values: the time it was taken, the mode and where the mode sequence
stood, the orbit estimate (state and covariance), the attitude estimate (quaternion,
gyro bias, covariance), the burn plan's progress (the next planned burn, the count, a
burn in progress, which a restart aborts rather than resumes), the propellant booked
and the energy target, the bench clock, FDIR's isolations and failed wheels, and the
counters. `write(path, state)` replaces the file atomically (written aside, then
renamed: a crash in the middle leaves the previous one whole); `restore(fsw, state)`
puts it back into a freshly built flight software before its first cycle. Floats
go through JSON by their shortest repr, so a restored estimate is the written one
bit for bit.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from firmware_sim.attitude import mekf
from firmware_sim.config import MODE_ID, MODES
from firmware_sim.orbit import ekf as orbit_ekf

FORMAT = 1
STATE_FILE = "fsw_state.json"


def snapshot(fsw) -> dict:
    m, est, ctl, fd = fsw.modes, fsw.estimation, fsw.control, fsw.fdir
    ekf, att = est.ekf, est.att
    return {
        "format": FORMAT,
        "t_s": fsw.ledger.t_s,
        "mode": MODES[m.mode], "mode_before_burn": m.mode_before_burn, "seq_index": m.seq_index,
        "safe_commanded": m.safe_commanded,
        "orbit": None if ekf is None else {"t_s": ekf.t_s, "x": ekf.x.tolist(), "P": ekf.P.ravel().tolist()},
        "attitude": None if att is None else {"t_s": att.t_s, "q_ib": att.q_ib.tolist(),
                                              "bias_radps": att.bias_radps.tolist(), "P": att.P.ravel().tolist()},
        "burn": {"next_index": m.burn_index, "in_progress": m.burn.label if m.burn is not None else None},
        "propellant_used_kg": ctl.propellant_used_kg,
        "energy_target_m2ps2": ctl.energy_spec.target_energy_m2ps2 if ctl.energy_spec is not None else None,
        "clock": {"tick_us": fsw.drivers.tick_us, "epoch_jd_utc": fsw.drivers.epoch_jd_utc},
        "fdir": {"isolated": {k: list(v) for k, v in fd.isolated.items()}, "failed_wheels": list(fd.failed_wheels)},
        "counters": dict(fsw.ledger.counters),
    }


def write(path: str | Path, state: dict) -> None:
    """Replace `path` with `state`, atomically (aside, then renamed)."""
    path = Path(path)
    aside = path.with_name(path.name + ".partial")
    aside.write_text(json.dumps(state))
    os.replace(aside, path)


def load(path: str | Path) -> dict:
    """The state in `path`; ValueError naming the file and what is wrong with it."""
    try:
        state = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"persisted state {path}: unreadable ({err}) — delete it to start from scratch") from err
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"persisted state {path}: not format {FORMAT} — delete it to start from scratch")
    return state


def restore(fsw, state: dict) -> None:
    """Put `state` back into `fsw` (built, not yet cycled): what a restart resumes from."""
    from firmware_sim.stages.model import FswModel
    m, est, ctl, fd = fsw.modes, fsw.estimation, fsw.control, fsw.fdir
    t_s = float(state["t_s"])
    orbit = state["orbit"]
    if orbit is not None:
        e = orbit_ekf.OrbitEkfState.initial(orbit["t_s"], np.array(orbit["x"][:3]), np.array(orbit["x"][3:]))
        e.P = np.array(orbit["P"], float).reshape(6, 6)
        est.ekf = e
    a = state["attitude"]
    if a is not None:
        s = mekf.MekfState.initial(a["t_s"], np.array(a["q_ib"], float), np.array(a["bias_radps"], float), 0.1, 1e-3)
        s.P = np.array(a["P"], float).reshape(6, 6)
        est.att = s
    clock = state["clock"]
    fsw.drivers.tick_us = int(clock["tick_us"])
    fsw.drivers.epoch_jd_utc = clock["epoch_jd_utc"]
    ctl.propellant_used_kg = float(state["propellant_used_kg"])
    if state["energy_target_m2ps2"] is not None:
        ctl.set_energy_target(float(state["energy_target_m2ps2"]))
    fd.isolated.update({k: (float(v[0]), str(v[1])) for k, v in state["fdir"]["isolated"].items()})
    fd.failed_wheels = tuple(int(k) for k in state["fdir"]["failed_wheels"])
    if fd.failed_wheels:
        fsw._install(FswModel(fsw.model.cfg, fd.failed_wheels))
    for k, v in state["counters"].items():
        if k in fsw.ledger.counters:
            fsw.ledger.counters[k] = int(v)
    m.seq_index = int(state["seq_index"])
    m.safe_commanded = bool(state["safe_commanded"])
    m.burn_index = int(state["burn"]["next_index"])
    mode = state["mode"]
    if mode == "manoeuvre":   # a burn is not resumed half-way: back to the mode it left
        mode = state["mode_before_burn"] or m.sequence[m.seq_index]
    m.mode = MODE_ID[mode]
    m.mode_since_s = t_s
    fsw.ledger.t_s = t_s
    label = state["burn"]["in_progress"]
    fsw.ledger.event(t_s, f"restarted from NVM state of t={t_s:.1f} s, mode {mode}"
                          + (f", {label} aborted" if label else ""))
