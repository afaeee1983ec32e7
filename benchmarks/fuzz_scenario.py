"""Fuzzing the scenario loader: random mutations of the quick-start and the seed
scenarios, every input either accepted or refused with a ScenarioError / SpecError.

`run(n_inputs, seed)` draws each input from one mutation class: `value` (a leaf of the
table replaced by a bad or odd value: NaN, ±inf, ±1e300, 0, -1, tiny, random
magnitudes, huge integers), `type` (a leaf replaced by a string, list, table, boolean
or date), `delete` (a key removed at any depth), `add` (a key added: a schema name in
the wrong place or garbage), `spacecraft` (a spacecraft spec key through
`spacecraft.overrides`), `sensor` (a sensor parameter through
`sensors.<device>.overrides`), `set` (a random `--set path=value`), `options` (random
run options: --duration, --realtime, --transport, --fsw, --out, checked by
`bench.run.options.check_options`, which writes nothing) and `bytes` (the file's bytes
flipped, inserted, cut, re-encoded or salted with NUL). An input is accepted when it
loads and its parts build (`bench.scenario.check_parts`); refused when it raises
ScenarioError, SpecError, RunOptionsError or OutDirError; anything else escaped, which
must never happen (`escaped` is 0, the first few are kept in `escaped_examples`).

    python -m benchmarks.fuzz_scenario --n 100000
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import random
import sys
import tempfile
import time
import tomllib
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from bench.run.options import RunOptions, RunOptionsError, check_options  # noqa: E402
from bench.run.outdir import OutDirError  # noqa: E402
from bench.scenario import (  # noqa: E402
    REPO_ROOT,
    ScenarioError,
    check_parts,
    load_scenario,
    schema_key_paths,
    validate_scenario,
)
from bench.scenario import variants  # noqa: E402
from plant.spacecraft import SpecError  # noqa: E402

SCENARIO_DIR = REPO_ROOT / "scenarios"
CLASSES = ("value", "type", "delete", "add", "spacecraft", "sensor", "set", "options", "bytes")
REFUSED = (ScenarioError, SpecError, RunOptionsError, OutDirError)
ODD_NUMBERS = (math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, -1.0, 1e-300, 5e-324, 2**63, 2**70,
               -(2**63), 10**400, 10**5000)
WORDS = ("4", "", " ", "..", "../../etc", "/abs/path", "a/b", "nan", "inf", "true", "udp:garbage",
         "udp:127.0.0.1:99999", "remote", "bogus", "{can}", "{nope}", "'unclosed", "\x00", "é", "x" * 300)


def _seed_corpus() -> list[tuple[Path, str, dict, dict]]:
    """(file, text, table, its spacecraft table) of the quick-start and each seed scenario."""
    corpus = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        text = path.read_text(encoding="utf-8")
        raw = tomllib.loads(text)
        if "campaign" in raw:   # a campaign file (bench.campaign) beside the scenarios, not a scenario
            continue
        spec = tomllib.loads((REPO_ROOT / raw["spacecraft"]["file"]).read_text(encoding="utf-8"))
        corpus.append((path, text, raw, spec))
    return corpus


def _leaves(node, prefix=()):
    """Every path of a raw table (tables and lists too, not only numbers)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _leaves(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield prefix + (i,)
            yield from _leaves(v, prefix + (i,))


def _number(rng: random.Random):
    if rng.random() < 0.5:
        return rng.choice(ODD_NUMBERS)
    magnitude = 10.0 ** rng.uniform(-20, 20)
    return rng.choice((1.0, -1.0)) * magnitude if rng.random() < 0.8 else int(magnitude) * rng.choice((1, -1))


def _other(rng: random.Random):
    return rng.choice((rng.choice(WORDS), [], [_number(rng)], [[1.0, 2.0]], [1.0, "x", None and 0],
                       {"x": _number(rng)}, {}, True, False, datetime(2025, 3, 20, tzinfo=timezone.utc),
                       [_number(rng) for _ in range(rng.choice((2, 3, 4, 7)))]))


def _text(value) -> str:
    """The fuzzer's own record of an input (an integer past 4300 digits has no str())."""
    try:
        return json.dumps(value, default=str)
    except ValueError:
        return "(holds an integer too long to print)"


def _value(rng):
    return _number(rng) if rng.random() < 0.6 else _other(rng)


def _mutate(rng: random.Random, kind: str, raw: dict, spec: dict):
    """(raw table, --set overrides, run options or None) of one input."""
    raw = copy.deepcopy(raw)
    overrides: list[str] = []
    options = None
    leaves = list(_leaves(raw))
    if kind in ("value", "type"):
        path = rng.choice([p for p in leaves if not isinstance(variants.get(raw, p), dict)] or leaves)
        raw = variants.with_value(raw, path, _number(rng) if kind == "value" else _other(rng))
    elif kind == "delete":
        path = rng.choice(leaves)
        parent = variants.get(raw, path[:-1])
        del parent[path[-1]]
    elif kind == "add":
        tables = [()] + [p for p in leaves if isinstance(variants.get(raw, p), dict)]
        where = rng.choice(tables)
        name = rng.choice([k.rsplit(".", 1)[-1] for k in schema_key_paths()] + ["x", "", " ", "é", "a.b"])
        variants.get(raw, where)[name] = _value(rng)
    elif kind == "spacecraft":
        path = rng.choice(list(_leaves(spec)))
        raw = variants.with_spacecraft_value(raw, spec, path, _value(rng))
    elif kind == "sensor":
        keys = variants.sensor_numeric_keys()
        device = rng.choice(sorted(keys))
        key = rng.choice(keys[device] + ["x", "normals_body", "outages_s", "q_sensor_body", "misalignment_matrix"])
        raw = variants.with_value(raw, ("sensors", device, "overrides", key), _value(rng))
    elif kind == "set":
        path = rng.choice(schema_key_paths()).replace(".N.", f".{rng.choice((0, 1, 5))}.")
        text = rng.choice(("nan", "inf", "-inf", "1e300", "-1", "0", "\"4\"", "[1, 2]", "{x = 1}", "true",
                           "", "garbage", "[[[", "1979-05-27", _text(_number(rng))))
        overrides.append(f"{path}={text}" if rng.random() < 0.95 else path)
    elif kind == "options":
        options = dict(duration_s=rng.choice((None, _number(rng) if isinstance(_number(rng), float) else 1.0)),
                       realtime=rng.choice((None, 1.0, math.inf, math.nan, -1.0, 1e300, 0.0)),
                       transport=rng.choice((None, "auto", "remote", "virtual", "bogus", "", "socketcan:vcan0")),
                       fsw_command=rng.choice((None, "", " ", "{nope}", "'x", "no-such-program {can}",
                                               f"{sys.executable} -c pass {{can}}")),
                       mode=rng.choice((None, "hil", "inprocess", "direct")),
                       out_dir=rng.choice(("", "\x00x", "/proc/x/y", str(SCENARIO_DIR / "quickstart.toml"),
                                           str(REPO_ROOT), "/nonexistent_root_dir/run")),
                       overwrite=rng.random() < 0.5)
    return raw, overrides, options


def _mutate_bytes(rng: random.Random, text: str) -> bytes:
    data = bytearray(text.encode("utf-8"))
    op = rng.randrange(7)
    if op == 0:
        for _ in range(rng.randint(1, 8)):
            data[rng.randrange(len(data))] = rng.randrange(256)
    elif op == 1:
        at = rng.randrange(len(data))
        data[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    elif op == 2:
        data = data[:rng.randrange(len(data))]
    elif op == 3:
        return text.encode(rng.choice(("utf-16", "utf-16-le", "utf-32", "latin-1", "cp1252")), errors="replace")
    elif op == 4:
        at = rng.randrange(len(data))
        data[at:at] = b"\x00"
    elif op == 5:
        a, b = sorted(rng.randrange(len(data)) for _ in range(2))
        data[b:b] = data[a:b]  # a duplicated run of lines: duplicate keys and tables
    else:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, 2000)))
    return bytes(data)


def run(n_inputs: int, seed: int = 0) -> dict:
    """Fuzz the loader with ``n_inputs`` inputs; figures per class and in total."""
    rng = random.Random(seed)
    corpus = _seed_corpus()
    per_class = {k: {"inputs": 0, "refused": 0, "accepted": 0, "escaped": 0} for k in CLASSES}
    examples: list[dict] = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "fuzz.toml"
        for _ in range(n_inputs):
            path, text, raw, spec = rng.choice(corpus)
            kind = rng.choice(CLASSES)
            counts = per_class[kind]
            counts["inputs"] += 1
            described = kind
            try:
                if kind == "bytes":
                    data = _mutate_bytes(rng, text)
                    described = f"bytes {data[:80]!r}"
                    work.write_bytes(data)
                    # the spacecraft file is found beside the scenario, else from the repository root
                    scn = load_scenario(work)
                    check_parts(scn)
                else:
                    table, overrides, options = _mutate(rng, kind, raw, spec)
                    described = f"{kind} {path.name} {overrides} {_text(options)} {_text(table)[:300]}"
                    scn = validate_scenario(table, overrides, source=path.name, scenario_dir=SCENARIO_DIR)
                    if options is not None:
                        check_options(scn, RunOptions(**options))
                    else:
                        check_parts(scn)
                counts["accepted"] += 1
            except REFUSED:
                counts["refused"] += 1
            except Exception as err:  # noqa: BLE001 - what this benchmark exists to find
                counts["escaped"] += 1
                if len(examples) < 20:
                    examples.append({"error": f"{type(err).__name__}: {err}"[:400], "input": described[:600]})
    wall = time.perf_counter() - t0
    total = {k: sum(c[k] for c in per_class.values()) for k in ("inputs", "refused", "accepted", "escaped")}
    return {"fuzz_scenario_inputs": total["inputs"], "fuzz_scenario_refused": total["refused"],
            "fuzz_scenario_accepted": total["accepted"], "fuzz_scenario_escaped": total["escaped"],
            "fuzz_scenario_inputs_per_s": total["inputs"] / wall if wall > 0 else 0.0,
            "fuzz_scenario_wall_s": wall, "fuzz_scenario_seed": seed,
            "fuzz_scenario_by_class": per_class, "fuzz_scenario_escaped_examples": examples}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="number of inputs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="write the figures here as JSON")
    args = ap.parse_args(argv)
    figures = run(args.n, args.seed)
    text = json.dumps(figures, indent=1)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)
    return 1 if figures["fuzz_scenario_escaped"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
