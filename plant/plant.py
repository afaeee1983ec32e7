"""The plant: the truth of a run, in either fidelity, stepped one tick at a time.

`Plant` owns the mutable state of the spacecraft (the MjData of our own code): the
MuJoCo model and data in the `6dof` fidelity (free body, wheels on hinges, the
passive-force callback applying every environment force at every RK4 stage), or
the point-mass state in the `orbit` fidelity (same force kernel, attitude given by
the commanded pointing plus an optional pointing error, as the seed theses
simulate). Each tick it takes the actuator commands as they arrived from the flight
software, advances by one tick, and hands out a `TruthSample`.

What changes slowly is evaluated once a tick, or on a cadence, and held in the force
kernel's parameter block (`plant.forces`): frames (precession-nutation on a grid,
Earth rotation exact), Sun and shadow, density with its local scale height, the
geomagnetic field. The cadences are part of `EnvironmentConfig` and their errors are
measured in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from plant import actuators, forces, passive
from plant.constants import (GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M, R_EQ_WGS84_M)
from plant.environment import atmosphere, frames, geomagnetic, gravity, sun
from plant.environment.time import Epoch, decimal_year
from plant.mjcf import spacecraft_mjcf
from plant.spacecraft import SpacecraftSpec
from plant.truth import TruthSample


@dataclass(frozen=True)
class EnvironmentConfig:
    """Which environment models the plant uses, and how often slow parts are refreshed."""

    gravity: str = "zonal"             # "pointmass" | "zonal" | "sh"
    zonal_degree: int = 6
    sh_degree: int = 20
    pole_frame: str = "true"           # "true": zonal terms about the CIP; "eci": about GCRF z (seed theses)
    atmosphere: str = "msis"           # "msis" | "exponential" | "table" | "seed002" | "none"
    atmosphere_table: str | None = None
    altitude: str = "geodetic"         # altitude fed to the 1-D models: "geodetic" | "spherical"
    f107_sfu: float = 150.0
    f107a_sfu: float = 150.0
    ap: float = 15.0
    magnetic_model: str = "WMM2025"    # "WMM2025" | "WMMHR2025"
    srp: bool = True
    eclipse: str = "conical"           # "conical" | "cylindrical" | "none"
    lift: bool = True
    gravity_gradient: bool = True
    magnetic_torque: bool = True
    density_cadence_s: float = 10.0    # density + scale height refresh; between refreshes rho(h) is extrapolated
    field_cadence_s: float = 0.0       # 0: every tick
    frames_cadence_s: float = 60.0     # precession-nutation grid


_GRAVITY_MODELS = {"pointmass": 0, "zonal": 1, "sh": 2}


def _atmosphere_spec(env: EnvironmentConfig):
    if env.atmosphere == "msis":
        return atmosphere.MsisAtmosphere(f107_sfu=env.f107_sfu, f107a_sfu=env.f107a_sfu, ap=env.ap)
    if env.atmosphere == "exponential":
        return atmosphere.vallado_exponential()
    if env.atmosphere == "seed002":
        return atmosphere.seed002_exponential()
    if env.atmosphere == "table":
        return (atmosphere.load_table_csv(env.atmosphere_table) if env.atmosphere_table
                else atmosphere.seed000_table())
    if env.atmosphere == "none":
        return None
    raise ValueError(f"environment.atmosphere: unknown model {env.atmosphere!r} "
                     "(expected msis, exponential, table, seed002 or none)")


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Hamilton [w,x,y,z] of a rotation matrix (Shepperd's method), w >= 0."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q if q[0] >= 0 else -q


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=float))
    return R.reshape(3, 3)


def velocity_pointing_matrix(r_eci_m, v_eci_mps) -> np.ndarray:
    """Body->GCRF for velocity-aligned flight: +z along T (velocity), +x along W (orbit normal)."""
    t = v_eci_mps / np.linalg.norm(v_eci_mps)
    w = np.cross(r_eci_m, v_eci_mps)
    w /= np.linalg.norm(w)
    y = np.cross(t, w)
    return np.column_stack([w, y, t])


class Plant:
    """The truth plant. Build once from the frozen specs; `step()` advances one tick."""

    def __init__(self, spacecraft: SpacecraftSpec, env: EnvironmentConfig, epoch: Epoch,
                 r_eci_m, v_eci_mps, q_ib=None, w_body_radps=(0.0, 0.0, 0.0), *,
                 tick_us: int = 100_000, fidelity: str = "6dof", substeps: int = 1,
                 seed: int = 0, pointing_error_q=None):
        if fidelity not in ("6dof", "orbit"):
            raise ValueError(f"run.fidelity: unknown fidelity {fidelity!r} (expected 6dof or orbit)")
        if tick_us <= 0 or tick_us % substeps:
            raise ValueError("tick_us must be a positive multiple of substeps")
        self.spec = spacecraft
        self.env = env
        self.epoch = epoch
        self.fidelity = fidelity
        self.tick_us = int(tick_us)
        self.dt_s = tick_us * 1e-6
        self.substeps = int(substeps)
        self.tick = 0
        self.t_us = 0
        seeds = np.random.SeedSequence(seed, spawn_key=(0x504C414E,))  # "PLAN": plant's own streams
        self.n_wheels = len(spacecraft.wheels)
        if self.n_wheels > forces.MAX_WHEELS:
            raise ValueError(f"at most {forces.MAX_WHEELS} wheels are supported")
        self.wheel_cmd = actuators.WheelCommands.zeros(self.n_wheels)
        self.wheel_torque = np.zeros(self.n_wheels)
        self.thrusters = actuators.ThrusterState.initial(spacecraft, seeds)
        self.dipole_cmd = np.zeros(3)
        self.pointing_error_q = None if pointing_error_q is None else np.asarray(pointing_error_q, float)

        self.plates = spacecraft.all_plates()
        sh_deg = env.sh_degree if env.gravity == "sh" else 0
        n_user = forces.block_size(len(self.plates), sh_deg)
        self._frames = frames.GcrfItrfCache(env.frames_cadence_s)
        self._atm = _atmosphere_spec(env)
        self._mag = geomagnetic.load_model(env.magnetic_model)
        self._next_density_us = 0
        self._next_field_us = 0
        self._b_eci_nT = np.zeros(3)

        r0 = np.asarray(r_eci_m, float)
        v0 = np.asarray(v_eci_mps, float)
        if q_ib is None:
            q_ib = quat_from_matrix(velocity_pointing_matrix(r0, v0))
        q0 = np.asarray(q_ib, float)
        q0 = q0 / np.linalg.norm(q0)
        self._mass_prop = None

        if fidelity == "6dof":
            xml = spacecraft_mjcf(spacecraft, timestep_s=self.dt_s / substeps)
            xml = xml.replace("<compiler", f'<size nuserdata="{n_user}"/>\n  <compiler', 1)
            self.model = mujoco.MjModel.from_xml_string(xml)
            self.data = mujoco.MjData(self.model)
            self.P = self.data.userdata
            passive.install()
            self._body = self.model.body("spacecraft").id
        else:
            self.model = self.data = None
            self.P = np.zeros(n_user)
            self.x = np.concatenate([r0, v0])
            self.R_ib = quat_to_matrix(q0)
        self._init_block(sh_deg)
        self._update_mass_properties()
        if fidelity == "6dof":
            R = quat_to_matrix(q0)
            com = self.P[forces.COM:forces.COM + 3]
            w = np.asarray(w_body_radps, float)
            # the body origin's GCRF state; MuJoCo holds it relative to the floating origin
            self.r_origin = r0 - R @ com
            self.v_origin = v0 - R @ np.cross(w, com)
            self.data.qpos[3:7] = q0
            self.data.qvel[3:6] = w
        self._update_environment()

    # ---- parameter block ----------------------------------------------------------

    def _init_block(self, sh_deg: int) -> None:
        P, env = self.P, self.env
        P[forces.N_USERDATA] = len(P)
        P[forces.MAGIC] = forces.MAGIC_VALUE
        P[forces.N_WHEELS] = self.n_wheels
        P[forces.N_PLATES] = len(self.plates)
        P[forces.GRAV_MODEL] = _GRAVITY_MODELS[env.gravity]
        P[forces.ZONAL_DEG] = env.zonal_degree if env.gravity == "zonal" else 0
        P[forces.SH_DEG] = sh_deg
        P[forces.AERO_ON] = 0.0 if self._atm is None else 1.0
        P[forces.LIFT_ON] = 1.0 if env.lift else 0.0
        P[forces.SRP_ON] = 1.0 if env.srp else 0.0
        P[forces.GG_ON] = 1.0 if (env.gravity_gradient and self.fidelity == "6dof") else 0.0
        P[forces.MAG_ON] = 1.0 if (env.magnetic_torque and self.fidelity == "6dof") else 0.0
        P[forces.MU] = GM_EARTH_M3PS2
        P[forces.R_EQ] = R_EQ_EGM96_M
        P[forces.J0:forces.J0 + 7] = J_ZONAL_EGM96
        P[forces.OMEGA_E] = frames.OMEGA_ERA_RADPS
        P[forces.NPB:forces.NPB + 9] = np.eye(3).ravel()
        P[forces.HSCALE] = 1e4
        for k, w in enumerate(self.spec.wheels):
            P[forces.WHEEL_FRICTION + 2 * k] = w.coulomb_friction_Nm
            P[forces.WHEEL_FRICTION + 2 * k + 1] = w.viscous_friction_Nmps
        pl = self.plates
        for k in range(len(pl)):
            o = forces.PARAM_HEADER + forces.PLATE_STRIDE * k
            P[o] = pl.area_m2[k]
            P[o + 1:o + 4] = pl.normal_body[k]
            P[o + 4:o + 7] = pl.cp_body_m[k]
            P[o + 7] = pl.two_sided[k]
            P[o + 8] = pl.accommodation[k]
            P[o + 9] = pl.wall_temperature_K[k]
            P[o + 10] = pl.absorbed[k]
            P[o + 11] = pl.specular[k]
            P[o + 12] = pl.diffuse[k]
            P[o + 13] = pl.specular_aero[k]
        if sh_deg:
            field = gravity.load_jgm3(sh_deg)
            o = forces.sh_offset(P)
            nc = (sh_deg + 1) ** 2
            P[o:o + nc] = field.c.ravel()
            P[o + nc:o + 2 * nc] = field.s.ravel()
            P[forces.MU] = field.mu
            P[forces.R_EQ] = field.r_eq

    def propellant_kg(self) -> float:
        return float(self.thrusters.propellant_kg.sum())

    def _update_mass_properties(self) -> None:
        """Mass, CoM and inertia for the propellant left; MuJoCo's body follows."""
        prop = self.propellant_kg()
        if self._mass_prop is not None and abs(self._mass_prop - prop) < 1e-6:
            return
        self._mass_prop = prop
        m, com, inertia = self.spec.mass_properties(prop)
        P = self.P
        if self.fidelity == "6dof":
            # keep the CoM state continuous: shift the body origin if the CoM moves in the body
            mb, comb, ib = self.spec.mass_properties(prop, include_wheels=False)
            evals, evecs = np.linalg.eigh(ib)
            if np.linalg.det(evecs) < 0:
                evecs[:, 0] = -evecs[:, 0]
            mdl = self.model
            mdl.body_mass[self._body] = mb
            mdl.body_ipos[self._body] = comb
            mdl.body_inertia[self._body] = evals
            mdl.body_iquat[self._body] = quat_from_matrix(evecs)
            # MuJoCo's derived subtree masses (mj_setConst) follow by hand
            mdl.body_subtreemass[self._body] = m
            mdl.body_subtreemass[0] = m
        P[forces.MASS] = m
        P[forces.COM:forces.COM + 3] = com
        P[forces.INERTIA:forces.INERTIA + 9] = inertia.ravel()

    # ---- state access ---------------------------------------------------------------

    def attitude_matrix(self) -> np.ndarray:
        """Body -> GCRF rotation now."""
        if self.fidelity == "6dof":
            return quat_to_matrix(self.data.qpos[3:7])
        return self.R_ib

    def com_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(r_eci_m, v_eci_mps) of the centre of mass."""
        if self.fidelity == "orbit":
            return self.x[0:3].copy(), self.x[3:6].copy()
        R = self.attitude_matrix()
        com = self.P[forces.COM:forces.COM + 3]
        w = self.data.qvel[3:6]
        return (self.r_origin + (self.data.qpos[0:3] + R @ com),
                self.v_origin + (self.data.qvel[0:3] + R @ np.cross(w, com)))

    def body_rate(self) -> np.ndarray:
        return self.data.qvel[3:6].copy() if self.fidelity == "6dof" else np.zeros(3)

    def wheel_speeds(self) -> np.ndarray:
        return self.data.qvel[6:6 + self.n_wheels].copy() if self.fidelity == "6dof" else np.zeros(self.n_wheels)

    # ---- environment ----------------------------------------------------------------

    def _update_environment(self) -> None:
        """Refresh the tick-held environment values in the parameter block."""
        P, env = self.P, self.env
        jd1, jd2 = self.epoch.jd_utc_parts(self.t_us)
        self.jd_utc = jd1 + jd2
        R_fi, Rdot_fi = self._frames.gcrf_to_itrf(jd1, jd2)
        self.R_itrf_gcrf, self.Rdot_itrf_gcrf = R_fi, Rdot_fi
        era = frames.earth_rotation_angle(jd1, jd2)
        c, s = math.cos(era), math.sin(era)
        # C = R3(-ERA) @ R: the celestial-to-intermediate matrix, whose third row is the pole
        c2i = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R_fi
        if env.pole_frame == "eci":
            P[forces.NPB:forces.NPB + 9] = np.eye(3).ravel()
            era_eff = math.atan2(R_fi[0, 1], R_fi[0, 0])
        else:
            P[forces.NPB:forces.NPB + 9] = c2i.ravel()
            era_eff = era
        P[forces.ERA0] = era_eff
        P[forces.T0] = self.t_us * 1e-6
        r, v = self.com_state()
        r_ecef = R_fi @ r
        self.r_ecef = r_ecef
        self.v_ecef = R_fi @ v + Rdot_fi @ r
        llh = frames.ecef_to_geodetic(r_ecef)
        self.llh = llh
        h_geod = float(llh[2])
        rn = float(np.linalg.norm(r))
        alt = h_geod if env.altitude == "geodetic" else rn - R_EQ_WGS84_M
        self.altitude_m = alt
        # density and its local scale height, on a cadence
        if self._atm is not None and self.t_us >= self._next_density_us:
            lat, lon = math.degrees(llh[0]), math.degrees(llh[1])
            a = atmosphere.evaluate(self._atm, np.array([alt, alt + 1000.0]), lat, lon, self.jd_utc)
            rho0, rho1 = float(a.rho_kgpm3[0]), float(a.rho_kgpm3[1])
            P[forces.RHO0] = rho0
            P[forces.H0] = alt
            P[forces.HSCALE] = 1000.0 / math.log(rho0 / rho1) if 0 < rho1 < rho0 else 1e4
            # Sentman needs T and the mean molecular mass; 1-D models without them use
            # 1000 K and 16 amu (atomic oxygen dominated, ~200-500 km)
            temp = float(a.temp_K[0])
            mmass = float(a.mean_mass_kg[0])
            P[forces.T_ATM] = temp if np.isfinite(temp) else 1000.0
            P[forces.M_MEAN] = mmass if np.isfinite(mmass) else 16.0 * 1.66053906660e-27
            P[forces.R_ALT] = rn - alt
            self._next_density_us = self.t_us + int(env.density_cadence_s * 1e6)
        # Sun, flux, shadow
        r_sun = sun.sun_position_almanac_gcrf(self.jd_utc)
        d_sun = r_sun - r
        self.sun_eci_unit = d_sun / np.linalg.norm(d_sun)
        self.solar_flux = sun.solar_flux(r, r_sun)
        if env.eclipse == "none":
            self.sun_fraction = 1.0
        else:
            self.sun_fraction = float(sun.shadow_fraction(r, r_sun, model=env.eclipse))
        P[forces.SUN:forces.SUN + 3] = self.sun_eci_unit
        P[forces.FLUX] = self.solar_flux
        P[forces.SUN_FRAC] = self.sun_fraction
        # geomagnetic field (truth), GCRF, tesla in the block
        if self.t_us >= self._next_field_us:
            year = decimal_year(self.jd_utc)
            b_ecef = geomagnetic.field_ecef_nT(self._mag, r_ecef, year)
            self._b_eci_nT = R_fi.T @ b_ecef
            self._next_field_us = self.t_us + int(env.field_cadence_s * 1e6)
        P[forces.B_ECI:forces.B_ECI + 3] = self._b_eci_nT * 1e-9

    # ---- actuators ------------------------------------------------------------------

    def command_wheels(self, mode: np.ndarray, value: np.ndarray) -> None:
        self.wheel_cmd.mode[:] = mode
        self.wheel_cmd.value[:] = value

    def command_thruster(self, index: int, on: bool, thrust_N: float) -> None:
        self.thrusters.on[index] = bool(on)
        self.thrusters.command_N[index] = float(thrust_N)

    def command_dipole(self, dipole_Am2) -> None:
        self.dipole_cmd[:] = dipole_Am2

    # ---- stepping -------------------------------------------------------------------

    def step(self) -> None:
        """Advance one tick with the commands now held."""
        P = self.P
        thrust = actuators.thrust_step(self.spec, self.thrusters, self.dt_s)
        com = P[forces.COM:forces.COM + 3].copy()
        F_thr, T_thr = actuators.thrust_wrench_body(self.spec, thrust, com)
        P[forces.F_THR:forces.F_THR + 3] = F_thr
        P[forces.TAU_THR:forces.TAU_THR + 3] = T_thr
        P[forces.DIPOLE:forces.DIPOLE + 3] = actuators.dipole_clamp(self.spec, self.dipole_cmd)
        t0 = self.t_us * 1e-6
        if self.fidelity == "6dof":
            self.wheel_torque = actuators.wheel_torque(self.spec, self.wheel_cmd, self.wheel_speeds())
            d = self.data
            d.ctrl[:] = self.wheel_torque
            d.time = t0
            self._anchor_floating_origin(t0)
            for _ in range(self.substeps):
                mujoco.mj_step(self.model, d)
            tau = self.dt_s
            a = P[forces.REF_A:forces.REF_A + 3]
            self.r_origin = (self.r_origin + tau * (self.v_origin + 0.5 * tau * a)) + d.qpos[0:3]
            self.v_origin = (self.v_origin + tau * a) + d.qvel[0:3]
            d.qpos[0:3] = 0.0
            d.qvel[0:3] = 0.0
        else:
            R = self.commanded_attitude()
            self.R_ib = R
            h = self.dt_s / self.substeps
            for k in range(self.substeps):
                forces.orbit_rk4_step(P, t0 + k * h, h, self.x, R)
        self.tick += 1
        self.t_us += self.tick_us
        self._update_mass_properties()
        self._update_environment()

    def _anchor_floating_origin(self, t0_s: float) -> None:
        """Re-anchor MuJoCo's floating origin at the spacecraft for the coming tick."""
        P = self.P
        r, _ = self.com_state()
        g = np.empty(3)
        forces.gravity_eci(P, t0_s, r, g)
        P[forces.REF_R:forces.REF_R + 3] = self.r_origin
        P[forces.REF_V:forces.REF_V + 3] = self.v_origin
        P[forces.REF_A:forces.REF_A + 3] = g
        P[forces.T0] = t0_s

    def commanded_attitude(self) -> np.ndarray:
        """Attitude in the `orbit` fidelity: velocity-aligned, times the pointing error."""
        R = velocity_pointing_matrix(self.x[0:3], self.x[3:6])
        if self.pointing_error_q is not None:
            R = R @ quat_to_matrix(self.pointing_error_q)
        return R

    # ---- truth ----------------------------------------------------------------------

    def specific_force_body(self) -> np.ndarray:
        """Non-gravitational specific force at the CoM now (body, m/s^2)."""
        r, v = self.com_state()
        F = np.empty(3); T = np.empty(3); fng = np.empty(3)
        forces.wrench_com(self.P, self.t_us * 1e-6, r, v, self.attitude_matrix(), self.body_rate(), F, T, fng)
        return fng

    def truth(self) -> TruthSample:
        r, v = self.com_state()
        R = self.attitude_matrix()
        q = quat_from_matrix(R) if self.fidelity == "orbit" else np.array(self.data.qpos[3:7])
        return TruthSample(
            tick=self.tick, t_us=self.t_us, jd_utc=self.jd_utc,
            r_eci_m=r, v_eci_mps=v, r_ecef_m=self.r_ecef, v_ecef_mps=self.v_ecef,
            q_ib=q, w_body_radps=self.body_rate(),
            b_body_nT=R.T @ self._b_eci_nT,
            sun_body_unit=R.T @ self.sun_eci_unit, sun_fraction=self.sun_fraction,
            solar_flux_Wpm2=self.solar_flux,
            f_ng_body_mps2=self.specific_force_body(),
            wheel_speed_radps=self.wheel_speeds(), wheel_torque_Nm=self.wheel_torque.copy(),
            thrust_N=self.thrusters.thrust_N.copy(), mass_kg=float(self.P[forces.MASS]),
            altitude_m=self.altitude_m,
        )
