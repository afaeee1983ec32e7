"""Thrust determination from the accelerometer.

Owns the direct estimate F = m (⟨a_meas·f̂⟩ − a_drag·f̂): the mean specific force
measured along the thrust axis f̂ during the burn, times the mass, minus the
drag acceleration predicted by the onboard model along the same axis (the
accelerometer senses every non-gravitational force).  1σ: white noise σ_a per
sample averaged over n samples, accelerometer bias σ_b, the drag-model
uncertainty σ_drag and the mass uncertainty.
"""
from __future__ import annotations

import numpy as np

from firmware_sim.thrust.estimate import ThrustEstimate, make_estimate


def accel_thrust(a_meas_body_mps2, thrust_axis_body, mass_kg: float,
                 a_drag_body_mps2=(0.0, 0.0, 0.0), sigma_a_mps2=0.0,
                 sigma_bias_mps2=0.0, sigma_drag_mps2=0.0, sigma_mass_kg=0.0,
                 truth_N=None) -> ThrustEstimate:
    """F [N] from accelerometer samples (n, 3) in body axes during the burn."""
    a = np.asarray(a_meas_body_mps2, float).reshape(-1, 3)
    fhat = np.asarray(thrust_axis_body, float)
    fhat = fhat / np.linalg.norm(fhat)
    a_mean = float(np.mean(a @ fhat))
    a_drag = float(np.asarray(a_drag_body_mps2, float) @ fhat)

    def f(x):
        return x[2] * (x[0] - x[1])

    sig_mean = np.hypot(sigma_a_mps2 / np.sqrt(a.shape[0]), sigma_bias_mps2)
    return make_estimate(f, (a_mean, a_drag, mass_kg),
                         (sig_mean, sigma_drag_mps2, sigma_mass_kg), truth_N)
