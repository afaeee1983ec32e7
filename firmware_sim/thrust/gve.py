"""Thrust determination from orbit changes via the Gauss variational equations.

Owns the two orbit-change estimators of the thrust-characterisation manoeuvres:

* out-of-plane (RAAN) burn, seed thesis 001 Eq. 3.4 — the integral of Gauss's
  dΩ/dt = r sinθ f_h/(h sin i) (Eq. 2.4) over the burn with the J2 nodal term
  (Eq. 2.20) removed analytically, evaluated with the current osculating r, h, i
  (the choice that reproduces the thesis' electric-mode peak, extract-001 §9);
* along-track burn, from the change of specific mechanical energy: Gauss's
  da/dt = 2a² v f_T/μ (the NTW form of the variational equation for a) is dE/dt = v f_T for
  E = −μ/2a; with the zonal potential of seed thesis 000 Eq. 4 the energy is an
  exact integral of the gravity field, so E_f − E_i = (F/m)∫|v|dt + W_drag/m and
  F = m (ΔE − W_drag/m)/∫|v|dt holds without the osculating-a oscillation of J2.

Each returns a :class:`ThrustEstimate` with the 1σ propagated from the input
errors (GPS-derived elements or states) and, when a truth is given, the error.
"""
from __future__ import annotations

import numpy as np

from firmware_sim.orbit.elements import Elements
from firmware_sim.orbit.models import (ForceModelSpec, MU_EARTH_M3PS2, R_EARTH_M, J_ZONAL,
                                       drag_accel, specific_energy)
from firmware_sim.thrust.estimate import ThrustEstimate, make_estimate


def raan_thrust(el_start: Elements, el_now: Elements, mass_kg: float,
                sigma_raan_rad=0.0, sigma_u_rad=0.0, sigma_i_rad=0.0,
                sigma_mass_kg=0.0, truth_N=None, mu=MU_EARTH_M3PS2,
                j2=J_ZONAL[0], r_earth_m=R_EARTH_M) -> ThrustEstimate:
    """Orbit-normal thrust F_h [N] from the RAAN change between the start of the
    burn and now (seed thesis 001 Eq. 3.4).  σ inputs apply to each element
    (Ω and θ at both ends, i, mass)."""
    h, r = el_now.h_m2ps, el_now.r_m

    def f(x):
        raan_i, raan_f, th_i, th_f, inc, m = x
        j2_term = (3.0 * mu * j2 * r_earth_m ** 2 * np.cos(inc) / (2.0 * h * h * r)
                   * (th_f - np.sin(th_f) * np.cos(th_f) - th_i + np.sin(th_i) * np.cos(th_i)))
        d_raan = np.angle(np.exp(1j * (raan_f - raan_i)))   # wrap to (−π, π]
        return (h * h * m * np.sin(inc) / (r ** 3 * (np.cos(th_i) - np.cos(th_f)))
                * (d_raan + j2_term))

    th_i = el_start.u_rad
    th_f = th_i + np.angle(np.exp(1j * (el_now.u_rad - th_i))) % (2 * np.pi)
    x = (el_start.raan_rad, el_now.raan_rad, th_i, th_f, el_now.i_rad, mass_kg)
    sig = (sigma_raan_rad, sigma_raan_rad, sigma_u_rad, sigma_u_rad, sigma_i_rad, sigma_mass_kg)
    return make_estimate(f, x, sig, truth_N)


def along_track_thrust(t_s, r_eci_m, v_eci_mps, mass_kg: float,
                       force: ForceModelSpec = ForceModelSpec(drag=False),
                       sigma_r_m=0.0, sigma_v_mps=0.0, sigma_mass_kg=0.0,
                       truth_N=None) -> ThrustEstimate:
    """Along-track thrust F_T [N] from states sampled over the burn (t_s (n,),
    r (n,3), v (n,3), e.g. 1 Hz GPS fixes in ECI): F = m(ΔE − W_drag/m)/∫|v|dt.
    The drag work uses ``force``'s drag model (off by default).  σ: per-axis
    noise of the first and last fixes (the integral of |v| is insensitive)."""
    t = np.asarray(t_s, float)
    r = np.asarray(r_eci_m, float)
    v = np.asarray(v_eci_mps, float)
    speed = np.linalg.norm(v, axis=1)
    s_int = float(np.trapezoid(speed, t))
    if force.drag:
        p = force.packed
        power = np.array([drag_accel(r[k], v[k], p) @ v[k] for k in range(len(t))])
        w_drag = float(np.trapezoid(power, t))          # specific drag work [m²/s²]
    else:
        w_drag = 0.0

    def f(x):
        e_i = specific_energy(x[0:3], x[3:6], force)
        e_f = specific_energy(x[6:9], x[9:12], force)
        return x[12] * (e_f - e_i - w_drag) / s_int

    x = np.concatenate([r[0], v[0], r[-1], v[-1], [mass_kg]])
    sig = np.array([sigma_r_m] * 3 + [sigma_v_mps] * 3 + [sigma_r_m] * 3
                   + [sigma_v_mps] * 3 + [sigma_mass_kg])
    return make_estimate(f, x, sig, truth_N)


def raan_thrust_coast_referenced(t_s, el_coast, el_now: Elements, mass_kg: float,
                                 sigma_raan_rad=0.0, sigma_mass_kg=0.0,
                                 truth_N=None) -> ThrustEstimate:
    """Orbit-normal thrust from the RAAN change relative to a coasting reference.

    ``el_coast`` is the sequence of osculating elements of the onboard model
    propagated *without* thrust from the burn-start state, at times ``t_s``
    (the last equal to the epoch of ``el_now``, the thrusting orbit).  The
    natural (J2…) drift is Ω_coast(t_f) − Ω(t_i), so no analytic J2 term is
    needed, and Gauss's Eq. 2.4 integrated along the coasting arc gives
        ΔΩ_thrust = F_h/m · ∫ r sinθ/(h sin i) dt,
    evaluated by the trapezoidal rule.  Compared with Eq. 3.4 this removes the
    J2 residual and the thrust's own dω/dt (Eq. 2.5) from θ, which bias Eq. 3.4
    by a few 0.1 % for a 0.25 N burn (extract-001 §9)."""
    t = np.asarray(t_s, float)
    g = np.array([e.r_m * np.sin(e.u_rad) / (e.h_m2ps * np.sin(e.i_rad)) for e in el_coast])
    sens = float(np.trapezoid(g, t))
    d_coast = np.angle(np.exp(1j * (el_coast[-1].raan_rad - el_coast[0].raan_rad)))

    def f(x):
        raan_i, raan_f, m = x
        d_raan = np.angle(np.exp(1j * (raan_f - raan_i)))
        return m * (d_raan - d_coast) / sens

    return make_estimate(f, (el_coast[0].raan_rad, el_now.raan_rad, mass_kg),
                         (sigma_raan_rad, sigma_raan_rad, sigma_mass_kg), truth_N)
