"""Unscented orbit filter on r, v in ECI with full-state GPS updates: the alternative to the EKF.

Owns an orbit estimator with the EKF's interface (firmware_sim.orbit.ekf: a spec, a
state with ``t_s``, ``x``, ``P``, ``predict(spec, state, dt_s, thrust_t_N, mass_kg)``
and ``update_gps(spec, state, r, v) -> GpsUpdate``) built on filterpy's
UnscentedKalmanFilter with Van der Merwe's scaled sigma points. The model is the
EKF's own: the sigma points are propagated through the same RK4 step of the onboard
force model (``models.rk4_step``: zonal gravity, exponential drag with the current
wet mass, along-track thrust), the process noise is the EKF's discrete Q_d of a white
acceleration of density q² per axis, and the measurement is the full state with the
EKF's R. Where the EKF linearises the gravity about the estimate (its Φ from the J2/J3
gradient), the UKF carries the spread through the full model, so on the same fixes
the two differ only by what the linearisation drops: docs/validation.md compares them
on one open-loop orbit (bench.validation.measures.run_orbit_filter_comparison).

``select_orbit_filter`` is the one place a configuration key ("ekf" | "ukf") picks
the estimator: the scenario's ``[fsw] orbit_filter`` reaches it through the flight
software's configuration and its estimation stage. The EKF stays the default: its compiled kernels fit a 10 Hz step of a mission, the
UKF's 13 propagations per step through Python do not.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from firmware_sim.orbit import ekf
from firmware_sim.orbit.ekf import GpsUpdate, OrbitEkfSpec
from firmware_sim.orbit.models import P_CDA_M, rk4_step

# Van der Merwe's scaling. alpha = 1, kappa = 0 put the sigma points at √n σ (about 30 m
# for a GPS-sized covariance, where the orbit model is linear to far below a millimetre)
# with no negative weight but the centre's, so the predicted covariance stays positive
# definite; a small alpha's weights of ±10² cancel 7e6 m states to 1e-6 m for nothing.
# beta = 2 is optimal for a Gaussian prior.
UKF_ALPHA = 1.0
UKF_BETA = 2.0
UKF_KAPPA = 0.0
# The smallest initial standard deviation the sigma points can be drawn from (P₀ = 0,
# which the EKF accepts, has no square root): 1 mm and 1 µm/s, far below any GPS fix.
SIGMA_FLOOR_R_M = 1e-3
SIGMA_FLOOR_V_MPS = 1e-6


@dataclass(frozen=True)
class OrbitUkfSpec(OrbitEkfSpec):
    """The EKF's tuning (force model, √q, GPS σ) plus the sigma-point scaling."""
    alpha: float = UKF_ALPHA
    beta: float = UKF_BETA
    kappa: float = UKF_KAPPA

    @classmethod
    def of(cls, spec: OrbitEkfSpec) -> "OrbitUkfSpec":
        """The UKF on an EKF's tuning (the flight software's model block holds one)."""
        if isinstance(spec, cls):
            return spec
        return cls(force=spec.force, q_sqrt_m_s1p5=spec.q_sqrt_m_s1p5, sigma_r_m=spec.sigma_r_m,
                   sigma_v_mps=spec.sigma_v_mps)


def _fx(x, dt, p, a_t_mps2):
    return rk4_step(np.asarray(x, float), p, a_t_mps2, dt)


def _hx(x):
    return np.asarray(x, float)


def _cholesky(P):
    """Upper-triangular square root U (P = Uᵀ U) of the symmetrised covariance:
    filterpy draws the sigma points from U's rows."""
    return np.linalg.cholesky(0.5 * (P + P.T)).T


class OrbitUkfState:
    """Mutable filter state: epoch ``t_s`` (s since the run epoch), ``x`` =
    [r_eci_m, v_eci_mps] (6,), covariance ``P`` (6, 6): the EKF state's fields, held
    in the filterpy filter that carries the sigma points."""

    def __init__(self, spec: OrbitUkfSpec, t_s: float, x, P):
        # imported here: a flight software on the EKF never pays filterpy's import
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
        points = MerweScaledSigmaPoints(6, alpha=spec.alpha, beta=spec.beta, kappa=spec.kappa,
                                        sqrt_method=_cholesky)
        self.filter = UnscentedKalmanFilter(dim_x=6, dim_z=6, dt=1.0, hx=_hx, fx=_fx, points=points)
        self.filter.x = np.asarray(x, float).copy()
        self.filter.P = np.asarray(P, float).copy()
        self.filter.R = spec.R.copy()
        self.t_s = float(t_s)

    @classmethod
    def initial(cls, spec: OrbitUkfSpec, t_s, r_eci_m, v_eci_mps, sigma_r0_m=0.0, sigma_v0_mps=0.0):
        """As OrbitEkfState.initial, the initial σ floored at SIGMA_FLOOR_* (P₀ needs a
        square root)."""
        x = np.concatenate([np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float)])
        sr, sv = max(sigma_r0_m, SIGMA_FLOOR_R_M), max(sigma_v0_mps, SIGMA_FLOOR_V_MPS)
        return cls(spec, t_s, x, np.diag([sr ** 2] * 3 + [sv ** 2] * 3))

    @classmethod
    def of(cls, spec: OrbitUkfSpec, state) -> "OrbitUkfState":
        """An EKF state (e.g. restored from the persisted state) carried on by the UKF,
        its covariance floored as in `initial`."""
        floor = np.diag([SIGMA_FLOOR_R_M ** 2] * 3 + [SIGMA_FLOOR_V_MPS ** 2] * 3)
        return cls(spec, state.t_s, state.x, np.asarray(state.P, float) + floor)

    # settable, as the EKF state's fields: the flight software's guard restores them
    @property
    def x(self) -> np.ndarray:
        return self.filter.x

    @x.setter
    def x(self, value) -> None:
        self.filter.x = np.asarray(value, float)

    @property
    def P(self) -> np.ndarray:
        return self.filter.P

    @P.setter
    def P(self, value) -> None:
        self.filter.P = np.asarray(value, float)


def process_noise(q_sqrt_m_s1p5: float, dt_s: float) -> np.ndarray:
    """The EKF's discrete Q_d of a white acceleration q² per axis over dt (Van Loan,
    firmware_sim.orbit.ekf._predict_kernel)."""
    qq = q_sqrt_m_s1p5 ** 2
    Q = np.zeros((6, 6))
    for i in range(3):
        Q[i, i] = qq * dt_s ** 3 / 3.0
        Q[i, 3 + i] = Q[3 + i, i] = qq * dt_s ** 2 / 2.0
        Q[3 + i, 3 + i] = qq * dt_s
    return Q


def predict(spec: OrbitUkfSpec, state: OrbitUkfState, dt_s: float,
            thrust_t_N: float = 0.0, mass_kg: float | None = None) -> None:
    """Propagate ``state`` in place by ``dt_s`` (as firmware_sim.orbit.ekf.predict):
    the sigma points through the onboard RK4 step with the thrust ``thrust_t_N`` along
    T̂ and the drag's C_d S/m of the wet mass ``mass_kg``."""
    f = spec.force
    p = f.packed
    m = f.mass_kg if mass_kg is None else float(mass_kg)
    if m != f.mass_kg:
        p = p.copy()
        p[P_CDA_M] = f.cd_area_m2 / m
    state.filter.Q = process_noise(spec.q_sqrt_m_s1p5, dt_s)
    state.filter.predict(dt=float(dt_s), p=p, a_t_mps2=float(thrust_t_N) / m)
    state.t_s += dt_s


def update_gps(spec: OrbitUkfSpec, state: OrbitUkfState, r_eci_m, v_eci_mps) -> GpsUpdate:
    """Full-state GPS update in place (as firmware_sim.orbit.ekf.update_gps)."""
    z = np.concatenate([np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float)])
    state.filter.update(z, R=spec.R)
    nu, S = np.array(state.filter.y, float), np.array(state.filter.S, float)
    return GpsUpdate(nu, S, float(nu @ np.linalg.solve(S, nu)))


class OrbitFilter(NamedTuple):
    """An orbit estimator as the flight software's orbit stage uses one."""
    name: str
    spec: Callable          # spec class: OrbitEkfSpec or OrbitUkfSpec
    initial: Callable       # (spec, t_s, r, v, sigma_r0, sigma_v0) -> state
    predict: Callable       # (spec, state, dt_s, thrust_t_N, mass_kg) -> None
    update_gps: Callable    # (spec, state, r, v) -> GpsUpdate


def _ekf_initial(spec, t_s, r, v, sigma_r0_m=0.0, sigma_v0_mps=0.0):
    return ekf.OrbitEkfState.initial(t_s, r, v, sigma_r0_m, sigma_v0_mps)


# the EKF's functions looked up at each call: a test's or a tool's replacement of
# firmware_sim.orbit.ekf.predict / update_gps reaches the flight software as before
def _ekf_predict(*args, **kwargs):
    return ekf.predict(*args, **kwargs)


def _ekf_update_gps(*args, **kwargs):
    return ekf.update_gps(*args, **kwargs)


ORBIT_FILTERS = {
    "ekf": OrbitFilter("ekf", OrbitEkfSpec, _ekf_initial, _ekf_predict, _ekf_update_gps),
    "ukf": OrbitFilter("ukf", OrbitUkfSpec, OrbitUkfState.initial, predict, update_gps),
}


def select_orbit_filter(name: str) -> OrbitFilter:
    """The orbit estimator a configuration names ("ekf", the default, or "ukf")."""
    try:
        return ORBIT_FILTERS[name]
    except KeyError:
        raise ValueError(f"orbit filter {name!r} is not one of {sorted(ORBIT_FILTERS)}: "
                         "set fsw.orbit_filter to \"ekf\" or \"ukf\"") from None
