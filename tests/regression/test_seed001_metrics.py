"""Seed thesis 001's error metric on a synthetic burn: bench.outputs.metrics.seed001_thrust_figures.

Reference: the thesis's Eq. 6.1 (percent error against the orbit-normal component of
the true thrust) and Eq. 5.9 with the pointing error α about r̂: thrust in LVLH
F [0, sin α, cos α], so F_h,true = F cos α and F_θ,true = F sin α (analytic). The
synthetic logs are built by hand: a circular-orbit state with ĥ = ECI z, body = ECI,
a 10 s burn whose estimates are known fractions of F_h,true.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bench.outputs.metrics import seed001_thrust_figures
from firmware_sim.config import BurnConfig

F, ALPHA = 0.25, math.radians(15.0)


def _logs():
    t = np.arange(0.0, 31.0)
    truth = pd.DataFrame({"t_s": t, "tick": t.astype(int), "q_ib_w": 1.0, "q_ib_x": 0.0, "q_ib_y": 0.0,
                          "q_ib_z": 0.0, "r_eci_m_x": 7.0e6, "r_eci_m_y": 0.0, "r_eci_m_z": 0.0,
                          "v_eci_mps_x": 0.0, "v_eci_mps_y": 7.5e3, "v_eci_mps_z": 0.0,
                          "thrust_N_0": np.where((t > 5.0) & (t <= 15.0), F, 0.0)})
    fired = np.clip(t - 4.0, 0, 10).astype(int)          # thrust-on at the cycle t = 5 s
    f_h = F * math.cos(ALPHA)
    err = np.where(t <= 8.0, (t - 5.0) * 1.0, 3.0 - (t - 8.0) * 0.25)   # %: peak 3 % at 8 s, then down
    err = np.where(t >= 15.0, 1.25, err)
    est = np.where(t >= 6.0, f_h * (1.0 + err / 100.0), np.nan)
    nan = np.full(t.size, np.nan)
    fsw = pd.DataFrame({"t_s": t, "tick": t.astype(int), "burn_ticks_fired": fired,
                        "thrust_est_raan_N": est, "thrust_est_raan_sigma_N": 0.01 * f_h,
                        "thrust_est_accel_N": np.where(t >= 6.0, F * math.cos(ALPHA), np.nan),
                        "thrust_est_accel_sigma_N": 1e-3, "thrust_est_along_N": nan,
                        "thrust_est_along_sigma_N": nan})
    return truth, fsw


def test_seed001_error_metric_on_a_known_burn():
    truth, fsw = _logs()
    burn = BurnConfig(duration_s=10.0, thrust_N=F, start_s=5.0, direction="normal", kind="raan")
    d_body = (0.0, math.sin(ALPHA), math.cos(ALPHA))    # believed axis z = h, actual tilted toward v
    m = seed001_thrust_figures(truth, fsw, burn, 1.0, d_body, (0.0, 0.0, 1.0))
    assert m["thrust_h_true_N"] == pytest.approx(F * math.cos(ALPHA), rel=1e-12)
    assert m["thrust_t_true_N"] == pytest.approx(F * math.sin(ALPHA), rel=1e-12)
    assert m["thrust_axis_true_N"] == pytest.approx(F * math.cos(ALPHA), rel=1e-12)
    assert m["thrust_error_peak_pct"] == pytest.approx(3.0, abs=1e-9)
    assert m["thrust_error_peak_time_s"] == pytest.approx(3.0, abs=1e-9)
    assert m["thrust_error_final_pct"] == pytest.approx(1.25, abs=1e-9)
    assert m["thrust_sigma_final_raan_pct"] == pytest.approx(1.0, abs=1e-9)
    assert m["thrust_error_final_accel_pct"] == pytest.approx(0.0, abs=1e-9)
    # consecutive-estimate steps: 1 %/s while rising, 0.25 %/s after, 0.25 % at cut-off
    assert m["thrust_error_step_max_early_pct"] == pytest.approx(1.0, abs=1e-9)
    assert m["thrust_error_absmax_first_half_pct"] == pytest.approx(3.0, abs=1e-9)
    assert "thrust_error_final_along_pct" not in m
