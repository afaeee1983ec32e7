"""Speed figures of whole runs: the quickstart's real-time factor in each mode, where a
tick's time goes, and the tick-deadline jitter of real-time pacing.

`run()` flies the quickstart for 300 s of sim in hil (the default: python-can-remote
protocol over loopback, protocols.can_hub relay, plant frames CAN FD packed and the
flight software's answers packed like them), inprocess and direct; the real-time factor
is the tick loop's (start-up excluded, as summary.json reports it). The per-tick split
is the bench's own `tick_profile_us` (truth + truth log, sensors, link, commands + plant
step); the flight-software cycle (with its log) is timed in the direct run, and the hil
lockstep round trip is the hil link time minus that cycle and the encoding of the tick's
frames (so it holds the relay, both processes' frame handling and context switches, and
the candump log writes that do not overlap). Then hil at `--realtime 1` for 20 s at
tick_hz 10 and 100: p99 of each tick's SYNC lateness against its absolute deadline t0 +
k dt. Side by side: python-can-remote's own server with classic frames (what the bench
used before), and the hub with classic frames. Figures are the best of two interleaved
runs (other load on a shared machine only ever slows a run down).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

SIM_S = 300.0
RT_SIM_S = 20.0
REPEATS = 2


def _run(out: Path, mode: str, duration_s: float, *extra: str, **options) -> dict:
    from bench.run.runner import RunOptions, run_scenario
    from bench.scenario import REPO_ROOT, load_scenario
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml", ["output.plots=false", *extra])
    s = run_scenario(scn, RunOptions(out_dir=out, mode=mode, duration_s=duration_s, quiet=True, report=False,
                                     **options))
    if s["end_reason"] != "completed":
        raise RuntimeError(f"{mode} run ended {s['end_reason']}: {s['end_detail']}")
    return s


def _encode_us() -> float:
    """Codec encoding (compiled packers) of one tick's sample frames (the quickstart's 10 at a GPS tick)."""
    from bench.run.build import build_plant, build_sensors, spacecraft_of
    from bench.scenario import REPO_ROOT, load_scenario
    from protocols.can_codec import CanCodec
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml")
    spec = spacecraft_of(scn)
    plant, suite, codec = build_plant(scn, spec), build_sensors(scn, spec), CanCodec()
    samples = suite.step(plant.truth())
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        [codec.encode(name, raw) for name, raw in samples]
    return (time.perf_counter() - t0) / n * 1e6


def run() -> dict:
    fig: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
        tmp = Path(tmp)
        # best of REPEATS, interleaved: on a shared machine the other load comes and goes
        variants = {"hil": ("hil", {}), "inprocess": ("inprocess", {}), "direct": ("direct", {}),
                    "hil_can_remote_classic": ("hil", {"server_impl": "can_remote", "fd_pack": False}),
                    "hil_classic_frames": ("hil", {"fd_pack": False})}
        runs: dict = {}
        for rep in range(REPEATS):
            for name, (mode, options) in variants.items():
                s = _run(tmp / f"{name}{rep}", mode, SIM_S, **options)
                if name not in runs or s["realtime_factor"] > runs[name]["realtime_factor"]:
                    runs[name] = s
        for name, s in runs.items():
            fig[f"quickstart_{name}_rtf"] = s["realtime_factor"]
        for mode in ("hil", "inprocess", "direct"):
            fig[f"quickstart_{mode}_startup_s"] = runs[mode]["startup_wall_s"]
        for phase, us in runs["hil"]["tick_profile_us"].items():
            fig[f"hil_tick_{phase}"] = us
        cycle = runs["direct"]["tick_profile_us"]["fsw_cycle_us"]
        fig["fsw_cycle_us"] = cycle
        fig["tick_encode_us"] = _encode_us()
        fig["hil_lockstep_round_trip_us"] = runs["hil"]["tick_profile_us"]["link_us"] - cycle - fig["tick_encode_us"]
        for hz in (10, 100):
            s = _run(tmp / f"rt{hz}", "hil", RT_SIM_S, f"run.tick_hz={hz}.0", realtime=1.0)
            fig[f"realtime_jitter_p99_ms_{hz}hz"] = s["realtime"]["tick_jitter_p99_ms"]
            fig[f"realtime_jitter_p50_ms_{hz}hz"] = s["realtime"]["tick_jitter_p50_ms"]
            fig[f"realtime_achieved_factor_{hz}hz"] = s["realtime"]["achieved_factor"]
            fig[f"realtime_missed_ticks_{hz}hz"] = s["missed_ticks"]
    return fig


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=1))
