"""A fault plan in a short quick-start run: the same in hil, inprocess and direct, and
visible in what the flight software received.

References: the design's bit-identity of flight-software outputs between the three run
modes (a plan must keep it: the fault layer sits where all three pass, its draws come
from the run seed); the fault definitions of docs/scenarios.md ([[faults]]); the
binomial distribution for the frames a 50 % loss keeps (bound at 4.5 σ).
"""

from __future__ import annotations

from pathlib import Path

import can
import pandas as pd
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario, toml_literal
from protocols.can_codec import CanCodec

QUICKSTART = Path(__file__).resolve().parents[2] / "scenarios" / "quickstart.toml"
DURATION_S = 12.0
PLAN = [
    {"unit": "mag", "type": "stuck", "start_s": 3.0, "end_s": 8.0},
    {"unit": "bus", "type": "loss", "start_s": 1.0, "parameters": {"rate": 0.5, "messages": ["CSS_A"]}},
    {"unit": "bus", "type": "bit_flip", "start_s": 2.0, "parameters": {"rate": 0.2, "messages": ["GYRO"]}},
    {"unit": "bus", "type": "delay", "start_s": 4.0, "end_s": 9.0, "parameters": {"delay_s": 0.3,
                                                                                 "messages": ["TACH_0"]}},
    {"unit": "imu", "type": "intermittent", "start_s": 6.0, "parameters": {"probability": 0.3}},
    {"unit": "wheel_drive", "type": "off", "start_s": 2.0, "parameters": {"wheel": 1}},
    {"unit": "mtq_driver", "type": "reversed", "start_s": 5.0, "parameters": {"axes": [0]}},
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    scn = load_scenario(QUICKSTART, [f"faults={toml_literal(PLAN)}"])
    out = {}
    for mode in ("hil", "inprocess", "direct"):
        out[mode] = tmp_path_factory.mktemp(f"faults_{mode}")
        run_scenario(scn, RunOptions(out_dir=out[mode], mode=mode, duration_s=DURATION_S, quiet=True, report=False))
    return out


def _frames(out: Path, name: str) -> list[tuple[float, dict]]:
    """(sim time, signals) of every `name` frame in can.log. Its stamps are scenario epoch
    + sim time, and the first frame goes out at sim time 0 (bench.outputs.records)."""
    codec = CanCodec()
    got = []
    t0 = None
    for msg in can.CanutilsLogReader(str(out / "can.log")):
        t0 = msg.timestamp if t0 is None else t0
        d = codec.decode(msg)
        if d is not None and d.name == name:
            got.append((round(msg.timestamp - t0, 6), dict(d.signals)))
    return got


def test_three_modes_identical_with_a_fault_plan(runs):
    """fsw.parquet and truth.parquet byte for byte, faults.parquet row for row."""
    ref = runs["direct"]
    for mode in ("hil", "inprocess"):
        for table in ("fsw.parquet", "truth.parquet"):
            assert (runs[mode] / table).read_bytes() == (ref / table).read_bytes(), (mode, table)
        pd.testing.assert_frame_equal(pd.read_parquet(runs[mode] / "faults.parquet"),
                                      pd.read_parquet(ref / "faults.parquet"))


def test_faults_recorded_and_counted(runs):
    import json
    summary = json.loads((runs["hil"] / "summary.json").read_text())
    assert summary["end_reason"] == "completed"
    f = summary["faults"]
    assert (f["planned"], f["injected"], f["active_at_end"]) == (7, 7, 5)
    rows = pd.read_parquet(runs["hil"] / "faults.parquet").sort_values("index")
    assert list(rows["unit"]) == [p["unit"] for p in PLAN] and list(rows["type"]) == [p["type"] for p in PLAN]
    assert list(rows["t_start_s"]) == pytest.approx([p["start_s"] for p in PLAN])
    assert rows["t_end_s"].iloc[0] == pytest.approx(8.0) and rows["t_end_s"].isna().sum() == 5
    direct = json.loads((runs["direct"] / "summary.json").read_text())
    assert direct["express"].startswith("off")


def test_what_the_flight_software_received(runs):
    """In the frames on the bus (can.log of the hil run): MAG constant over the stuck
    window [3, 8) s at the last value before it, and changing outside it; CSS_A from 1 s
    on ~ Binomial(110, 0.5) kept, 55 ± 24; TACH_0 during the 0.3 s delay carries
    epoch_mods 3 ticks older than before it; the failed wheel delivers no torque after 2 s."""
    out = runs["hil"]
    mag = _frames(out, "MAG")
    before = [s for t, s in mag if t < 3.0]
    window = [s for t, s in mag if 3.0 <= t < 8.0]
    key = ("bx", "by", "bz")
    assert len(window) == 50
    assert {tuple(s[k] for k in key) for s in window} == {tuple(before[-1][k] for k in key)}
    assert len({tuple(s[k] for k in key) for t, s in mag if t >= 8.0}) > 5
    css = [t for t, _ in _frames(out, "CSS_A") if t >= 1.0]
    assert abs(len(css) - 55) <= 24
    tach = _frames(out, "TACH_0")
    lag = {(round(t * 10) - s["epoch_mod"]) % 256 for t, s in tach if t < 4.0}   # the sensor's own latency
    assert len(lag) == 1
    late = {(round(t * 10) - s["epoch_mod"]) % 256 for t, s in tach if 4.6 <= t < 8.9}
    assert late == {lag.pop() + 3}
    truth = pd.read_parquet(out / "truth.parquet")
    assert (truth.loc[truth["t_s"] >= 2.1, "wheel_torque_Nm_1"] == 0.0).all()
