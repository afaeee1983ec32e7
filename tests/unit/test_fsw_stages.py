"""Each flight-software stage driven on its own against the composed FlightSoftware.

Reference: the composed cycle (firmware_sim.core.FlightSoftware.cycle) of a closed-loop
quick-start run with the plant in the loop (detumble → sun-point → nominal with energy
control, as test_fsw_core's sequence test), the way MJX's forward_test checks each
stage of its pipeline against MuJoCo's C one stage at a time. While the composed run
goes (its thrust gate opened wide, so that it thrusts), every call of a stage method is recorded: the inputs it got (other stages'
states copied as they were at the call) and the state the stage was left in. Then a
fresh instance of each stage, built from the configuration only, is driven alone
through the whole run with those recorded inputs, its own state carried from call to
call; after every call its state and its result must equal the composed stage's bit
for bit. A stage that read anything beyond its declared inputs, or kept state
somewhere else, would drift here.
"""

from __future__ import annotations

import copy
import functools
import math
import struct
from types import MappingProxyType, SimpleNamespace

import numpy as np
import pytest

from firmware_sim.stages import commands
from firmware_sim.stages.control import Control
from firmware_sim.stages.drivers import Drivers
from firmware_sim.stages.estimation import Estimation
from firmware_sim.stages.fdir import Fdir
from firmware_sim.stages.guard import Guard, Ledger
from firmware_sim.stages.model import FswModel
from firmware_sim.stages.modes import Modes
from protocols.can_codec import CanCodec

from test_fsw_core import SLOW_TUMBLE, Loop, scenario

N_TICKS = 400          # 40 s: detumble ends at ~5 s, nominal is reached at ~20 s (hold_s = 5 s)
# the methods of each stage the cycle calls, in the order it calls them
# (consume: the orbit estimator marks the GPS fix it took, an input of the drivers;
# gate: the estimator asks FDIR whether a GPS fix's innovation is plausible)
CALLS = {"drivers": ("ingest", "close_groups", "consume"), "estimation": ("orbit", "attitude", "thrust_estimates"),
         "fdir": ("gate", "check"), "modes": ("sensor_health", "step"),
         "control": ("book_propellant", "step", "keep_rates")}
NOT_EVERY_TICK = ("consume", "gate")   # once per GPS fix
KINDS = {Drivers: "drivers", Estimation: "estimation", Fdir: "fdir", Modes: "modes", Control: "control"}
# references to what a stage shares with the others (not its own state)
# (the group assemblers hold frames in flight: their effect shows in the samples;
# `fdir` is the estimator's reference to the FDIR stage, driven as a stage of its own)
SHARED = ("ledger", "guard", "model", "codec", "wmm", "_drivers", "_route", "_conv", "assemblers", "fdir")


def _state(stage) -> dict:
    # (the recorder's wrappers of the stage methods are no state either)
    return {k: v for k, v in vars(stage).items() if k not in SHARED and not callable(v)}


def _diff(a, b, path="") -> str | None:
    """Where a and b differ (None: identical to the bit)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        ok = (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
              and a.shape == b.shape and a.tobytes() == b.tobytes())
        return None if ok else f"{path}: {a!r} != {b!r}"
    if isinstance(a, float) and isinstance(b, float):
        return None if struct.pack("<d", a) == struct.pack("<d", b) else f"{path}: {a!r} != {b!r}"
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, (dict, MappingProxyType)):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(map(str, a))} != {sorted(map(str, b))}"
        return next((d for k in a if (d := _diff(a[k], b[k], f"{path}[{k!r}]"))), None)
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return f"{path}: length {len(a)} != {len(b)}"
        return next((d for i, (x, y) in enumerate(zip(a, b)) if (d := _diff(x, y, f"{path}[{i}]"))), None)
    if hasattr(a, "__dict__") and not callable(a):
        return _diff(vars(a), vars(b), path)
    return None if a == b else f"{path}: {a!r} != {b!r}"


@functools.lru_cache(maxsize=1)
def recorded():
    """(cfg, window, [(stage, method, ledger t_s, args, state after, result)], codec) of one run."""
    # the thrust gate opened wide: the energy controller fires while the slew to the
    # velocity-aligned attitude is still going on (~2 min), so the short run thrusts too
    loop = Loop(scenario(*SLOW_TUMBLE), dict(hold_s=5.0, pointing_ok_rad=math.pi))
    fsw = loop.fsw
    stages = {"drivers": fsw.drivers, "estimation": fsw.estimation, "fdir": fsw.fdir, "modes": fsw.modes,
              "control": fsw.control}
    # what a copy shares with the composed run: the immutable tables, and the book
    shared = {id(x): x for x in (fsw.drivers.codec, fsw.ledger, fsw.guard, fsw.model, fsw.estimation.wmm,
                                 fsw.drivers.assemblers)}
    calls = []

    def snap(a):
        """A copy of a call's input as it is now: stages copied without the recorder's
        wrappers (a copy calls its own methods), the shared tables not copied."""
        c = copy.deepcopy(a, dict(shared))
        for stage in (c if isinstance(c, tuple) else (c,)):
            if type(stage) in KINDS:
                for m in CALLS[KINDS[type(stage)]]:
                    vars(stage).pop(m, None)
        return c

    def recorder(name, method, fn):
        def call(*args):
            args_in = tuple(a if isinstance(a, (tuple, list)) and method == "ingest" else snap(a) for a in args)
            out = fn(*args)
            calls.append((name, method, fsw.ledger.t_s, args_in, copy.deepcopy(_state(stages[name]), dict(shared)),
                          copy.deepcopy(out, dict(shared))))
            return out
        return call

    for name, methods in CALLS.items():
        for method in methods:
            setattr(stages[name], method, recorder(name, method, getattr(stages[name], method)))
    real_encode = commands.encode

    def encode(*args):
        out = real_encode(*args)
        calls.append(("commands", "encode", fsw.ledger.t_s, snap(args), None, out))
        return out
    commands.encode = encode
    try:
        loop.run(N_TICKS)
    finally:
        commands.encode = real_encode
    modes = [r["mode_name"] for r in loop.telemetry]
    return fsw.model.cfg, fsw.estimation.reference_window_s, tuple(calls), modes


def _alone(name: str, cfg, window: float):
    """A fresh stage built from the configuration only, with a book of its own."""
    model = FswModel(cfg)
    ledger = Ledger()
    guard = Guard(ledger, lambda t_s, why: None)
    stage = {"drivers": lambda: Drivers(CanCodec(), ledger, guard),
             "estimation": lambda: Estimation(ledger, guard, window), "fdir": lambda: Fdir(ledger),
             "modes": lambda: Modes(cfg, ledger), "control": lambda: Control(model, ledger)}[name]()
    stage.model = model
    if name == "estimation":
        stage.ekf_spec_burn = model.ekf_spec
    return stage, ledger


def _drive(name: str, perturb=None) -> tuple[int, str | None]:
    """Drive stage `name` alone through the recorded run: (calls, first difference)."""
    cfg, window, calls, _ = recorded()
    stage, ledger = _alone(name, cfg, window)
    if name == "estimation":   # FDIR's verdicts on its GPS fixes, as the composed run's FDIR gave them
        verdicts = iter([out for who, method, _, _, _, out in calls if (who, method) == ("fdir", "gate")])
        stage.fdir = SimpleNamespace(gate=lambda *args: next(verdicts))
    if perturb is not None:
        perturb(stage)
    n = 0
    for k, (who, method, t_s, args, after, out) in enumerate(calls):
        if who != name:
            continue
        ledger.t_s = t_s
        got = getattr(stage, method)(*args)
        n += 1
        d = _diff(got, out, "result") or _diff(_state(stage), after, "state")
        if d is not None:
            return n, f"call {k} ({method} at t = {t_s:.1f} s) {d}"
    return n, None


def test_the_recorded_run_covers_detumble_sun_point_and_nominal_flight():
    _, _, calls, modes = recorded()
    assert modes[0] == "detumble" and "sun_point" in modes and modes[-1] == "nominal"
    # the estimators ran, the thruster was commanded
    estimated = [after for who, method, _, _, after, _ in calls if (who, method) == ("estimation", "attitude")]
    assert estimated[-1]["att"] is not None and estimated[-1]["ekf"] is not None
    assert any(after["thrust_on"] for who, m, _, _, after, _ in calls if (who, m) == ("control", "step"))


@pytest.mark.parametrize("name", list(CALLS))
def test_each_stage_alone_equals_the_composed_cycle_bit_for_bit(name):
    n, diff = _drive(name)
    assert diff is None, diff
    # every tick's calls (thrust_estimates: each tick too; consume: once a second)
    assert n >= N_TICKS * len([m for m in CALLS[name] if m not in NOT_EVERY_TICK])


def test_command_encoding_alone_equals_the_composed_cycle():
    _, _, calls, _ = recorded()
    codec = CanCodec()
    done = 0
    for who, _, _, args, _, out in calls:
        if who == "commands":
            _, model, outputs, tick_mod = args
            assert commands.encode(codec, model, outputs, tick_mod) == out
            done += 1
    assert done == N_TICKS


@pytest.mark.parametrize("name, perturb", [
    ("control", lambda s: setattr(s, "model", FswModel(_changed(s.model.cfg, kp_Nm=s.model.cfg.kp_Nm * 1.0001)))),
    ("estimation", lambda s: setattr(s, "reference_window_s", 5.0)),
    ("drivers", lambda s: s._conv.update(MAG=tuple((k, f * (1 + 1e-12), o) for k, f, o in s._conv["MAG"]))),
    ("modes", lambda s: setattr(s, "seq_index", 1)),
])
def test_the_comparison_sees_a_stage_that_differs(name, perturb):
    """The check can fail: a stage with one changed gain, window, clock or mode state
    is caught, at the first call its state or result differs."""
    _, diff = _drive(name, perturb)
    assert diff is not None


def _changed(cfg, **kw):
    import dataclasses
    return dataclasses.replace(cfg, **kw)


def test_mode_names_are_the_telemetry_modes():
    """The composed run's own check of the recording: the last control call saw the mode
    the last telemetry row shows."""
    _, _, calls, modes = recorded()
    last = next(args for who, m, _, args, _, _ in reversed(calls) if (who, m) == ("control", "step"))
    assert last[2] == modes[-1]


def test_sample_time_kernel_equals_the_drivers_function():
    """Reference: the drivers' sample_time_s (the latency undo of every sample), which the
    compiled long-mission loop calls compiled: the same floats over the tick-mod wrap."""
    from firmware_sim.stages.drivers import sample_time_s, sample_time_s_kernel
    for t_us in (0, 100_000, 123_456_700_000, 5_000_000_000_000):
        for now8 in (0, 1, 128, 255):
            for epoch_mod in (0, 1, 200, 255):
                for tick_us in (1_000, 100_000, 10_000_000):
                    got = sample_time_s_kernel(t_us, now8, epoch_mod, tick_us)
                    assert struct.pack("<d", got) == struct.pack("<d", sample_time_s(t_us, now8, epoch_mod, tick_us))
    assert sample_time_s(1_000_000, 1, 255, 100_000) == pytest.approx(0.8, abs=1e-12)   # two ticks old, wrapped
