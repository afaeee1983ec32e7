"""Every speed figure README.md and docs/ quote is a measured one (benchmarks/results.json).

Reference: benchmarks/results.json, written by `make bench-perf` (benchmarks/run.py).
Each quoted figure is registered below with the results key it comes from and how it
was rounded; the sweep at the end finds every number with a speed unit (µs, ms,
ticks/s, frames/s, minutes, hours) in README.md and docs/*.md and fails on one that
is not registered, so a figure typed into the docs without a measurement cannot
stay. docs/validation.md is generated from a validation run and checked by
tests/regression/test_seed_rows.py; docs/reliability.md by its own generator.
"""
import json
import math
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
RESULTS = json.loads((REPO / "benchmarks" / "results.json").read_text())

# "about X": within a quarter of the measured value (one run on a shared machine,
# quoted to one figure); "2sf": the measured value rounded to two significant figures.
ABOUT, SIG2, ROUND1 = "about", "2sf", "0.1"


def _r(key):
    return lambda d: float(d[key])


# (file, the quoted text, the number in it, how it is rounded, the measured value)
FIGURES = [
    ("README.md", "Phase II takes about 6 minutes", 6.0, ABOUT, lambda d: d["seed000_phase2_wall_s"] / 60.0),
    ("README.md", "its 25-day Phase I about one", 1.0, ABOUT, lambda d: d["seed000_phase1_wall_s"] / 60.0),
    ("README.md", "its 25-day Phase I", 25.0, ABOUT, _r("seed000_phase1_sim_days")),
    ("docs/scenarios.md", "about 6 µs a tick", 6.0, ABOUT, _r("seed000_phase2_express_tick_us")),
    ("docs/scenarios.md", "Phase II runs in about 6 minutes", 6.0, ABOUT,
     lambda d: d["seed000_phase2_wall_s"] / 60.0),
    ("docs/scenarios.md", "(57.5 days in about 6 minutes", 57.5, ROUND1, _r("seed000_phase2_sim_days")),
    ("docs/scenarios.md", "57.5 days in about 6 minutes", 6.0, ABOUT, lambda d: d["seed000_phase2_wall_s"] / 60.0),
    ("docs/interface.md", "| python-can-remote server | 540 |", 540.0, SIG2, _r("lockstep_tps_remote")),
    ("docs/interface.md", "| python-can-remote server | 540 | 1100 |", 1100.0, SIG2, _r("lockstep_tps_remote_fd")),
    ("docs/interface.md", "| 540 | 1100 | 1100 µs |", 1100.0, SIG2, _r("lockstep_remote_server_cpu_us_per_tick")),
    ("docs/interface.md", "| 1100 µs | 24 000 |", 24000.0, SIG2, _r("can_fps_remote")),
    ("docs/interface.md", "| `protocols.can_hub` | 2100 |", 2100.0, SIG2, _r("lockstep_tps_hub")),
    ("docs/interface.md", "| `protocols.can_hub` | 2100 | 2800 |", 2800.0, SIG2, _r("lockstep_tps_hub_fd")),
    ("docs/interface.md", "| 2100 | 2800 | 140 µs |", 140.0, SIG2, _r("lockstep_hub_server_cpu_us_per_tick")),
    ("docs/interface.md", "| 140 µs | 170 000 |", 170000.0, SIG2, _r("can_fps_hub")),
    ("docs/interface.md", "two Python threads (eight times\nthe hub's CPU per tick", 8.0, ABOUT,
     lambda d: d["lockstep_remote_server_cpu_us_per_tick"] / d["lockstep_hub_server_cpu_us_per_tick"]),
    ("docs/interface.md", "about 2 µs per frame each way", 2.0, ABOUT, _r("codec_encode_us_per_frame")),
    ("docs/interface.md", "about 2 µs per frame each way", 2.0, ABOUT, _r("codec_decode_us_per_frame")),
    ("docs/interface.md", "about 4 µs to encode", 4.0, ABOUT, _r("cantools_encode_us_per_frame")),
    ("docs/interface.md", "3 µs to decode", 3.0, ABOUT, _r("cantools_decode_us_per_frame")),
]

# numbers with a time unit that are settings, not measurements
NOT_MEASURED = [
    ("docs/interface.md", "16\\|32 ms"),    # a DBC field's bit position and unit
    ("docs/interface.md", "(default 100 ms"),  # a configured timeout
]

_SPEED = re.compile(r"\d[\d.,  ]*\s?(?:µs|ms|ticks/s|frames/s|minutes?|hours?)\b")


def _agrees(quoted: float, how: str, measured: float) -> bool:
    if how == ABOUT:
        return abs(quoted - measured) <= 0.25 * abs(measured)
    if how == SIG2:
        unit = 10.0 ** (math.floor(math.log10(abs(measured))) - 1)
        return abs(quoted - measured) <= 0.5 * unit + 1e-9
    if how == ROUND1:
        return abs(quoted - measured) <= 0.05 + 1e-9
    raise ValueError(how)


@pytest.mark.parametrize("path,text,quoted,how,measure", FIGURES, ids=[f"{f[0]}:{f[1][:40]}" for f in FIGURES])
def test_quoted_figure_is_the_measured_one(path, text, quoted, how, measure):
    doc = (REPO / path).read_text()
    assert text in doc, f"{path} no longer says {text!r}: update FIGURES with the figure it quotes now"
    measured = measure(RESULTS)
    assert _agrees(quoted, how, measured), (
        f"{path} quotes {quoted:g} ({text!r}) but benchmarks/results.json gives {measured:.4g} ({how})")


def _covered(path: str, doc: str, start: int, end: int) -> bool:
    for p, text in [(f[0], f[1]) for f in FIGURES] + NOT_MEASURED:
        if p != path:
            continue
        for m in re.finditer(re.escape(text), doc):
            if m.start() <= start and end <= m.end() or (start <= m.start() < end) or (m.start() <= start < m.end()):
                return True
    return False


def test_every_speed_figure_in_the_docs_is_registered():
    docs = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    loose = []
    for f in docs:
        if f.name in ("validation.md", "reliability.md"):
            continue
        rel = str(f.relative_to(REPO))
        doc = f.read_text()
        for m in _SPEED.finditer(doc):
            if not _covered(rel, doc, m.start(), m.end()):
                line = doc.count("\n", 0, m.start()) + 1
                loose.append(f"{rel}:{line}: {m.group(0)!r}")
    assert not loose, ("speed figures with no measurement behind them (register each in FIGURES with its "
                       "benchmarks/results.json key, or in NOT_MEASURED if it is a setting):\n" + "\n".join(loose))


def test_the_rounding_rules_can_fail():
    # python-can-remote's old quote (800–950 ticks/s) against the measured 544
    assert not _agrees(800.0, SIG2, RESULTS["lockstep_tps_remote"])
    # the old "about 13 minutes" for Phase II against the measured wall time
    assert not _agrees(13.0, ABOUT, RESULTS["seed000_phase2_wall_s"] / 60.0)
