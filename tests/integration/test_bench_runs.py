"""Whole runs of the quickstart: hil end to end, the three modes bit-identical, replay.

One shortened quickstart (30 s of sim, 300 ticks) per mode; the hil run is the one
`cubesat-bench run` makes by default (python-can-remote protocol on loopback served by
the bench, the flight software a separate process). References: docs/scenarios.md and
docs/interface.md for the outputs and their formats, DESIGN.md ("the same scenario and
seed must give bit-identical flight-software outputs in all three ways"), the B-dot
law (Stickler & Alfriend 1976) for the replay's changed gain.
"""

import json
import subprocess
import sys
from pathlib import Path

import can
import cantools
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from pymavlink import mavutil

from bench.run.replay import replay
from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario
from protocols.can_codec import DBC_PATH
from protocols.transport import best_transport, vcan_available

pytestmark = [pytest.mark.bus, pytest.mark.timeout(180)]

QUICKSTART = REPO_ROOT / "scenarios" / "quickstart.toml"
DURATION_S = 30.0
TICK_HZ = 10.0  # scenarios/quickstart.toml
SUMMARY_KEYS = ("scenario", "seed", "versions", "end_reason", "sim_time_s", "wall_time_s", "realtime_factor",
                "ticks", "missed_ticks", "can_frames", "can_bus_load", "mavlink_messages", "metrics")


def _cli_run(out: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "bench", "run", str(QUICKSTART), "--duration", str(DURATION_S), "--out", str(out),
           "--quiet", "--set", "output.plots=false", *args]
    return subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=150)


def _run(out: Path, mode: str) -> dict:
    scn = load_scenario(QUICKSTART, ["output.plots=false"])
    return run_scenario(scn, RunOptions(out_dir=out, mode=mode, duration_s=DURATION_S, quiet=True, report=False))


@pytest.fixture(scope="module")
def hil_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("hil")
    res = _cli_run(out, "--mode", "hil")
    assert res.returncode == 0, res.stderr
    return out


def _check_outputs(out: Path, transport_prefix: str) -> None:
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["end_reason"] == "completed"
    assert summary["transport"].startswith(transport_prefix)
    assert summary["seed"] == 1  # scenarios/quickstart.toml
    assert summary["sim_time_s"] == pytest.approx(DURATION_S, abs=1e-9)
    assert summary["ticks"] == round(DURATION_S * TICK_HZ)
    assert summary["missed_ticks"] == 0
    # pandas and pyarrow: truth at output.truth_rate_hz = 2 Hz, one row per 5 ticks
    truth = pd.read_parquet(out / "truth.parquet")
    assert len(truth) == round(DURATION_S * 2.0) + 1  # and the state after the last step
    assert np.allclose(np.diff(truth["t_s"]), 0.5, atol=1e-9)
    fsw = pq.read_table(out / "fsw.parquet").to_pandas()
    assert len(fsw) == round(DURATION_S * 2.0) and set(fsw["tick"]) == set(truth["tick"].iloc[:-1])
    # |r| of a 400 km circular orbit (quickstart) on the truth, WGS-84 a = 6378.137 km
    r = np.linalg.norm(truth[["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy(), axis=1)
    assert np.allclose(r, 6778.137e3, rtol=2e-4)
    # pymavlink on the tlog: HEARTBEAT of a MAV_TYPE_SPACECRAFT_ORBITER (docs/interface.md)
    conn = mavutil.mavlink_connection(str(out / "mavlink.tlog"))
    hb = conn.recv_match(type="HEARTBEAT", blocking=False)
    conn.close()
    assert hb is not None and hb.type == 45
    assert summary["mavlink_messages"] >= 1
    # python-can's log reader + cantools: every frame decodes with the project DBC
    db = cantools.database.load_file(str(DBC_PATH))
    n = 0
    for msg in can.LogReader(str(out / "can.log")):
        db.decode_message(msg.arbitration_id, msg.data)
        n += 1
    assert n == summary["can_frames"] > 0
    # bus load: every tick's SYNC/TICK_END/TICK_ACK plus samples and commands, 132 bits per
    # 8-byte frame worst case (docs/interface.md, "Rates and bus load"): a few % of 1 Mbit/s
    assert summary["can_bus_load"] == pytest.approx(n * 132 / (DURATION_S * 1e6), rel=1e-9)


def test_quickstart_hil_over_remote_outputs_readable(hil_dir):
    """docs/scenarios.md outputs, each opened with the reader the design names."""
    _check_outputs(hil_dir, "remote:127.0.0.1:")


@pytest.mark.skipif(not vcan_available("vcan0"), reason=f"no vcan0 here: {best_transport()[1]}")
def test_quickstart_hil_over_vcan_outputs_readable(tmp_path):
    res = _cli_run(tmp_path, "--mode", "hil", "--transport", "socketcan:vcan0")
    assert res.returncode == 0, res.stderr
    _check_outputs(tmp_path, "socketcan:vcan0")


def test_three_modes_bit_identical(hil_dir, tmp_path):
    """DESIGN.md: same scenario and seed -> bit-identical flight-software outputs (and truth)
    in hil, inprocess and direct; compared byte for byte."""
    for mode in ("inprocess", "direct"):
        s = _run(tmp_path / mode, mode)
        assert s["end_reason"] == "completed" and s["ticks"] == round(DURATION_S * TICK_HZ)
        for name in ("fsw.parquet", "truth.parquet"):
            assert (tmp_path / mode / name).read_bytes() == (hil_dir / name).read_bytes(), (mode, name)


def test_replay_unchanged_is_identical(hil_dir):
    """Replaying the recorded frames into the same flight software reproduces every command
    and logged estimate (the determinism of DESIGN.md)."""
    res = subprocess.run([sys.executable, "-m", "bench", "replay", str(hil_dir)], cwd=REPO_ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.startswith("identical: 300 ticks")


def test_replay_changed_bdot_gain_reports_first_divergence(hil_dir):
    """The quickstart starts in detumble: MTQ_CMD = -k dB/dt saturated as a vector at 0.2 A m^2
    (Stickler & Alfriend 1976). A 30x smaller k (1e4 instead of 3e5 A m^2 s/T) is below
    saturation at 3.9 deg/s, so the dipole changes from the first B-dot tick (t = 0.1 s, the
    first with two MAG samples), same direction, smaller magnitude."""
    res = replay(hil_dir, ["bdot_gain_Am2s_per_T=1e4"])
    assert not res.identical
    first = res.first
    assert first["signal"].startswith("MTQ_CMD.dipole_")
    assert first["t_s"] == pytest.approx(0.1, abs=1e-9)
    assert np.sign(first["replayed"]) == np.sign(first["recorded"])
    assert 0 < abs(first["replayed"]) < abs(first["recorded"]) <= 0.2 + 1e-5
    cli = subprocess.run([sys.executable, "-m", "bench", "replay", str(hil_dir), "--set", "bdot_gain_Am2s_per_T=1e4"],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert cli.returncode == 1
    assert "first divergence at t = 0.1 s: MTQ_CMD.dipole_" in cli.stdout


def test_report_and_summary_state_one_set_of_figures(hil_dir, tmp_path):
    """A figure named in both the summary's metrics and the report's table has one value
    (both come from bench.outputs.figures.compute_figures): the attitude-error and
    wheel figures of the quick-start's first seconds, to the last bit of the HTML's repr."""
    import re
    import shutil

    from bench.outputs.report import build_report
    for name in ("summary.json", "truth.parquet", "fsw.parquet"):
        shutil.copy(hil_dir / name, tmp_path / name)
    text = build_report(tmp_path).read_text()
    in_report = {k: float(v) for k, v in re.findall(r'data-figure="([^"]+)" data-value="([^"]+)"', text)}
    metrics = json.loads((tmp_path / "summary.json").read_text())["metrics"]
    shared = sorted(set(in_report) & {k for k, v in metrics.items() if isinstance(v, float)})
    assert {"wheel_speed_max_radps", "attitude_error_filter_rms_deg"} <= set(shared)
    for key in shared:
        assert in_report[key] == pytest.approx(metrics[key], rel=0, abs=0, nan_ok=True), key
