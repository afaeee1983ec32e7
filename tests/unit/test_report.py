"""Run report and progress line: the numbers the report states equal analytic values.

References: two-body conic geometry r_p = a(1 - e), r_a = a(1 + e), circular speed
sqrt(mu/a), energy -mu/2a (Bate, Mueller & White 1971, ch. 1); quaternion rotation
angle 2 acos|q_w| of a known axis-angle rotation (Hamilton convention, as defined in
DESIGN.md); the definitions of RMS, real-time factor (sim s per wall s) and h:mm:ss.
"""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.run.progress import Progress, format_line, format_sim_time
from bench.outputs.figures import (
    MU_EARTH_M3PS2 as MU,
    R_EARTH_EQ_M,
    attitude_error_axes_rad,
    attitude_error_deg,
    compute_figures,
    merge_on_time,
    osculating_perigee_apogee,
    quat_multiply,
)
from bench.outputs.report import build_report


def axis_angle(axis, angle_rad) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    angle = np.asarray(angle_rad, dtype=float)[..., None]
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def rotation_matrix(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    return q * np.sign(np.linalg.det(q))


# ------------------------------------------------------------------ arithmetic

def test_perigee_apogee_of_an_ellipse():
    """States all along a 7000 km, e = 0.1 ellipse in an arbitrary orientation give
    r_p = a(1-e) = 6300 km and r_a = a(1+e) = 7700 km (conic geometry) to 1 mm."""
    a, e = 7.0e6, 0.1
    p = a * (1 - e * e)
    nu = np.linspace(0, 2 * np.pi, 37)
    r_pf = np.stack([p / (1 + e * np.cos(nu)) * np.cos(nu), p / (1 + e * np.cos(nu)) * np.sin(nu), 0 * nu], axis=1)
    v_pf = np.sqrt(MU / p) * np.stack([-np.sin(nu), e + np.cos(nu), 0 * nu], axis=1)
    rot = rotation_matrix(np.random.default_rng(np.random.SeedSequence(7)))
    r_p, r_a = osculating_perigee_apogee(r_pf @ rot.T, v_pf @ rot.T)
    np.testing.assert_allclose(r_p, a * (1 - e), atol=1e-3)
    np.testing.assert_allclose(r_a, a * (1 + e), atol=1e-3)
    # a single state, and an escape state (v above sqrt(2 mu / r)) has no apogee
    r_p1, r_a1 = osculating_perigee_apogee(np.array([7.0e6, 0, 0]), np.array([0, 1.1 * math.sqrt(2 * MU / 7.0e6), 0]))
    assert r_p1 == pytest.approx(7.0e6, rel=1e-12) and math.isinf(r_a1)


def test_attitude_error_angle():
    """q_est = q_true ⊗ rot(axis, θ) has error angle θ, for any q_true, either sign of
    q_est (q and -q are one attitude), and per-axis error θ·axis in the body frame."""
    rng = np.random.default_rng(np.random.SeedSequence(11))
    q_true = rng.standard_normal((50, 4))
    q_true /= np.linalg.norm(q_true, axis=1, keepdims=True)
    theta = np.radians(np.linspace(0.0, 179.0, 50))
    q_est = quat_multiply(q_true, axis_angle([1, 2, 2], theta))
    np.testing.assert_allclose(attitude_error_deg(q_true, q_est), np.degrees(theta), atol=1e-9)
    np.testing.assert_allclose(attitude_error_deg(q_true, -q_est), np.degrees(theta), atol=1e-9)
    small = quat_multiply(q_true, axis_angle([0, 0, 1], np.radians(0.5)))
    axes = attitude_error_axes_rad(q_true, small)
    np.testing.assert_allclose(axes, np.tile([0, 0, 2 * math.sin(np.radians(0.25))], (50, 1)), atol=1e-12)
    assert attitude_error_deg(q_true[:1], q_true[:1])[0] == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------ synthetic run

ALT_M = 500e3
A_M = R_EARTH_EQ_M + ALT_M
INC = math.radians(30.0)
RATE_Z = math.radians(1.0)   # truth attitude turns 1 deg/s about inertial z
FILTER_ERR_DEG, QUEST_ERR_DEG = 2.0, 5.0
DURATION_S = 1200


def circular_state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = math.sqrt(MU / A_M ** 3)
    th = n * t
    ey = np.array([0.0, math.cos(INC), math.sin(INC)])
    r = A_M * (np.cos(th)[:, None] * [1.0, 0.0, 0.0] + np.sin(th)[:, None] * ey)
    v = A_M * n * (-np.sin(th)[:, None] * [1.0, 0.0, 0.0] + np.cos(th)[:, None] * ey)
    return r, v


def q_truth(t: np.ndarray) -> np.ndarray:
    return axis_angle([0, 0, 1], RATE_Z * t)


def write_run(out: Path, *, drop_truth=(), drop_fsw=(), fsw=True) -> None:
    t = np.arange(0.0, DURATION_S + 1, 1.0)             # truth at 1 Hz
    r, v = circular_state(t)
    q = q_truth(t)
    energy = -MU / (2 * A_M)
    truth = {"t_s": t, "tick": (t * 10).astype(int)}
    for k, a in enumerate("xyz"):
        truth[f"r_eci_m_{a}"], truth[f"v_eci_mps_{a}"] = r[:, k], v[:, k]
        truth[f"w_body_radps_{a}"] = np.full_like(t, RATE_Z if a == "z" else 0.0)
    for k, a in enumerate("wxyz"):
        truth[f"q_ib_{a}"] = q[:, k]
    truth.update(
        energy_m2ps2=np.full_like(t, energy), energy_target_m2ps2=np.full_like(t, energy + 20.0),
        altitude_m=np.full_like(t, ALT_M), mass_kg=4.0 - 1e-7 * t,
        lat_deg=np.degrees(np.arcsin(r[:, 2] / A_M)), lon_deg=np.degrees(np.arctan2(r[:, 1], r[:, 0])),
        sun_fraction=(t < 800).astype(float), thrust_N_0=np.full_like(t, 1e-4),
    )
    for k in range(3):
        truth[f"wheel_speed_radps_{k}"] = np.full_like(t, 100.0 * (k + 1) / 3)
        truth[f"wheel_torque_Nm_{k}"] = np.full_like(t, 1e-4)
    truth = pd.DataFrame(truth).drop(columns=list(drop_truth))
    truth.to_parquet(out / "truth.parquet")

    if fsw:
        tf = np.arange(0.0, DURATION_S + 0.5, 0.5)      # fsw at 2 Hz: merge must use common instants
        rf, vf = circular_state(tf)
        qf = q_truth(tf)
        q_est = quat_multiply(qf, axis_angle([1, 0, 0], np.radians(FILTER_ERR_DEG)))
        q_quest = quat_multiply(qf, axis_angle([0, 1, 0], np.radians(QUEST_ERR_DEG)))
        mode = np.where(tf < 300, 0, np.where(tf < 600, 1, 2))
        f = {"t_s": tf, "tick": (tf * 10).astype(int), "mode": mode,
             "mode_name": np.array(["detumble", "sun_point", "nominal"])[mode], "degraded": tf > 1100,
             "quest_loss": np.full_like(tf, 1e-5), "energy_error_m2ps2": np.full_like(tf, -20.0),
             "thrust_cmd_N": np.full_like(tf, 1e-4)}
        for k, a in enumerate("wxyz"):
            f[f"q_est_{a}"], f[f"q_quest_{a}"] = q_est[:, k], q_quest[:, k]
        for k, a in enumerate("xyz"):
            f[f"att_sigma_rad_{a}"] = np.full_like(tf, math.radians(1.0))   # 3σ = 3 deg > 2 deg
            f[f"r_est_eci_m_{a}"] = rf[:, k] + (10.0 if a == "x" else 0.0)
            f[f"v_est_eci_mps_{a}"] = vf[:, k]
            f[f"pos_sigma_m_{a}"] = np.full_like(tf, 5.0)
            f[f"vel_sigma_mps_{a}"] = np.full_like(tf, 0.05)
        for k in range(3):
            f[f"wheel_torque_cmd_Nm_{k}"] = np.full_like(tf, 1e-4)
        pd.DataFrame(f).drop(columns=list(drop_fsw)).to_parquet(out / "fsw.parquet")
    # can.log in candump format on the sim clock: per 0.1 s tick a SYNC (id 0x010, sent by
    # the plant per protocols/cubesat.dbc) and a TICK_ACK (0x011, by the flight software);
    # and, in the first 100 s only, a MAG sample (0x110, plant)
    with (out / "can.log").open("w") as log:
        for k in range(DURATION_S * 10):
            log.write(f"({k / 10:.6f}) can0 010#0000000000000000\n")
            if k < 1000:
                log.write(f"({k / 10:.6f}) can0 110#0000000000000000\n")
            log.write(f"({k / 10:.6f}) can0 011#0000000000000000\n")

    summary = {"scenario": {"run": {"name": "synthetic", "description": "analytic test run"}}, "seed": 5,
               "versions": {"numpy": np.__version__}, "end_reason": "duration", "sim_time_s": float(DURATION_S),
               "wall_time_s": 12.0, "realtime_factor": 100.0, "ticks": DURATION_S * 10, "missed_ticks": 0,
               "can_frames": 123456, "can_bus_load": 0.125, "mavlink_messages": 4321,
               "metrics": {"final_mode": "nominal"}, "bus_latency_ms": {"p50": 0.4, "p95": 1.1, "max": 3.0}}
    (out / "summary.json").write_text(json.dumps(summary))


def figures_in(html_text: str) -> dict[str, float]:
    return {k: float(v) for k, v in re.findall(r'data-figure="([^"]+)" data-value="([^"]+)"', html_text)}


def images_in(html_text: str) -> list[str]:
    return re.findall(r'<img src="([^"]+)"', html_text)


EXPECTED_PLOTS = {"altitude", "energy", "thrust", "attitude_error", "body_rate", "wheels", "residuals",
                  "orbit_ekf", "bus", "ground_track", "modes"}


def test_report_states_the_analytic_figures(tmp_path: Path):
    """Circular 500 km orbit -> perigee = apogee = 500 km; constant 2 deg filter and 5 deg
    QUEST errors -> RMS 2 and 5 deg (only common instants are compared: a 0.5 s mismatch
    would add 0.5 deg); 10 m position offset; E - E_t = -20 m^2/s^2; 100 µN for 1200 s
    = 0.12 N s; fastest wheel 100 rad/s; umbra for 400 of 1201 samples."""
    write_run(tmp_path)
    report = build_report(tmp_path)
    text = report.read_text()
    assert report == tmp_path / "report.html"
    figs = figures_in(text)
    assert figs["perigee_altitude_min_km"] == pytest.approx(500.0, abs=1e-6)
    assert figs["apogee_altitude_max_km"] == pytest.approx(500.0, abs=1e-6)
    assert figs["attitude_error_filter_rms_deg"] == pytest.approx(FILTER_ERR_DEG, abs=1e-9)
    assert figs["attitude_error_quest_rms_deg"] == pytest.approx(QUEST_ERR_DEG, abs=1e-9)
    assert figs["attitude_error_filter_rms_nominal_deg"] == pytest.approx(FILTER_ERR_DEG, abs=1e-9)
    assert figs["attitude_within_3sigma_frac"] == 1.0
    assert figs["pos_error_rms_m"] == pytest.approx(10.0, abs=1e-6)
    assert figs["pos_within_3sigma_frac"] == 1.0
    assert figs["vel_error_rms_mps"] == pytest.approx(0.0, abs=1e-9)
    assert figs["energy_error_mean_m2ps2"] == pytest.approx(-20.0, abs=1e-6)
    assert figs["energy_error_rms_m2ps2"] == pytest.approx(20.0, abs=1e-6)
    assert figs["total_impulse_Ns"] == pytest.approx(0.12, rel=1e-9)
    assert figs["thrust_mean_mN"] == pytest.approx(0.1, rel=1e-9)
    assert figs["mass_used_kg"] == pytest.approx(1.2e-4, rel=1e-9)
    assert figs["wheel_speed_max_radps"] == pytest.approx(100.0, rel=1e-12)
    assert figs["umbra_time_frac"] == pytest.approx(401 / 1201, abs=1e-12)
    # the same numbers as the public function, and the header table from summary.json
    assert figs == pytest.approx(compute_figures(pd.read_parquet(tmp_path / "truth.parquet"),
                                                 pd.read_parquet(tmp_path / "fsw.parquet")))
    assert 'data-summary="missed_ticks" data-value="0.0"' in text
    assert 'data-summary="can_frames" data-value="123456.0"' in text
    # every plot is there as an image whose file exists beside the html
    images = images_in(text)
    assert {Path(i).stem for i in images} == EXPECTED_PLOTS
    for name in images:
        assert (tmp_path / name).stat().st_size > 1000
    assert "Rendering not available on this machine" in text
    assert "http" not in text and "<script" not in text  # self-contained


def test_merge_uses_common_instants(tmp_path: Path):
    """fsw at 2 Hz against truth at 1 Hz joins only at whole seconds (1201 rows)."""
    write_run(tmp_path)
    both = merge_on_time(pd.read_parquet(tmp_path / "fsw.parquet"), pd.read_parquet(tmp_path / "truth.parquet"))
    assert len(both) == DURATION_S + 1
    np.testing.assert_array_equal(both["t_s"].to_numpy(), np.arange(0.0, DURATION_S + 1))


def test_missing_columns_skip_plots_with_a_note(tmp_path: Path):
    """No wheel columns and no orbit estimate: those two plots are skipped with a note
    naming the missing data; the rest is unchanged (filter RMS still 2 deg)."""
    wheels = [f"wheel_speed_radps_{k}" for k in range(3)] + [f"wheel_torque_Nm_{k}" for k in range(3)]
    write_run(tmp_path, drop_truth=wheels, drop_fsw=[f"r_est_eci_m_{a}" for a in "xyz"])
    text = build_report(tmp_path).read_text()
    assert 'data-skipped="wheels"' in text and "wheel_speed_radps_n" in text
    assert 'data-skipped="orbit_ekf"' in text and "r_est_eci_m" in text
    assert not (tmp_path / "wheels.png").exists() and not (tmp_path / "orbit_ekf.png").exists()
    assert {Path(i).stem for i in images_in(text)} == EXPECTED_PLOTS - {"wheels", "orbit_ekf"}
    figs = figures_in(text)
    assert "pos_error_rms_m" not in figs and "wheel_speed_max_radps" not in figs
    assert figs["attitude_error_filter_rms_deg"] == pytest.approx(FILTER_ERR_DEG, abs=1e-9)


def test_crashed_run_still_gets_a_report(tmp_path: Path):
    """No fsw.parquet and a truncated truth.parquet (a crash mid-write): the report is
    written, says what it could not read, and still shows the renders it finds."""
    write_run(tmp_path, fsw=False)
    data = (tmp_path / "truth.parquet").read_bytes()
    (tmp_path / "truth.parquet").write_bytes(data[: len(data) // 2])
    (tmp_path / "render_iso.png").write_bytes((tmp_path / "summary.json").read_bytes())  # any file will do
    text = build_report(tmp_path).read_text()
    assert "fsw.parquet is not in the run directory" in text
    assert "truth.parquet could not be read" in text
    assert images_in(text) == ["bus.png", "render_iso.png"]  # bus comes from summary.json alone
    assert "Rendering not available" not in text
    assert 'data-summary="end_reason"' not in text and "duration" in text


# ------------------------------------------------------------------ progress line

def test_sim_time_format():
    """h:mm:ss below a day, Nd hh:mm:ss from one day (definition)."""
    assert format_sim_time(0) == "0:00:00"
    assert format_sim_time(3599.9) == "0:59:59"
    assert format_sim_time(11107) == "3:05:07"
    assert format_sim_time(57.83 * 86400) == "57d 19:55:12"


def test_progress_line_figures():
    """At 50 % of 10000 s after 50 wall s: RTF = 5000/50 = 100x, ETA = 5000/100 s = 0:00:50."""
    line = format_line(5000.0, 10000.0, 50.0, mode="nominal")
    assert "50.0%" in line and "RTF 100x" in line and "ETA 0:00:50" in line and line.endswith("nominal")


def test_progress_is_rate_limited_and_quiet_off_a_tty():
    """With a clock advancing 1 ms per reading and checks every 10 calls, 10000 updates
    read the clock 1000 times (1 s) and redraw at most once per 0.25 s (<= 5 lines);
    a non-terminal stream gets nothing at all."""
    now = [0.0]

    def clock():
        now[0] += 1e-3
        return now[0]

    out = io.StringIO()
    p = Progress(100.0, enabled=True, stream=out, check_every=10, min_interval_s=0.25, clock=clock)
    p.start()
    for k in range(10000):
        p.update(k * 0.01)
    assert 3 <= p.redraws <= 5
    assert out.getvalue().count("\r") == p.redraws + 1   # and tqdm's first draw, at start()
    p.close(100.0)
    assert "100.0%" in out.getvalue().rsplit("\r", 1)[-1] and out.getvalue().endswith("\n")

    silent = io.StringIO()  # StringIO.isatty() is False: disabled by default
    q = Progress(100.0, stream=silent)
    for k in range(1000):
        q.update(k * 0.1)
    q.close(100.0)
    assert silent.getvalue() == "" and q.enabled is False


def test_startup_stages_show_at_once_with_their_wall_time():
    """Each start-up stage is a line of its own as it begins, stamped with the wall time
    since the run started (a fake clock reading 1.5 s per call after the first); the bar
    (tqdm, ASCII) follows from start(); off a terminal nothing is written."""
    now = [0.0]

    def clock():
        t = now[0]
        now[0] += 1.5
        return t

    out = io.StringIO()
    p = Progress(30.0, enabled=True, stream=out, check_every=1, min_interval_s=0.0, clock=clock)
    p.stage("building the plant")
    assert out.getvalue() == "[   1.5 s] building the plant\n"   # written before the next stage begins
    p.stage("starting the flight-software process")
    p.start()
    p.mode = "DETUMBLE"
    p.update(15.0)
    lines = out.getvalue().split("\n")
    assert lines[1] == "[   3.0 s] starting the flight-software process"
    last = out.getvalue().rsplit("\r", 1)[-1]
    # 15 s of sim in 1.5 s of wall since start(): RTF 10x, ETA 15 s / 10 = 0:00:01
    assert last.startswith(" 50.0% |") and "| 0:00:15 / 0:00:30  RTF 10.0x  ETA 0:00:01  DETUMBLE" in last
    bar = last.split("|")[1]
    assert bar.count("#") == len(bar) // 2   # half full (tqdm's ASCII bar: a digit for the fraction of a cell)
    p.close(30.0)
    assert p.stages == ["building the plant", "starting the flight-software process"]

    silent = io.StringIO()
    q = Progress(30.0, stream=silent)
    q.stage("building the plant")
    q.start()
    q.close(30.0)
    assert silent.getvalue() == ""


def test_bus_plot_counts_frames_by_sender(tmp_path: Path):
    """The CAN traffic plot reads can.log: 12 000 ticks x (SYNC + TICK_ACK) + 1000 MAG
    samples = 25 000 frames, split by the DBC's sender; without can.log it is skipped."""
    write_run(tmp_path)
    text = build_report(tmp_path).read_text()
    assert "from can.log (25,000 frames)" in text
    (tmp_path / "can.log").unlink()
    text = build_report(tmp_path).read_text()
    assert 'data-skipped="bus"' in text and "can.log was not written" in text


def test_plots_without_data_are_skipped_with_the_reason(tmp_path: Path):
    """No energy target and an all-NaN flight-software energy error (energy control never
    ran), and an all-NaN QUEST loss: both plots are skipped with a line saying why,
    never drawn on empty axes."""
    write_run(tmp_path, drop_truth=["energy_target_m2ps2"])
    fsw = pd.read_parquet(tmp_path / "fsw.parquet")
    fsw["energy_error_m2ps2"] = np.nan
    fsw["quest_loss"] = np.nan
    fsw.to_parquet(tmp_path / "fsw.parquet")
    text = build_report(tmp_path).read_text()
    assert 'data-skipped="energy"' in text and "energy control did not run" in text
    assert 'data-skipped="residuals"' in text
    assert not (tmp_path / "energy.png").exists() and not (tmp_path / "residuals.png").exists()


def test_energy_plot_takes_the_target_from_the_summary(tmp_path: Path):
    """A truth log without a target column draws E - E_t against the summary's
    metrics.energy_target_m2ps2 (what bench.outputs.metrics writes) and states it."""
    write_run(tmp_path, drop_truth=["energy_target_m2ps2"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary["metrics"]["energy_target_m2ps2"] = -MU / (2 * A_M) + 20.0
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    text = build_report(tmp_path).read_text()
    assert (tmp_path / "energy.png").exists() and 'data-skipped="energy"' not in text
    figs = figures_in(text)
    assert figs["energy_error_mean_m2ps2"] == pytest.approx(-20.0, abs=1e-6)


def test_filter_axis_range_is_not_set_by_a_start_up_spike(tmp_path: Path):
    """A 30 deg filter error in the first 20 s (start-up) and 2 deg afterwards: the
    per-axis panel's range follows the 99th percentile (the caption says how many
    samples lie off the axis), so the steady 2 deg error is not drawn flat."""
    write_run(tmp_path)
    fsw = pd.read_parquet(tmp_path / "fsw.parquet")
    spike = fsw["t_s"] < 20.0
    q = quat_multiply(fsw[["q_est_w", "q_est_x", "q_est_y", "q_est_z"]].to_numpy(),
                      axis_angle([1, 0, 0], np.radians(28.0)))
    for k, a in enumerate("wxyz"):
        fsw.loc[spike, f"q_est_{a}"] = q[spike.to_numpy(), k]
    fsw.to_parquet(tmp_path / "fsw.parquet")
    text = build_report(tmp_path).read_text()
    m = re.search(r"y range at 1.3 × the 99th percentile of \|error\| and 3σ \(([0-9.]+)°\); (\d+) samples", text)
    assert m is not None
    # the bulk is the 2 deg error and the 3 deg 3σ: limit 1.3 x 3 = 3.9 deg
    assert float(m.group(1)) == pytest.approx(3.9, rel=1e-3)
    assert int(m.group(2)) == 20   # the common instants (truth at 1 Hz) of the first 20 s


def test_bus_plot_counts_sim_time_from_the_epoch_stamped_log(tmp_path: Path):
    """can.log is stamped epoch + sim time (Unix seconds: 2025-03-20T12:00:00Z is
    1 742 472 000 s); the traffic plot's time axis still starts at sim time 0 and ends at
    the run's 1200 s (20 min), with the same 25 000 frames."""
    from bench.outputs.plots import PLOTS, RunFiles
    write_run(tmp_path)
    epoch_s = 1_742_472_000
    lines = (tmp_path / "can.log").read_text().splitlines()
    shifted = [f"({epoch_s + float(line.split(')')[0][1:]):.6f}){line.split(')', 1)[1]}" for line in lines]
    (tmp_path / "can.log").write_text("\n".join(shifted) + "\n")
    plot_bus = dict((stem, fn) for stem, _, fn in PLOTS)["bus"]
    fig, caption = plot_bus(RunFiles(tmp_path, {}, None, None))
    lo, hi = fig.axes[0].get_xlim()
    assert fig.axes[0].get_xlabel() == "sim time [min]"
    assert -1.5 < lo <= 0.0 and 20.0 <= hi < 21.5
    assert "(25,000 frames)" in caption


def test_report_shows_the_attitude_animation_or_why_not(tmp_path: Path):
    """attitude.gif (made at the end of a run) is shown with what its arrows are and its
    frames' span (attitude_times.json); without it, the line saying why."""
    write_run(tmp_path)
    (tmp_path / "animation_unavailable.txt").write_text("no headless OpenGL back-end works on this machine (egl: x)\n")
    text = build_report(tmp_path).read_text()
    assert 'data-skipped="animation"' in text and "no headless OpenGL back-end works" in text
    assert "attitude.gif" not in text
    (tmp_path / "animation_unavailable.txt").unlink()
    (tmp_path / "attitude.gif").write_bytes(b"GIF89a")
    (tmp_path / "attitude_times.json").write_text(json.dumps([0.0, 600.0, 1200.0]))
    text = build_report(tmp_path).read_text()
    assert 'data-animation="attitude"' in text and '<img src="attitude.gif"' in text
    assert "3 frames from t = 0 s to 1200 s" in text
    assert "red, green, blue" in text and "Sun direction yellow" in text and "velocity direction magenta" in text


def test_spacecraft_views_name_the_arrow_colours(tmp_path: Path):
    """Beside the key-instant pictures, the legend gives each arrow's colour as
    plant.render draws it (Sun yellow, velocity magenta, nadir cyan, thrust orange)."""
    from plant import render
    write_run(tmp_path)
    (tmp_path / "render_iso.png").write_bytes((tmp_path / "summary.json").read_bytes())  # any file will do
    text = build_report(tmp_path).read_text()
    for name, rgba in (("Sun", render.SUN_RGBA), ("velocity", render.VELOCITY_RGBA), ("nadir", render.NADIR_RGBA),
                       ("thrust (while firing)", render.THRUST_RGBA)):
        rgb = ",".join(str(round(255 * c)) for c in rgba[:3])
        assert f"background:rgb({rgb});" in text and f"</span>{name}" in text
    assert "rgb(255,230,0)" in text   # the Sun's yellow: (1.0, 0.9, 0.0)
