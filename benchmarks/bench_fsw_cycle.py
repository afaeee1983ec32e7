"""Speed figures of the whole flight-software cycle (`FlightSoftware.cycle`).

``run()`` feeds the cycle 600 ticks (60 s) of real quickstart sensor frames, decoded
from the wire encoding, and times each call after warm-up: mean, 99th percentile and
worst case in µs, the cycles that took a GPS fix (1 Hz) separately, and the cost of a
cycle during a burn (manoeuvre mode with the thrust estimators running). The telemetry
row is built on demand (only for the cycles a log keeps), so its cost is a figure of
its own. The budget of a 10 Hz flight computer is 100 000 µs per cycle.
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _frames(n_ticks: int):
    from bench.run.build import build_plant, build_sensors, fsw_config, spacecraft_of
    from bench.run.links import epoch_config
    from bench.scenario import load_scenario
    from protocols.can_codec import CanCodec
    from protocols.lockstep import ConfigSchedule

    scn = load_scenario(ROOT / "scenarios" / "quickstart.toml", ['run.mode="direct"'])
    spec = spacecraft_of(scn)
    plant = build_plant(scn, spec)
    suite = build_sensors(scn, spec)
    cfg = fsw_config(scn, spec, suite)
    codec = CanCodec()
    day, tod = epoch_config(plant)
    sched = ConfigSchedule(plant.tick_us, day, tod, 0)
    ticks = []
    for k in range(n_ticks):
        truth = plant.truth()
        samples = [*sched.due(plant.t_us), *suite.step(truth)]
        ticks.append((plant.t_us, k, [codec.decode(codec.encode(n, raw)) for n, raw in samples]))
        plant.step()
    return cfg, codec, ticks


def _time_cycles(fsw, ticks, rows=None):
    out = []
    for t_us, k, frames in ticks:
        t0 = time.perf_counter()
        fsw.cycle(t_us, k % 65536, frames)
        out.append((time.perf_counter() - t0) * 1e6)
        if rows is not None:
            t0 = time.perf_counter()
            dict(fsw.telemetry)
            rows.append((time.perf_counter() - t0) * 1e6)
    return np.array(out)


def run() -> dict:
    from firmware_sim.config import BurnConfig
    from firmware_sim.core import FlightSoftware

    cfg, codec, ticks = _frames(600)
    FlightSoftware(cfg, codec).warm_up()
    nominal = replace(cfg, mode_sequence=("nominal",))
    rows = []
    us = _time_cycles(FlightSoftware(nominal, codec), ticks, rows)
    gps = np.array([any(f.name == "GPS_TIME" for f in fr) for _, _, fr in ticks])
    burn = BurnConfig(duration_s=30.0, thrust_N=1.5e-4, start_s=5.0, direction="normal", kind="raan")
    man = FlightSoftware(replace(cfg, mode_sequence=("sun_point",), burns=(burn,), burn_lead_s=4.0,
                                 burn_pointing_ok_rad=3.2), codec)
    us_burn = _time_cycles(man, ticks[:400])
    firing = np.array([r for r in us_burn[60:350]])
    return {
        "fsw_cycle_mean_us": float(us.mean()),
        "fsw_cycle_p99_us": float(np.percentile(us, 99)),
        "fsw_cycle_max_us": float(us.max()),
        "fsw_cycle_gps_fix_mean_us": float(us[gps].mean()),
        "fsw_cycle_no_gps_mean_us": float(us[~gps].mean()),
        "fsw_cycle_burn_mean_us": float(firing.mean()),
        "fsw_cycle_burn_max_us": float(firing.max()),
        "fsw_telemetry_row_us": float(np.mean(rows)),
    }


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=1))
