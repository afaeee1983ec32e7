"""Continuous–discrete orbit EKF on r, v in ECI with full-state GPS updates.

Owns the onboard orbit estimate of seed thesis 000 §3.2 (Eqs. 11–19): the state
x = [r_eci_m; v_eci_mps] is propagated with the onboard model f (zonal J2–J6,
exponential drag, commanded along-track thrust; Eq. 14) and the covariance with
the Riccati equation Ṗ = F P + P Fᵀ + G Q Gᵀ (Eq. 15), F = [[0, I], [A, 0]] with A
the two-body + J2 + J3 gravity gradient and G = [[0], [I]] (Eq. 16).  The Riccati
equation is replaced by its exact discrete equivalent over the (short) step,
P ← Φ P Φᵀ + Q_d with Φ = I + F Δt + F²Δt²/2 and Q_d the Van Loan integral of
G Q Gᵀ to O(Δt³).  The update is the linear Kalman update of Eqs. 17–19 with
H = I₆, written in Joseph form for symmetry.  Q is a continuous spectral density
q² [m²/s³] on each velocity axis; R is diag(σ_r² I, σ_v² I) with σ = e/√3 from
the receiver's RMS magnitudes (extract-000 §4).  filterpy's KalmanFilter is not
used: its predict is linear and its per-call overhead (~50 µs) exceeds the whole
budget of a 10 Hz step over a 5·10⁷-step mission; the numba kernels below are
the same equations, bit-reproducible and allocation-light.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from firmware_sim.orbit.models import P_CDA_M, ForceModelSpec, gravity_gradient, rk4_step

# Seed thesis 000 B5.4: SGR-05U RMS magnitudes e_r = 12.35 m, e_v = 0.154 m/s.
GPS_RMS_POS_M = 12.35
GPS_RMS_VEL_MPS = 0.154
# Spectral density √q on each velocity axis that reproduces seed 000 §5.3
# (extract-000 §4 reproduction table: q ≈ 2–2.5e−7 km s^-1.5).
Q_SQRT_DEFAULT = 2.5e-4  # m s^-1.5


@dataclass(frozen=True)
class OrbitEkfSpec:
    """Frozen filter tuning.  ``q_sqrt_m_s1p5``: √ of the continuous white
    acceleration spectral density per velocity axis; ``sigma_r_m``/``sigma_v_mps``
    per-axis GPS noise; ``force``: the onboard force model."""
    force: ForceModelSpec = ForceModelSpec()
    q_sqrt_m_s1p5: float = Q_SQRT_DEFAULT
    sigma_r_m: float = GPS_RMS_POS_M / np.sqrt(3.0)
    sigma_v_mps: float = GPS_RMS_VEL_MPS / np.sqrt(3.0)
    R: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        R = np.diag([self.sigma_r_m ** 2] * 3 + [self.sigma_v_mps ** 2] * 3)
        R.setflags(write=False)
        object.__setattr__(self, "R", R)


@dataclass
class OrbitEkfState:
    """Mutable filter state: epoch ``t_s`` (s since the run epoch), ``x`` =
    [r_eci_m, v_eci_mps] (6,), covariance ``P`` (6, 6) in m, m/s."""
    t_s: float
    x: np.ndarray
    P: np.ndarray

    @classmethod
    def initial(cls, t_s, r_eci_m, v_eci_mps, sigma_r0_m=0.0, sigma_v0_mps=0.0):
        """State at ``t_s`` with a diagonal initial covariance (seed 000 leaves P₀
        open; extract-000 §4 finds P₀ ≈ 0 reproduces the thesis transient)."""
        x = np.concatenate([np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float)])
        P = np.diag([sigma_r0_m ** 2] * 3 + [sigma_v0_mps ** 2] * 3)
        return cls(float(t_s), x, P)


class GpsUpdate(NamedTuple):
    """Innovation y − x⁻ (6,), its covariance S (6, 6) and the normalised
    innovation squared NIS = νᵀ S⁻¹ ν (χ² with 6 dof for a consistent filter)."""
    innovation: np.ndarray
    S: np.ndarray
    nis: float


@njit(cache=True)
def _matmul6(A, B):
    """A B for 6×6 matrices, summed in index order (no BLAS: the same bits wherever
    the kernel runs)."""
    out = np.zeros((6, 6))
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for k in range(6):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc
    return out


@njit(cache=True)
def _predict_kernel(x, P, p, a_t_mps2, dt, q):
    """x⁺ = RK4(f), P⁺ = Φ P Φᵀ + Q_d (seed 000 Eqs. 14–16 in discrete form).

    F = [[0, I], [A, 0]] gives F² = [[A, 0], [0, A]], so Φ = I + F Δt + F² Δt²/2 is
    [[I + A Δt²/2, I Δt], [A Δt, I + A Δt²/2]] (exact to O(Δt³)); Van Loan's
    Q_d = ∫ Φ(s) G Q Gᵀ Φ(s)ᵀ ds with G Q Gᵀ = diag(0, q² I) is, to the same order,
    [[q²Δt³/3 I, q²Δt²/2 I], [q²Δt²/2 I, q²Δt I]]. The products are written out
    (6×6, no BLAS call, no temporaries beyond the result): a tenth of the cost of the
    matrix expressions, the same sums in the same order wherever it runs."""
    A = gravity_gradient(x[0:3], p)
    h = 0.5 * dt * dt
    Phi = np.zeros((6, 6))
    for i in range(3):
        Phi[i, i] = 1.0
        Phi[3 + i, 3 + i] = 1.0
        Phi[i, 3 + i] = dt
        for j in range(3):
            Phi[i, j] += h * A[i, j]
            Phi[3 + i, 3 + j] += h * A[i, j]
            Phi[3 + i, j] = dt * A[i, j]
    Pn = _matmul6(_matmul6(Phi, P), Phi.T)
    qq = q * q
    for i in range(3):
        Pn[i, i] += qq * dt ** 3 / 3.0
        Pn[i, 3 + i] += qq * dt * dt / 2.0
        Pn[3 + i, i] += qq * dt * dt / 2.0
        Pn[3 + i, 3 + i] += qq * dt
    for i in range(6):
        for j in range(i + 1, 6):
            s = 0.5 * (Pn[i, j] + Pn[j, i])
            Pn[i, j] = s
            Pn[j, i] = s
    return rk4_step(x, p, a_t_mps2, dt), Pn


@njit(cache=True)
def update_kernel(x, P, y, R):
    """Kalman update with H = I₆ (seed 000 Eqs. 17–19), Joseph form."""
    nu = y - x
    S = P + R
    Si = np.linalg.inv(S)
    K = P @ Si
    IK = np.eye(6) - K
    Pn = IK @ P @ IK.T + K @ R @ K.T
    Pn = 0.5 * (Pn + Pn.T)
    return x + K @ nu, Pn, nu, S, nu @ Si @ nu


@njit(cache=True)
def predict_kernel(x, P, p, cd_area_m2, mass_nominal_kg, mass_kg, thrust_t_N, dt, q):
    """`_predict_kernel` with the ballistic coefficient and the thrust acceleration of
    the current wet mass (the drag's C_d S/m follows the propellant, seed 000 §2.3)."""
    pp = p.copy()
    m = mass_nominal_kg
    if mass_kg != mass_nominal_kg:
        m = mass_kg
        pp[P_CDA_M] = cd_area_m2 / m
    return _predict_kernel(x, P, pp, thrust_t_N / m, dt, q)


def predict(spec: OrbitEkfSpec, state: OrbitEkfState, dt_s: float,
            thrust_t_N: float = 0.0, mass_kg: float | None = None) -> None:
    """Propagate ``state`` in place by ``dt_s`` with the commanded thrust
    ``thrust_t_N`` along T̂ (negative = retrograde) held constant (zero-order
    hold, seed 000 §3.1).  ``mass_kg`` (current wet mass) sets both the thrust
    acceleration and the drag's C_d S/m; it defaults to the force model's mass."""
    f = spec.force
    state.x, state.P = predict_kernel(state.x, state.P, f.packed, f.cd_area_m2, f.mass_kg,
                                      f.mass_kg if mass_kg is None else float(mass_kg), float(thrust_t_N),
                                      float(dt_s), spec.q_sqrt_m_s1p5)
    state.t_s += dt_s


def update_gps(spec: OrbitEkfSpec, state: OrbitEkfState, r_eci_m, v_eci_mps) -> GpsUpdate:
    """Full-state GPS update in place (the fix must be at ``state.t_s``, already
    rotated to ECI, e.g. with ``firmware_sim.onboard.frames.ecef_to_eci``)."""
    y = np.concatenate([np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float)])
    state.x, state.P, nu, S, nis = update_kernel(state.x, state.P, y, spec.R)
    return GpsUpdate(nu, S, float(nis))
