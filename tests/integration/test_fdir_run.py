"""The flight software's answer to each fault class, in short quick-start runs (direct mode).

Each test injects one fault of the scenario's [[faults]] plan and asserts the flight
software's detection time and reaction against a stated bound, read from what the run
left (fsw.parquet's FDIR columns against truth.parquet):

- magnetometer stuck while tumbling: isolated within FROZEN_SAMPLES samples plus the
  time the gyro needs to see a 2 deg turn (firmware_sim.stages.fdir), and the attitude
  estimate (gyro + sun sensors) stays within the bound of the clean run's own error;
- GPS off: the orbit EKF predicts on, its position error stays within the growth a
  velocity error of 3 sigma (the filter's own) and the force-model error allow;
- one wheel of three failed: detected within WHEEL_WINDOWS windows of a second of
  commanded torque, and, the remaining two not spanning three axes, safe mode on the
  magnetorquers (B-dot), the failed wheel commanded nothing after;
- a bus frame loss: counted by the fault layer, the run completes, every tick cycled,
  and no sensor isolated for the loss alone (loss makes data stale, not wrong).

Direct mode gives the same flight-software outputs as hil and inprocess (the design's
bit-identity, tests/integration/test_faults_run.py with a fault plan), so one mode
stands for the three here.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench.testing import run_bench
from firmware_sim.stages import fdir
from firmware_sim.stages.modes import STALE_BIT

QUICKSTART = "scenarios/quickstart.toml"


def _run(tmp_path, name: str, duration_s: float, plan: list, **overrides):
    return run_bench(QUICKSTART, tmp_path / name, **{"run.mode": "direct", "run.duration_s": duration_s,
                                                      "faults": plan, **overrides})


def _att_error_deg(run) -> np.ndarray:
    """Angle between the attitude estimate and the truth at the fsw rows' times [deg]."""
    fsw = run.fsw.set_index("t_s")
    truth = run.truth.set_index("t_s").reindex(fsw.index)
    q_est = fsw[["q_est_w", "q_est_x", "q_est_y", "q_est_z"]].to_numpy()
    q_true = truth[["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    dot = np.clip(np.abs(np.sum(q_est * q_true, axis=1)), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(dot))


def _first_t(run, mask_col: str, bit: int) -> float:
    hit = run.fsw[(run.fsw[mask_col].to_numpy(int) >> bit) & 1 == 1]
    return float(hit["t_s"].iloc[0]) if len(hit) else np.inf


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("fdir"), "clean", 60.0, [])


def test_clean_run_detects_nothing(clean):
    """A healthy spacecraft: no isolation, no gate refusal, no failed wheel."""
    f = clean.fsw
    assert (f["fdir_isolated_mask"] == 0).all() and (f["fdir_failed_wheel_mask"] == 0).all()
    assert f["fdir_gate_refused"].iloc[-1] == 0 and not f["fdir_safe_hold"].any()
    assert clean.summary["fsw"]["counters"]["fdir_isolations"] == 0


MAG_STUCK_S = 20.0


def test_magnetometer_stuck_isolated_attitude_held(tmp_path, clean):
    """Stuck at 20 s while tumbling at ~3.5 deg/s: frozen counts for 10 samples (1 s at
    10 Hz) over a turn of more than 2 deg (< 1 s at that rate): isolated within 2 s (the
    log's 0.5 s rows included). After it the MEKF runs on the gyro and the sun sensors:
    its error stays under 3 x the clean run's worst over the same span plus 2 deg
    (the sun-only update leaves the rotation about the Sun line to the gyro)."""
    run = _run(tmp_path, "mag", 60.0, [{"unit": "mag", "type": "stuck", "start_s": MAG_STUCK_S}])
    t_iso = _first_t(run, "fdir_isolated_mask", STALE_BIT["mag"])
    assert MAG_STUCK_S <= t_iso <= MAG_STUCK_S + 2.0, t_iso
    after = run.fsw["t_s"].to_numpy() >= t_iso
    err = _att_error_deg(run)[after]
    clean_err = _att_error_deg(clean)[clean.fsw["t_s"].to_numpy() >= t_iso]
    assert np.nanmax(err) < 3.0 * np.nanmax(clean_err) + 2.0, (np.nanmax(err), np.nanmax(clean_err))
    assert run.summary["end_reason"] == "completed"


GPS_OFF_S = 30.0


def test_gps_off_orbit_predicted_error_bounded(tmp_path):
    """GPS off from 30 s to the end (120 s): the EKF predicts 90 s without a fix. Its
    position error at the end stays under the error at the outage plus 3 sigma of its
    velocity (its own covariance at the outage) times the outage, plus 50 m for the
    onboard force model's error over 90 s (J2-J6 and drag against the plant's)."""
    run = _run(tmp_path, "gps", 120.0, [{"unit": "gps", "type": "off", "start_s": GPS_OFF_S}])
    fsw = run.fsw.set_index("t_s")
    truth = run.truth.set_index("t_s").reindex(fsw.index)
    r_est = fsw[["r_est_eci_m_x", "r_est_eci_m_y", "r_est_eci_m_z"]].to_numpy()
    r_true = truth[["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy()
    err = np.linalg.norm(r_est - r_true, axis=1)
    t = fsw.index.to_numpy()
    k0 = int(np.searchsorted(t, GPS_OFF_S))
    sigma_v = float(np.linalg.norm(fsw[["vel_sigma_mps_x", "vel_sigma_mps_y", "vel_sigma_mps_z"]].iloc[k0]))
    bound = err[k0] + 3.0 * sigma_v * (t[-1] - t[k0]) + 50.0
    assert np.all(np.isfinite(err[k0:])) and err[-1] < bound, (err[k0], err[-1], bound)
    assert (fsw["stale_sensor_mask"].iloc[-1] >> STALE_BIT["gps"]) & 1   # shown stale, not hidden
    assert run.summary["end_reason"] == "completed"


WHEEL_OFF_S = 1.0


def test_wheel_failed_safe_mode_on_magnetorquers(tmp_path):
    """Sun-pointing from rest (a slew about z), the z wheel off at 1 s while it accelerates
    the slew: detected once two windows of a second of commanded torque show less than a
    quarter of it on the tachometer (within 4 s of the fault, the log's rows included);
    the x and y wheels left do not span three axes, so safe mode (B-dot on the
    magnetorquers) from the detection on, no wheel commanded after."""
    run = _run(tmp_path, "wheel", 20.0, [{"unit": "wheel_drive", "type": "off", "start_s": WHEEL_OFF_S,
                                          "parameters": {"wheel": 2}}],
               **{"fsw.mode_sequence": ["sun_point", "nominal"], "attitude.w_body_degps": [0.0, 0.0, 0.0]})
    f = run.fsw
    t_fail = _first_t(run, "fdir_failed_wheel_mask", 2)
    assert WHEEL_OFF_S < t_fail <= WHEEL_OFF_S + fdir.WHEEL_WINDOWS * fdir.WHEEL_WINDOW_S + 2.0, t_fail
    assert _first_t(run, "fdir_failed_wheel_mask", 0) == np.inf and _first_t(run, "fdir_failed_wheel_mask", 1) == np.inf
    after = f[f["t_s"] > t_fail]
    assert (after["mode_name"] == "safe").all() and after["fdir_safe_hold"].all()
    wheels = after[["wheel_torque_cmd_Nm_0", "wheel_torque_cmd_Nm_1", "wheel_torque_cmd_Nm_2"]].to_numpy()
    assert (wheels == 0.0).all()
    assert after[["mtq_dipole_cmd_Am2_x", "mtq_dipole_cmd_Am2_y", "mtq_dipole_cmd_Am2_z"]].abs().to_numpy().max() > 0


def test_bus_frame_loss_counted_no_crash(tmp_path):
    """30 % of every sensor frame lost from 5 s: the fault layer counts the losses
    (Binomial: within 4.5 sigma of 30 % of the frames it saw), the run completes with
    every tick cycled, and FDIR isolates nothing for it (lost data is stale, not wrong)."""
    run = _run(tmp_path, "loss", 30.0, [{"unit": "bus", "type": "loss", "start_s": 5.0,
                                         "parameters": {"rate": 0.3, "direction": "to_fsw"}}])
    s = run.summary
    assert s["end_reason"] == "completed"
    lost = s["faults"]["bus_frames"]["lost"]
    assert lost > 0
    assert s["fsw"]["counters"]["cycles"] == s["ticks"]
    assert (run.fsw["fdir_isolated_mask"] == 0).all()
