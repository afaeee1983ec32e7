"""Thrust determination from the spin-up of the attitude-change manoeuvre.

Owns seed thesis 001 Eq. 3.9: a thruster offset ℓ from the centre of mass gives
a torque ℓF about the axis perpendicular to the offset and the thrust, so with
constant thrust I₂ Δω = ℓ F Δt and F = I₂ (ω_f − ω_i)/(ℓ (t_f − t_i)).  Rates come
from the gyro (its noise and bias enter as σ_ω), I₂ and ℓ from the spacecraft
spec (their uncertainties as σ_I, σ_ℓ).  Gyroscopic coupling and disturbance
torques are neglected, as in the thesis.
"""
from __future__ import annotations

from firmware_sim.thrust.estimate import ThrustEstimate, make_estimate


def spinup_thrust(w_i_radps: float, w_f_radps: float, t_i_s: float, t_f_s: float,
                  inertia_axis_kgm2: float, lever_m: float,
                  sigma_w_radps=0.0, sigma_inertia_kgm2=0.0, sigma_lever_m=0.0,
                  sigma_t_s=0.0, truth_N=None) -> ThrustEstimate:
    """F [N] from the change of body rate about the torque axis (Eq. 3.9)."""
    def f(x):
        wi, wf, ti, tf, inertia, lever = x
        return inertia * (wf - wi) / (lever * (tf - ti))

    x = (w_i_radps, w_f_radps, t_i_s, t_f_s, inertia_axis_kgm2, lever_m)
    sig = (sigma_w_radps, sigma_w_radps, sigma_t_s, sigma_t_s, sigma_inertia_kgm2, sigma_lever_m)
    return make_estimate(f, x, sig, truth_N)
