"""Speed figures of whole runs: the quickstart's real-time factor in each mode, where a
tick's time goes, and the tick-deadline jitter of real-time pacing.

`run()` flies the quickstart for 300 s of sim in hil (the default: python-can-remote
protocol over loopback, protocols.can_hub relay, plant frames CAN FD packed), inprocess
and direct; the real-time factor is the tick loop's (start-up excluded, as summary.json
reports it). The per-tick split is the bench's own `tick_profile_us` (truth + truth log,
sensors, link, commands + plant step); the flight-software cycle is the direct run's
link time with the candump log off, and the hil lockstep round trip is the hil link
time minus that cycle and the encoding of the tick's frames. Then hil at `--realtime 1`
for 20 s at tick_hz 10 and 100: p99 of each tick's SYNC lateness against its absolute
deadline t0 + k dt. Python-can-remote's own server is measured side by side with the hub.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

SIM_S = 300.0
RT_SIM_S = 20.0


def _run(out: Path, mode: str, duration_s: float, *extra: str, **options) -> dict:
    from bench.runner import RunOptions, run_scenario
    from bench.scenario import REPO_ROOT, load_scenario
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml", ["output.plots=false", *extra])
    s = run_scenario(scn, RunOptions(out_dir=out, mode=mode, duration_s=duration_s, quiet=True, report=False,
                                     **options))
    if s["end_reason"] != "completed":
        raise RuntimeError(f"{mode} run ended {s['end_reason']}: {s['end_detail']}")
    return s


def _encode_us() -> float:
    """cantools encoding of one tick's sample frames (the quickstart's 10 at a GPS tick)."""
    from bench.build import build_plant, build_sensors, spacecraft_of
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
        runs = {mode: _run(tmp / mode, mode, SIM_S) for mode in ("hil", "inprocess", "direct")}
        for mode, s in runs.items():
            fig[f"quickstart_{mode}_rtf"] = s["realtime_factor"]
            fig[f"quickstart_{mode}_startup_s"] = s["startup_wall_s"]
        fig["quickstart_hil_can_remote_rtf"] = _run(tmp / "hil_cr", "hil", SIM_S,
                                                    server_impl="can_remote")["realtime_factor"]
        fig["quickstart_hil_classic_frames_rtf"] = _run(tmp / "hil_classic", "hil", SIM_S,
                                                        fd_pack=False)["realtime_factor"]
        for phase, us in runs["hil"]["tick_profile_us"].items():
            fig[f"hil_tick_{phase}"] = us
        cycle = _run(tmp / "direct_nolog", "direct", SIM_S, "output.can_log=false")["tick_profile_us"]["link_us"]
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
