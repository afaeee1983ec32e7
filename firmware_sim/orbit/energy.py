"""Energy-hold thrust controller of seed thesis 000 §3.1 (Eqs. 4–10).

Owns the along-track thrust command that holds the specific mechanical energy
of a target orbit: E = ½v² − (μ/r)[1 − Σ J_l (R_E/r)^l P_l(z/r)] (Eq. 4, l = 2..6,
inertial speed), the energy error and the proportional law of Eq. 10 with its
clamp to [T_min, T_max].  Sign convention: the error is reported as
``e_minus_et = E_est − E_t`` (the sign of seed 000 §5.3 / Fig. 16, extract-000
§5 "Sign convention"); the thrust law uses the deficit ΔE = E_t − E_est of Eq. 5,
so positive ΔE means more thrust.  The gain is a parameter in one of two forms,
because the printed C = 40 cannot reproduce the thesis (extract-000 §5, "Major
inconsistency"):

* ``"normalised"`` (Eq. 10 as printed): T = C · T_max · ΔE / |E_t|; the thesis
  behaviour needs C_eff ≈ 8·10⁵ with energies in m²/s² (extract-000 §9);
* ``"absolute"``: T = K · ΔE, K in N per m²/s² (≈ 4.6e−6 reproduces the thesis).

The command is a force along +T̂ of the estimated velocity (Phase II); the
controller keeps no state (10 Hz, zero-order hold by the caller).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from firmware_sim.orbit.models import MU_EARTH_M3PS2, ForceModelSpec, specific_energy, specific_energy_kernel


@dataclass(frozen=True)
class EnergyControllerSpec:
    """Frozen controller constants.  ``target_energy_m2ps2`` is E_t (Eq. 4 of the
    target orbit, computed once: :func:`target_energy`); ``gain`` is C
    (``gain_form="normalised"``) or K [N/(m²/s²)] (``"absolute"``)."""
    target_energy_m2ps2: float
    gain: float = 8.0e5
    gain_form: str = "normalised"
    t_min_N: float = 0.060e-3
    t_max_N: float = 0.175e-3
    force: ForceModelSpec = ForceModelSpec()
    # +1: the thruster pushes along +T̂ and the law raises the energy to E_t (Phase II);
    # −1: along −T̂, the law lowers it (seed 000 Phase I, the deorbit at full thrust)
    direction: float = 1.0

    def __post_init__(self):
        if self.gain_form not in ("normalised", "absolute"):
            raise ValueError("gain_form must be 'normalised' or 'absolute'")


class EnergyCommand(NamedTuple):
    """``thrust_t_N``: clamped thrust along +T̂; ``e_minus_et_m2ps2``: E_est − E_t;
    ``thrust_unclamped_N``: the law before the clamp."""
    thrust_t_N: float
    e_minus_et_m2ps2: float
    thrust_unclamped_N: float


def energy_sigma_m2ps2(x, P, mu_m3ps2: float = MU_EARTH_M3PS2) -> float:
    """1σ of the specific energy of an orbit estimate x = [r, v] with covariance P:
    √(gᵀ P g), g = ∂E/∂x = [μ r / |r|³, v] (the point-mass gradient: the zonal terms
    change it by ~1e-3, far below what a σ needs), correlations between r and v kept."""
    x = np.asarray(x, float)
    r = x[:3]
    g = np.concatenate([mu_m3ps2 * r / float(r @ r) ** 1.5, x[3:]])
    return float(np.sqrt(max(0.0, float(g @ np.asarray(P, float) @ g))))


def target_reached(e_est_m2ps2: float, e_t_m2ps2: float, direction: float) -> bool:
    """Whether the law has brought the estimated energy to the target: down to it when
    the thruster points against the velocity (direction −1, the deorbit), up to it
    when along it (+1)."""
    return direction * (e_t_m2ps2 - e_est_m2ps2) <= 0.0


def target_energy(r_eci_m, v_eci_mps, force: ForceModelSpec = ForceModelSpec()) -> float:
    """E_t [m²/s²] of the target orbit's state (seed thesis 000 Eq. 4)."""
    return specific_energy(r_eci_m, v_eci_mps, force)


@njit(cache=True)
def energy_thrust_kernel(e_t, gain, normalised, t_min, t_max, r, v, p, direction):
    """(clamped thrust, E_est − E_t, unclamped thrust) of seed thesis 000 Eq. 10; the
    one implementation of the law (the compiled long-mission loop calls it too)."""
    e_est = specific_energy_kernel(r, v, p)
    delta_e = e_t - e_est                               # Eq. 5: deficit > 0 → thrust
    if normalised:
        t_cmd = gain * t_max * delta_e / abs(e_t)       # Eq. 10
    else:
        t_cmd = gain * delta_e
    if direction < 0:
        t_cmd = -t_cmd                                  # thrusting along −T̂ lowers the energy
    t_clamped = min(t_max, max(t_min, t_cmd))
    return t_clamped, -delta_e, t_cmd


def energy_thrust(spec: EnergyControllerSpec, r_eci_m, v_eci_mps) -> EnergyCommand:
    """Thrust command of seed thesis 000 Eq. 10 from the estimated state."""
    t_clamped, e_minus, t_cmd = energy_thrust_kernel(
        spec.target_energy_m2ps2, spec.gain, spec.gain_form == "normalised", spec.t_min_N, spec.t_max_N,
        np.asarray(r_eci_m, dtype=float), np.asarray(v_eci_mps, dtype=float), spec.force.packed, spec.direction)
    return EnergyCommand(float(t_clamped), float(e_minus), float(t_cmd))
