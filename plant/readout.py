"""What a plant reports: its state in named views, the truth sample of the tick, and
queries of the force model and the energy at the state now.

`TruthReadout` is the read side of `Plant` (a mixin over the plant's block `P` and
MuJoCo state): the `TruthSample` of the tick (`truth()`, one compiled fill,
tick.truth_fill), the block's tick-held environment as named properties, the wrench
and the specific energy in the plant's own gravity model. `specific_energy_at` gives
that energy without a plant, for a target orbit.
"""

from __future__ import annotations

import math

import erfa
import numpy as np

from plant import forces
from plant.attitude import quat_to_matrix
from plant.config import GRAVITY_MODELS, EnvironmentConfig
from plant.constants import GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M
from plant.environment import frames, geomagnetic, gravity
from plant.environment.time import Epoch, decimal_year
from plant.truth import TruthSample

_object_new = object.__new__


def specific_energy_at(env: EnvironmentConfig, epoch: Epoch, r_eci_m, v_eci_mps) -> float:
    """E = v^2/2 - U of a state (GCRF) in the gravity model `env` chooses, with the
    frames at `epoch` as a plant starting there holds them (Plant.specific_energy_m2ps2
    without a plant): for the energy of a target orbit compared with the truth's."""
    if env.gravity not in GRAVITY_MODELS:
        raise ValueError(f"environment.gravity: unknown model {env.gravity!r} (expected pointmass, zonal or sh)")
    model = GRAVITY_MODELS[env.gravity]
    tt1, tt2 = epoch.jd_tt_parts(0)
    c = np.ascontiguousarray(erfa.c2i06a(tt1, tt2))
    era = frames.earth_rotation_angle(epoch.jd1_utc, epoch.jd2_utc)
    pole = c
    if env.pole_frame == "eci":
        # as env_update: the identity pole, the angle of GCRF x in the Earth-fixed frame
        pole = np.eye(3)
        ce, se = math.cos(era), math.sin(era)
        era = math.atan2(ce * c[0, 1] + se * c[1, 1], ce * c[0, 0] + se * c[1, 0])
    n = env.sh_degree if model == 2 else 0
    cs = np.zeros((2, n + 1, n + 1))
    mu, r_eq = GM_EARTH_M3PS2, R_EQ_EGM96_M
    if model == 2:
        field = gravity.load_jgm3(n)
        cs[0], cs[1], mu, r_eq = field.c, field.s, field.mu, field.r_eq
    j = np.ascontiguousarray(J_ZONAL_EGM96[:1 + env.zonal_degree]) if model == 1 else np.zeros(1)
    r = np.asarray(r_eci_m, dtype=float)
    v = np.asarray(v_eci_mps, dtype=float)
    u = gravity.potential_model_kernel(model, r, np.ascontiguousarray(pole).ravel(), era, mu, r_eq, j,
                                       cs[0], cs[1], n)
    return float(0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) - u)


class TruthReadout:
    """The read side of `Plant` (a mixin: it reads the plant's block `P` and state)."""

    @property
    def t_us(self) -> int:
        """Sim time since the scenario epoch (integer microseconds)."""
        return int(self.P[forces.T_US])

    @property
    def tick(self) -> int:
        return int(self.P[forces.T_US]) // self.tick_us

    @property
    def wheel_torque(self) -> np.ndarray:
        """Motor torque each wheel delivers over the current tick (N m)."""
        return self.P[forces.WHEEL_TORQUE:forces.WHEEL_TORQUE + self.n_wheels]

    @property
    def x(self) -> np.ndarray:
        """Orbit fidelity: the CoM state [r, v] (GCRF), a view into the block."""
        return self.P[forces.X_ORBIT:forces.X_ORBIT + 6]

    @property
    def R_ib(self) -> np.ndarray:
        """Orbit fidelity: the attitude (body -> GCRF) held over the last tick."""
        return self.P[forces.R_IB:forces.R_IB + 9].reshape(3, 3).copy()

    @property
    def r_origin(self) -> np.ndarray:
        return self.P[forces.R_ORIGIN:forces.R_ORIGIN + 3].copy()

    @property
    def v_origin(self) -> np.ndarray:
        return self.P[forces.V_ORIGIN:forces.V_ORIGIN + 3].copy()

    @property
    def jd_utc(self) -> float:
        return float(self.P[forces.JD_UTC])

    @property
    def R_itrf_gcrf(self) -> np.ndarray:
        return self.P[forces.R_FI:forces.R_FI + 9].reshape(3, 3).copy()

    @property
    def Rdot_itrf_gcrf(self) -> np.ndarray:
        return self.P[forces.RDOT_FI:forces.RDOT_FI + 9].reshape(3, 3).copy()

    @property
    def r_ecef(self) -> np.ndarray:
        return self.P[forces.R_ECEF:forces.R_ECEF + 3].copy()

    @property
    def v_ecef(self) -> np.ndarray:
        return self.P[forces.V_ECEF:forces.V_ECEF + 3].copy()

    @property
    def llh(self) -> np.ndarray:
        """WGS-84 latitude, longitude (rad) and height (m) now."""
        return self.P[forces.LLH:forces.LLH + 3].copy()

    @property
    def altitude_m(self) -> float:
        return float(self.P[forces.ALT])

    @property
    def sun_eci_unit(self) -> np.ndarray:
        return self.P[forces.SUN:forces.SUN + 3].copy()

    @property
    def solar_flux(self) -> float:
        return float(self.P[forces.FLUX])

    @property
    def sun_fraction(self) -> float:
        return float(self.P[forces.SUN_FRAC])

    @property
    def b_eci_nT(self) -> np.ndarray:
        """Truth geomagnetic field at its last refresh (GCRF, nT)."""
        return self.P[forces.B_ECI_NT:forces.B_ECI_NT + 3].copy()

    def attitude_matrix(self) -> np.ndarray:
        """Body -> GCRF rotation now."""
        if self.fidelity == "6dof":
            return quat_to_matrix(self._qpos[3:7])
        return self.R_ib

    def com_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(r_eci_m, v_eci_mps) of the centre of mass."""
        if self.fidelity == "orbit":
            return self.x[0:3].copy(), self.x[3:6].copy()
        r = np.empty(3)
        v = np.empty(3)
        forces.com_state_6dof(self.P, self._qpos, self._qvel, r, v)
        return r, v

    def body_rate(self) -> np.ndarray:
        return self._qvel[3:6].copy() if self.fidelity == "6dof" else np.zeros(3)

    def wheel_speeds(self) -> np.ndarray:
        return self._qvel[6:6 + self.n_wheels].copy() if self.fidelity == "6dof" else np.zeros(self.n_wheels)


    def specific_force_body(self) -> np.ndarray:
        """Non-gravitational specific force at the CoM now (body, m/s^2)."""
        r, v = self.com_state()
        F = np.empty(3); T = np.empty(3); fng = np.empty(3)
        forces.wrench_com(self.P, self.t_us * 1e-6, r, v, self.attitude_matrix(), self.body_rate(), F, T, fng)
        return fng

    def applied_wrench(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F_eci_N, tau_body_Nm, f_ng_body_mps2) of the force model at the state now:
        total force incl. gravity (GCRF) and torque about the CoM (body)."""
        r, v = self.com_state()
        F = np.empty(3); T = np.empty(3); fng = np.empty(3)
        forces.wrench_com(self.P, self.t_us * 1e-6, r, v, self.attitude_matrix(), self.body_rate(), F, T, fng)
        return F, T, fng

    def evaluate_states(self, r_eci_m, v_eci_mps, q_ib):
        """Environment and wrench at n states (n, 3)/(n, 4) at the current instant.

        Returns (F_eci_N, tau_body_Nm, b_body_nT), each (n, 3); see forces.evaluate_states.
        """
        r = np.ascontiguousarray(r_eci_m, dtype=float).reshape(-1, 3)
        v = np.ascontiguousarray(v_eci_mps, dtype=float).reshape(-1, 3)
        q = np.ascontiguousarray(q_ib, dtype=float).reshape(-1, 4)
        F = np.empty_like(r); T = np.empty_like(r); B = np.empty_like(r)
        if self._mag is not None and self.P[forces.YEAR_J0] == math.inf:
            # no field refresh yet (cadence): the coefficients at the instant
            n1 = self._mag.n_max + 1
            self._wmm[4, :n1, :n1], self._wmm[5, :n1, :n1] = geomagnetic.coefficients_at(
                self._mag, decimal_year(self.jd_utc))
        forces.evaluate_states(self.P, self._wmm, r, v, q, F, T, B)
        return F, T, B

    def specific_energy_m2ps2(self, r_eci_m, v_eci_mps) -> float:
        """E = v^2/2 - U of a CoM state (GCRF) in this plant's own Earth gravity model
        (point mass, zonal J2..Jn about its pole, or spherical harmonics) at the instant
        now: constant to integration precision under gravity alone (the pole's slow
        precession and, for harmonics, the Earth's rotation aside). See
        forces.specific_energy."""
        return float(forces.specific_energy(self.P, np.asarray(r_eci_m, dtype=float),
                                            np.asarray(v_eci_mps, dtype=float)))

    def truth(self) -> TruthSample:
        nw = self.n_wheels
        b = np.empty(self._truth_len)
        t_us, jd_utc, sun_fraction, flux, mass, alt = forces.truth_fill(self.P, self._qpos, self._qvel, b)
        o = 22 + 2 * nw
        t_us = int(t_us)
        # the frozen dataclass filled in place, without its per-field __setattr__ (two
        # thirds of its construction time); every field is given (test_plant_fast_paths)
        s = _object_new(TruthSample)
        s.__dict__.update(
            tick=t_us // self.tick_us, t_us=t_us, jd_utc=jd_utc,
            r_eci_m=b[0:3], v_eci_mps=b[3:6], r_ecef_m=b[o:o + 3], v_ecef_mps=b[o + 3:o + 6],
            q_ib=b[6:10], w_body_radps=b[10:13], b_body_nT=b[13:16], sun_body_unit=b[16:19],
            sun_fraction=sun_fraction, solar_flux_Wpm2=flux, f_ng_body_mps2=b[19:22],
            wheel_speed_radps=b[22:22 + nw], wheel_torque_Nm=b[22 + nw:22 + 2 * nw],
            thrust_N=self.thrusters.thrust_N.copy(), mass_kg=mass, altitude_m=alt,
        )
        return s
