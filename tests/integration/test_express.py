"""Express ticks (bench.run.express) against the Python path and the hil run, bit for bit.

The long-mission path runs quiet ticks of an orbit-only `direct` run in one compiled
loop; issue "make the 83-day mission fast" asks for identical results to a shortened
`hil` run of the same scenario (bit-identical flight-software outputs over the
overlap). References: DESIGN.md ("the same scenario and seed must give bit-identical
flight-software outputs in all three ways"); the Python path of bench.run.runner
(`--no-express`) as the independent implementation of the same tick.
"""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario

pytestmark = [pytest.mark.timeout(240)]

PHASE2 = REPO_ROOT / "scenarios" / "seed000_phase2.toml"
# 1 Hz rows: a log tick every 10 ticks exercises the single-tick express calls too;
# 400 s crosses the first GPS error block (256 fixes) and many density refreshes
SETS = ["output.truth_rate_hz=1.0", "output.fsw_rate_hz=1.0"]


def _direct(out: Path, duration_s: float, express: bool) -> dict:
    scn = load_scenario(PHASE2, SETS)
    return run_scenario(scn, RunOptions(out_dir=out, mode="direct", duration_s=duration_s, quiet=True,
                                        report=False, express=express))


@pytest.fixture(scope="module")
def express_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("express")
    return _direct(out, 400.0, True), out


def test_express_equals_python_path(express_run, tmp_path):
    """Express ticks on, off: the same truth and flight-software files byte for byte,
    the same ΔV and propellant figures, and nearly every tick ran compiled."""
    s_on, out_on = express_run
    s_off = _direct(tmp_path, 400.0, False)
    assert s_on["express"] == "on" and s_off["express"].startswith("off")
    assert s_on["express_ticks"] >= 0.85 * s_on["ticks"]
    for name in ("fsw.parquet", "truth.parquet"):
        assert (out_on / name).read_bytes() == (tmp_path / name).read_bytes(), name
    assert s_on["metrics"] == s_off["metrics"]
    assert s_on["lockstep"] == s_off["lockstep"]


def test_express_equals_hil_over_the_overlap(express_run, tmp_path):
    """A shortened hil run (flight software in its own process over the bus) of the
    same scenario gives the same flight-software rows as the express run over the
    overlap, every column (the long-mission issue's bit-identity requirement)."""
    _, out_on = express_run
    cmd = [sys.executable, "-m", "bench", "run", str(PHASE2), "--mode", "hil", "--duration", "120",
           "--out", str(tmp_path), "--quiet", *[a for s in SETS for a in ("--set", s)]]
    res = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=200)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["end_reason"] == "completed"
    hil = pd.read_parquet(tmp_path / "fsw.parquet")
    exp = pd.read_parquet(out_on / "fsw.parquet")
    assert len(hil) == 120
    pd.testing.assert_frame_equal(hil.reset_index(drop=True), exp.iloc[:len(hil)].reset_index(drop=True),
                                  check_exact=True)
    th = pd.read_parquet(tmp_path / "truth.parquet")
    te = pd.read_parquet(out_on / "truth.parquet")
    pd.testing.assert_frame_equal(th.reset_index(drop=True), te.iloc[:len(th)].reset_index(drop=True),
                                  check_exact=True)


def test_express_stops_on_propellant_like_the_python_path(tmp_path):
    """With almost no propellant the run ends `propellant_exhausted` at the same tick,
    with the same ΔV, in express and Python ticks (the end condition of seed 000 Phase II)."""
    sets = SETS + ["spacecraft.overrides.thrusters.0.propellant_kg=2e-6"]
    out = {}
    for express in (True, False):
        d = tmp_path / str(express)
        scn = load_scenario(PHASE2, sets)
        out[express] = run_scenario(scn, RunOptions(out_dir=d, mode="direct", duration_s=400.0, quiet=True,
                                                    report=False, express=express))
    a, b = out[True], out[False]
    assert a["end_reason"] == b["end_reason"] == "propellant_exhausted"
    assert a["ticks"] == b["ticks"] < 4000
    assert a["express_ticks"] >= 0.5 * a["ticks"]
    assert a["metrics"]["delta_v_mps"] == b["metrics"]["delta_v_mps"]
    for name in ("fsw.parquet", "truth.parquet"):
        assert (tmp_path / "True" / name).read_bytes() == (tmp_path / "False" / name).read_bytes(), name


def test_express_stops_on_target_energy_like_the_python_path(tmp_path):
    """Seed 000 Phase I on J2 only, its target orbit 100 m below the start: the run ends
    `target_energy` at the same tick in express and Python ticks, the files byte for
    byte equal up to it, and the energy the stop compared is the plant's own (J2 only,
    bench.run.stops), reached within a tick of thrust."""
    p1 = REPO_ROOT / "scenarios" / "seed000_phase1.toml"
    # the bench's truth stop, not the flight software's declared end (test_phase_end.py)
    sets = ["output.truth_rate_hz=0.1", "output.fsw_rate_hz=0.1", "environment.zonal_degree=2",
            "run.stop_on_target_energy=true", "fsw.end_on_target_energy=false",
            *[f"fsw.target.{k}={v}" for k, v in (("perigee_altitude_km", 413.9), ("apogee_altitude_km", 413.9),
                                                  ("inclination_deg", 51.64), ("raan_deg", 0.0),
                                                  ("argp_deg", 0.0), ("true_anomaly_deg", 0.0))]]
    runs = {}
    for express in (True, False):
        d = tmp_path / str(express)
        runs[express] = run_scenario(load_scenario(p1, sets), RunOptions(out_dir=d, mode="direct", duration_s=4000.0,
                                                                         quiet=True, report=False, express=express))
    a, b = runs[True], runs[False]
    assert a["end_reason"] == b["end_reason"] == "target_energy"
    assert a["ticks"] == b["ticks"] < 4000
    assert a["express_ticks"] >= 0.85 * a["ticks"]
    for name in ("fsw.parquet", "truth.parquet"):
        assert (tmp_path / "True" / name).read_bytes() == (tmp_path / "False" / name).read_bytes(), name
    assert a["metrics"]["delta_v_mps"] == b["metrics"]["delta_v_mps"]
    # the last truth row is the state the stop fired on: at or below the target, by less
    # than one tick's energy change at T_max (|v| T/m dt, ~0.4 m^2/s^2)
    truth = pd.read_parquet(tmp_path / "True" / "truth.parquet")
    target = float(a["end_detail"].split()[1])
    assert target - 1.0 < truth["energy_m2ps2"].iloc[-1] <= target


def test_express_at_a_1_hz_tick_equals_python_path(tmp_path):
    """Seed 000 Phase I (1 s ticks, GPS every tick, retrograde energy law): express on
    and off give the same files byte for byte over 3000 s (the flight software learns
    its tick from BENCH_CONFIG at tick 0: the express loop must take it from there)."""
    p1 = REPO_ROOT / "scenarios" / "seed000_phase1.toml"
    sets = ["output.truth_rate_hz=0.1", "output.fsw_rate_hz=0.1"]
    runs = {}
    for express in (True, False):
        d = tmp_path / str(express)
        runs[express] = run_scenario(load_scenario(p1, sets), RunOptions(out_dir=d, mode="direct", duration_s=3000.0,
                                                                         quiet=True, report=False, express=express))
    assert runs[True]["express_ticks"] >= 0.85 * runs[True]["ticks"]
    for name in ("fsw.parquet", "truth.parquet"):
        assert (tmp_path / "True" / name).read_bytes() == (tmp_path / "False" / name).read_bytes(), name
    assert runs[True]["metrics"]["delta_v_mps"] == runs[False]["metrics"]["delta_v_mps"]
