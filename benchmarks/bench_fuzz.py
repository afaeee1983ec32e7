"""Fuzzing figures for docs/reliability.md: every input class at full count, side by side.

Runs the three fuzzers (`benchmarks/fuzz_can.py`: CAN decoders, the lockstep
handshake and the flight software fed random frames; `benchmarks/fuzz_mavlink.py`:
the MAVLink endpoint and the flight software's command and parameter handlers;
`benchmarks/fuzz_scenario.py`: the scenario and spacecraft loaders) with
`FUZZ_INPUTS` inputs per class (10^5 by default; the environment variable
CUBESAT_BENCH_FUZZ_INPUTS sets another count) and reports each figure under
`fuzz_<class>_<figure>`: inputs, refused or rejected, and escaped (an exception that
left the code under test: must be 0). The tests run the same fuzzers with reduced counts.
"""

from __future__ import annotations

import importlib
import os
import time

FUZZ_INPUTS = int(os.environ.get("CUBESAT_BENCH_FUZZ_INPUTS", "100000"))
FUZZERS = ("fuzz_can", "fuzz_mavlink", "fuzz_scenario")


def run() -> dict:
    out: dict = {"fuzz_inputs_per_class": FUZZ_INPUTS}
    for name in FUZZERS:
        mod = importlib.import_module(f"benchmarks.{name}")
        t0 = time.perf_counter()
        figures = mod.run(FUZZ_INPUTS, seed=0)
        out[f"{name}_wall_s"] = time.perf_counter() - t0
        for key, value in _flat(figures).items():
            key = key.removeprefix(f"{name}_")   # a fuzzer that already names its figures
            out[f"{name}_{key}"] = value
    return out


def _flat(d: dict, prefix: str = "") -> dict:
    """{'decoder': {'inputs': 5}} -> {'decoder_inputs': 5}: results.json stays one flat table."""
    flat = {}
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flat(value, name + "_"))
        else:
            flat[name] = value
    return flat
