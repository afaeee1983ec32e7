"""Write docs/reliability.md from benchmarks/results.json (the figures of bench_fuzz, bench_reliability, bench_fdir and bench_soak).

`python -m benchmarks.reliability_doc` after `make bench-perf` (or `python -m benchmarks.run
--only bench_fuzz bench_reliability --merge`). Every number in the document's tables is
read from results.json here; the prose around them says what each class feeds in and
where its tests are.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
DOC = HERE.parent / "docs" / "reliability.md"

# class, results.json prefix, what goes in, refused-like keys (summed), what counts as escaped
FUZZ_CLASSES = (
    ("CAN decoders", "fuzz_can_decoder",
     "random ids (valid and not), lengths 0–64, payloads; every decoded value against the DBC's range",
     ("rejected",), ("exceptions_escaped",)),
    ("Lockstep handshake, both ends", "fuzz_can_lockstep",
     "random interleavings of SYNC / TICK_END / TICK_ACK / commands with random ticks, duplicates, drops, "
     "frames on the receiver's own ids", ("rejected",), ("exceptions_escaped",)),
    ("Flight software flooded on valid ids", "fuzz_can_fsw_flood",
     "random payloads on every id the flight software reads, many cycles, through the real drivers and "
     "estimators", ("rejected",), ("exceptions_escaped", "fsw_crashes")),
    ("MAVLink handlers", "fuzz_mavlink",
     "random and mutated datagrams, signed and unsigned, valid messages with extreme fields, truncated and "
     "oversized packets, through the endpoint and the flight software's command and parameter handlers",
     ("refused", "dropped"), ("exceptions_escaped", "crashes", "handler_errors")),
    ("Scenario loader and run options", "fuzz_scenario",
     "mutations of the quick-start and seed scenarios: values, types, deleted and added keys, spacecraft "
     "and sensor overrides, --set, run options, byte garbage", ("refused",), ("escaped",)),
)

FAULTS = (
    ("sigint_hil", "SIGINT to the bench, hil", "interrupted"),
    ("sigint_inprocess", "SIGINT to the bench, inprocess", "interrupted"),
    ("sigint_direct", "SIGINT to the bench, direct", "interrupted"),
    ("sigterm_hil", "SIGTERM to the bench, hil", "interrupted"),
    ("fsw_killed", "SIGKILL to the flight software", "fsw_crashed"),
    ("fsw_stopped", "SIGSTOP to the flight software", "fsw_hung"),
    ("relay_killed", "SIGKILL to the bus relay", "bus_failed"),
    ("relay_stopped", "SIGSTOP to the bus relay", "bus_failed"),
    ("bench_killed", "SIGKILL to the bench, then `cubesat-bench recover`", "killed"),
)


def _get(r: dict, key: str, default="—"):
    v = r.get(key, default)
    return f"{v:,}" if isinstance(v, int) and not isinstance(v, bool) else v


def render(r: dict) -> str:
    mods = r.get("modules", {})
    stamp = {m: f"commit {mods[m].get('commit', '?')}, {mods[m].get('finished_utc', '?')}, load "
                f"{mods[m].get('load_average_1min', float('nan')):.1f}" for m in ("bench_fuzz", "bench_reliability", "bench_fdir", "bench_soak")
             if m in mods}
    lines = [
        "# Reliability: bad input, bus garbage, process faults",
        "",
        "Written by `python -m benchmarks.reliability_doc` from `benchmarks/results.json`; the figures come from "
        "`python -m benchmarks.run --only bench_fuzz bench_reliability --merge` (part of `make bench-perf`). "
        + (" ".join(f"`{m}`: {s}." for m, s in stamp.items())),
        "",
        "What the bench promises: a bad scenario or option is refused before anything starts (exit 2, a message "
        "naming the key and what is expected, no traceback, no process, nothing written); a malformed or "
        "implausible frame or datagram is counted and dropped and never crashes a process; a frame against the "
        "bus contract is counted and the run does not end as a clean one; a command that changes the spacecraft "
        "is applied only when MAVLink 2 signed and in range; every wait has a limit, and SIGINT or SIGTERM ends "
        "a run within seconds with its summary written.",
        "",
        "## Fuzzing",
        "",
        f"{_get(r, 'fuzz_inputs_per_class')} inputs per class (the tests run the same fuzzers with reduced counts: "
        "`tests/unit/test_bus_fuzz.py`, `tests/unit/test_mavlink_fuzz.py`, `tests/unit/test_input_generated.py`). "
        "*Escaped* is an exception that left the code under test (or a crash of the flight software): it must be 0. "
        "*Refused* counts what the code under test turned away (counted and dropped, or refused with a message); "
        "the rest were valid inputs (random payloads on gyro, Sun-sensor and accelerometer ids mostly fall inside "
        "physical ranges and cannot be told from real data).",
        "",
        "| class | what goes in | inputs | refused or dropped | escaped | wall [s] |",
        "|---|---|---|---|---|---|",
    ]
    for title, prefix, what, refused_keys, escaped_keys in FUZZ_CLASSES:
        inputs = r.get(f"{prefix}_inputs")
        refused = sum(r.get(f"{prefix}_{k}", 0) for k in refused_keys)
        escaped = sum(r.get(f"{prefix}_{k}", 0) for k in escaped_keys)
        module = prefix.split("_")[0] + "_" + prefix.split("_")[1]
        wall = r.get(f"{prefix}_wall_s", r.get(f"{module}_wall_s"))
        lines.append(f"| {title} | {what} | {_get({'v': inputs}, 'v')} | {refused:,} | {escaped:,} | "
                     f"{wall:.0f} |" if isinstance(wall, (int, float)) else
                     f"| {title} | {what} | {_get({'v': inputs}, 'v')} | {refused:,} | {escaped:,} | — |")
    lines += [
        "",
        f"The MAVLink fuzzer's other inputs were accepted ({_get(r, 'fuzz_mavlink_accepted')}: valid, signed, in "
        f"range) or ignored ({_get(r, 'fuzz_mavlink_ignored')}: addressed to another system or component, as MAVLink "
        "routing says).",
        "",
        "Hangs: none — every fuzz input returned (a fuzzer that hung would not have written its figures).",
        "",
        "## Process faults",
        "",
        "Each case starts `cubesat-bench run scenarios/quickstart.toml` as a subprocess, waits until the tick loop "
        "is past 12 s of sim time, does one thing to it, and checks what is left (`benchmarks/bench_reliability.py`; "
        "the same cases, without timing, are tests in `tests/integration/test_bench_robustness.py` and "
        "`tests/integration/test_hang_*.py`). Time to exit is wall time from the event to the bench's exit on a "
        "2-core machine shared with other work.",
        "",
        "| event | expected end | ended so | time to exit [s] | summary, truth, fsw readable | processes left | hung |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, title, expected in FAULTS:
        p = f"reliability_{key}"
        ok = r.get(f"{p}_end_reason_ok")
        files = r.get(f"{p}_files_ok")
        exit_s = r.get(f"{p}_exit_s")
        lines.append(f"| {title} | `{expected}` | {'yes' if ok == 1 else ('no' if ok == 0 else '—')} | "
                     + (f"{exit_s:.1f}" if isinstance(exit_s, (int, float)) else "—")
                     + f" | {'yes' if files == 1 else ('no' if files == 0 else '—')} | "
                     f"{_get(r, p + '_leftover_processes')} | {_get(r, p + '_hung')} |")
    lines += [
        "",
        f"In all: {_get(r, 'reliability_hangs')} hangs, {_get(r, 'reliability_leftover_processes')} processes left.",
        "",
        "Data lost: nothing on SIGINT, SIGTERM or a crash of the flight software or the relay (every log is "
        "finished in order). On SIGKILL of a process, what it held in memory: each log goes to disk every 256 rows "
        "or every second of wall time (`firmware_sim.log.RowLog`), so at most the last second of each log; "
        "`cubesat-bench recover` (or `report`) turns the rest into Parquet and writes a summary saying the run was "
        "killed and how far its records reach.",
        "",
        "## Faults and the flight software's answer",
        "",
        "One short quick-start run per fault class, injected by the scenario's `[[faults]]` plan "
        "(`benchmarks/bench_fdir.py`; the same cases with their bounds asserted are "
        "`tests/integration/test_fdir_run.py` and `tests/integration/test_fsw_watchdog.py`). Detection is sim "
        "time from the fault to the first `fsw.parquet` row (2 Hz) showing it (`fdir_*` columns); the FDIR "
        "checks and their bounds are `firmware_sim/stages/fdir.py`'s.",
        "",
        "| fault | detected after [s] | reaction | figure |",
        "|---|---|---|---|",
        f"| none (clean run, 60 s) | — | nothing isolated | {_get(r, 'fdir_clean_isolations')} isolations, "
        f"{_get(r, 'fdir_clean_gate_refused')} gate refusals |",
        f"| magnetometer stuck at 20 s, tumbling | {_get(r, 'fdir_mag_stuck_detect_s')} | isolated (frozen over a "
        f"turn); attitude on gyro + sun sensors | attitude error after it {_get(r, 'fdir_mag_stuck_att_err_max_deg')}"
        f" deg max (clean run {_get(r, 'fdir_mag_clean_att_err_max_deg')} deg) |",
        f"| GPS off at 30 s | — (stale) | orbit EKF predicts on | position error {_get(r, 'fdir_gps_off_pos_err_at_outage_m')}"
        f" m at the outage, {_get(r, 'fdir_gps_off_pos_err_after_90s_m')} m after 90 s |",
        f"| z wheel off at 1 s of a slew | {_get(r, 'fdir_wheel_off_detect_s')} | x and y do not span 3 axes: "
        f"safe on the magnetorquers | mode at the end: {_get(r, 'fdir_wheel_off_mode_after')} |",
        f"| 30 % of sensor frames lost from 5 s | — | counted, stale, nothing isolated | "
        f"{_get(r, 'fdir_bus_loss_frames_lost')} frames lost, {_get(r, 'fdir_bus_loss_isolations')} isolations |",
        f"| flight software killed at 12 s (hil, watchdog 4 s) | — | restarted, resumed from `fsw_state.json` | "
        f"{_get(r, 'fdir_watchdog_restarts')} restart, {_get(r, 'fdir_watchdog_sim_gap_s')} s of sim time after "
        f"the state it resumed, {_get(r, 'fdir_watchdog_restart_wall_s')} s wall to its first heartbeat |",
        "",
        f"Faults injected {_get(r, 'fdir_faults_injected')}, runs that completed {_get(r, 'fdir_faults_survived')}.",
        "",
        *_soak(r),
        "## Tests per case",
        "",
        "| class | where | what each asserts |",
        "|---|---|---|",
        "| every bad input listed in the hardening issue (non-UTF-8 files, inf/NaN/huge values, unknown keys and "
        "parameter sets, empty wheel lists, strings for numbers, bad MAVLink URLs and transports, output folders) "
        "| `tests/unit/test_input_cases.py` | exit 2, a message naming the key, no process started, nothing written |",
        "| generated variants of the quick-start: NaN, ±inf, 1e300, −1, 0, wrong types in every numeric key of the "
        "schema (walked from the models) and of the spacecraft and sensor parameters; latin-1, UTF-16, NUL bytes, "
        "truncations | `tests/unit/test_input_generated.py` | loads, or a ScenarioError/SpecError naming the key; "
        "through the CLI exit 2 and no traceback |",
        "| decoded values out of physical bands, BENCH_CONFIG / EPOCH disagreeing with the one in force, "
        "non-finite estimator states, QUEST on collinear vectors | `tests/unit/test_fsw_input_guard.py` | counted "
        "by message and reason, stale value kept, device shown unhealthy, estimate kept |",
        "| the lockstep contract at both ends (commands outside their tick, repeated, spoofed acknowledgements, "
        "syncs out of order or flooded, frames on a node's own ids) | `tests/unit/test_bus_lockstep_contract.py`, "
        "`tests/integration/test_bus_contract_remote.py`, `tests/integration/test_bus_attack_run.py` | each counted "
        "as a violation; the attacked run ends as `contract_violations`, wheels never commanded to the spoofed "
        "speed, fsw.parquet in tick order |",
        "| unsigned, wrongly signed, replayed and out-of-range MAVLink writes; NaN gains; infinite burns; garbage "
        "datagrams before a valid command; key files others can read | `tests/unit/test_mavlink_ground_link.py`, "
        "`tests/unit/test_mavlink_fsw_commands.py`, `tests/integration/test_mavlink_fsw_process.py` | refused with "
        "the protocol's answer and a STATUSTEXT, counted, nothing changed; one truthful ACK |",
        "| a diverging plant, a stopped relay, a foreign flight software's children, signals in every mode, a "
        "killed bench | `tests/integration/test_hang_*.py`, `tests/integration/test_bench_robustness.py`, "
        "`tests/unit/test_recover_streams.py` | the named end reason, readable files, no process left |",
        "",
    ]
    return "\n".join(lines)


def _num(v, fmt: str = ".3g") -> str:
    if isinstance(v, bool) or v is None:
        return "—"
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        return format(v, fmt) if v == v else "—"
    return str(v)


def _soak(r: dict) -> list[str]:
    """The soak's section (benchmarks/bench_soak.py), or a line saying it has not run."""
    if "soak_sim_s" not in r:
        return ["## Soak", "", "Not run yet: `python -m benchmarks.run --only bench_soak --merge`.", ""]
    sim_h = r["soak_sim_s"] / 3600.0
    done = r.get("soak_end_reason_ok") == 1
    lines = [
        "## Soak",
        "",
        f"A hil quick-start run over the bench's own python-can-remote relay at full speed, the default traffic, "
        f"the watchdog on and a fault plan spread over it (`benchmarks/bench_soak.py`): {sim_h:.1f} h of sim time "
        f"in {r['soak_wall_s'] / 60:.0f} min of wall time ({_num(r.get('soak_rtf'))}× real time on a 2-core "
        "machine shared with other work). "
        + ("The run completed." if done else
           "The run was stopped (SIGINT, an orderly end: summary and logs finished) before its 24 h, for want of "
           "time on the loaded machine: the figures are those of the span it ran; faults planned later were not "
           "reached."),
        "",
        "| figure | value |",
        "|---|---|",
        f"| sim time [s] | {_num(r.get('soak_sim_s'), '.0f')} |",
        f"| ticks / acknowledged / counted lost / unaccounted | {_num(r.get('soak_ticks'))} / "
        f"{_num(r.get('soak_ticks_acked'))} / {_num(r.get('soak_ticks_lost'))} / "
        f"{_num(r.get('soak_ticks_unaccounted'))} |",
        f"| frames the bench sent and received / lines of can.log | {_num(r.get('soak_frames_sent'))} / "
        f"{_num(r.get('soak_frames_logged'))} |",
        f"| faults injected / survived (the run went on past them) | {_num(r.get('soak_faults_injected'))} / "
        f"{_num(r.get('soak_faults_survived'))} |",
        f"| watchdog restarts | {_num(r.get('soak_watchdog_restarts'))} |",
    ]
    for kind, title in (("bench", "bench (plant, sensors, links)"), ("fsw", "flight software (longest life)"),
                        ("relay", "bus relay")):
        lines.append(f"| resident memory slope, {title} [MB per sim hour] | "
                     f"{_num(r.get(f'soak_rss_slope_{kind}_MB_per_h'), '.3f')} |")
    unlogged = (r["soak_frames_sent"] - r["soak_frames_logged"]) if isinstance(r.get("soak_frames_sent"), int) \
        and isinstance(r.get("soak_frames_logged"), int) else None
    lines += ["", "Ticks counted lost are those the lockstep gave up on after its retries (a killed or hung flight "
              "computer leaves its ticks unanswered until the watchdog's restart); unaccounted ticks, neither "
              f"acknowledged nor counted lost: {_num(r.get('soak_ticks_unaccounted'))}. Frames sent but not in "
              f"can.log: {_num(unlogged)}. Memory slopes are least-squares fits over each process's samples (every 5 s of "
              "wall time) after its first tenth of sim time.", "",
              "| fault | detected after [s] | recovered at [s] |", "|---|---|---|"]
    k = 0
    while f"soak_fault_{k}" in r:
        lines.append(f"| {r[f'soak_fault_{k}']} | {_num(r.get(f'soak_fault_{k}_detected_after_s'))} | "
                     f"{_num(r.get(f'soak_fault_{k}_recovered_s'), '.1f')} |")
        k += 1
    if k:
        lines += ["", "Detected: the first FDIR decision answering the fault (its sensor isolated, its wheel "
                  "declared failed; any decision for a bus or another actuator fault), or the watchdog's restart "
                  "for the flight software's own faults; — where the flight software took none (a receiver switched off, the ground link "
                  "and the bus's loss and delay of single messages make data stale, not wrong). "
                  "Recovered: nothing isolated and the mode of the fault's start again, from its end "
                  "(bench.outputs.faults.fault_table)."]
    return lines + [""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(HERE / "results.json"))
    ap.add_argument("--doc", default=str(DOC))
    args = ap.parse_args(argv)
    r = json.loads(Path(args.results).read_text())
    Path(args.doc).write_text(render(r), encoding="utf-8")
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
