"""The plant: the truth of a run, in either fidelity, stepped one tick at a time.

`Plant` owns the mutable state of the spacecraft (the MjData of our own code): the
MuJoCo model and data in the `6dof` fidelity (free body, wheels on hinges, the
passive-force callback applying every environment force at every RK4 stage), or
the point-mass state in the `orbit` fidelity (same force kernel, attitude given by
the commanded pointing plus an optional pointing error, as the seed theses
simulate). Each tick it takes the actuator commands as they arrived from the flight
software, advances by one tick, and hands out a `TruthSample`.

All per-tick work is compiled (`plant.forces`) and, in the `6dof` fidelity, runs as
one call (`passive.tick_kernel`): the wheel law, dipole clamp and floating-origin
anchor (`pre_6dof`), MuJoCo's C `mj_step` (called from compiled code, not through the
bindings), then `post_6dof_env`, which moves the origin on and refreshes the
environment held in the parameter block P: UTC, GCRF -> ITRF, the CoM's ITRF state
and geodetic position, Sun, shadow, the geomagnetic field and, on its cadence, the
density (NRLMSIS 2.x through its compiled routine, the 1-D models through their
kernels: `forces._refresh_density`). MuJoCo steps the spacecraft's model without its
visual geoms, sites and light (`spacecraft_mjcf(..., visual=False)`: the same
bodies, joints, inertias and actuators, so the same dynamics; the exported and
rendered models keep them), and with its actuation stage off: the wheel motors'
torques, already clamped to the motors' range by the wheel law, reach the hinges
through the passive callback. `truth()` is one compiled fill of a fresh buffer and an
immutable `TruthSample` of views into it. Python runs only the rare cache refreshes
env_update asks for (UTC day, precession-nutation node, year) and the thrusters
while one is active. The shortcuts and their measured errors
(tests/unit/test_plant_cadence.py, test_plant_stage_expansion.py,
test_env_time_frames.py, test_env_plates.py):

- UTC: TAI - UTC of the current UTC day (SOFA's day of 86400 or 86401 s), refreshed
  at each UTC midnight: < 1 ns from erfa's utctai/taiutc, across a leap second too.
- GCRF -> ITRF: precession-nutation C on a `frames_cadence_s` (60 s) TT grid,
  linear in between, ERA exact: 5e-15 rad at 60 s (frames.GcrfItrfCache's law).
- density: the atmosphere model every `density_cadence_s` (10 s) at the tick's
  altitude and 1 km above, rho0 exp(-(h - h0)/H) in between: against NRLMSIS 2.1
  every second along seed 000's 213 km orbit, 0.60 % at worst, 0.10 % median.
- field: every tick by default (`field_cadence_s` = 0, exact); with a cadence it is
  held between refreshes (lags by |dB/dt| * cadence, ~10 nT/s in LEO).
- Sun (Almanac formula), shadow and flux: every tick, no cadence.
- plates: a one-sided face turned away from the flow (s u.n <= -6) is skipped: its
  force is below 1.3e-16 rho V^2 A / s (round-off). With `plate_stage_expansion`
  (default) the later RK4 stages take each face's erf and exp by a third-order Taylor
  expansion about the first stage's values when |x - x0| <= 0.01 (x = s u.n):
  < 5e-9 of the flux terms, 8e-13 of the surface force on a 3U tumbling at 3 deg/s.
- thrusters: skipped while every thruster is off and idle (exactly a no-op then).
- `step_many(n)` (orbit fidelity): n ticks in one compiled loop, truth-only values
  (geodetic position, the field when no torque needs it) at the last tick only:
  bit-identical to n `step()` calls (test_plant_orbit_fidelity.py).

A state that goes NaN, infinite or (6dof) beyond MuJoCo's 1e10 limit ends the stepping
with `PlantDiverged` (the tick and the truth fields that went non-finite) instead of
feeding the environment refresh values it can never settle on: MuJoCo's own check
flags it in the 6dof fidelity (its automatic reset is off, so the state and the block
stay as they diverged), one finite test of the orbit state in the orbit fidelity, and
a bounded cache-refresh loop (tests/integration/test_hang_plant.py).
Speed: benchmarks/bench_plant.py (a 12-plate 3U with the full environment: about
16-17 us a 6dof tick with truth, 2 us an orbit tick through step_many, on a 2-core
machine shared with other work).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import erfa
import mujoco
import numpy as np

from plant import actuators, block, forces, passive
from plant.constants import GM_EARTH_M3PS2, J_ZONAL_EGM96, JD_J2000, R_EQ_EGM96_M, SECONDS_PER_DAY
from plant.environment import atmosphere, frames, geomagnetic, gravity, third_body
from plant.environment.time import Epoch, decimal_year, split_jd, split_jd_parts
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
    msis_version: float = 2.1          # pymsis: 2.1, 2.0 or 0 (NRLMSISE-00, evaluated through Python)
    magnetic_model: str = "WMM2025"    # "WMM2025" | "WMMHR2025" | "none" (no field, B = 0)
    srp: bool = True
    eclipse: str = "conical"           # "conical" | "cylindrical" | "none"
    lift: bool = True
    gravity_gradient: bool = True
    magnetic_torque: bool = True
    density_cadence_s: float = 10.0    # density + scale height refresh; between refreshes rho(h) is extrapolated
    field_cadence_s: float = 0.0       # 0: every tick
    frames_cadence_s: float = 60.0     # precession-nutation grid
    plate_stage_expansion: bool = True  # later RK4 stages: plate erf/exp by Taylor from the first (< 1e-8)
    third_body: bool = False           # Sun and Moon point-mass gravity (plant.environment.third_body)
    third_body_cadence_s: float = 3600.0  # their ERFA states on this grid, cubic Hermite in between


_GRAVITY_MODELS = {"pointmass": 0, "zonal": 1, "sh": 2}
_ECLIPSE_MODELS = {"none": 0, "conical": 1, "cylindrical": 2}


def _atmosphere_spec(env: EnvironmentConfig):
    if env.atmosphere == "msis":
        return atmosphere.MsisAtmosphere(f107_sfu=env.f107_sfu, f107a_sfu=env.f107a_sfu, ap=env.ap,
                                         version=float(env.msis_version))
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


def _atmosphere_values(spec) -> int:
    """Block values the compiled density refresh needs for a 1-D model's table."""
    if isinstance(spec, atmosphere.ExponentialAtmosphere):
        return 3 * len(spec.h0_m)
    if isinstance(spec, atmosphere.TableAtmosphere):
        return 2 * len(spec.h_m)
    return 0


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
    R = np.empty((3, 3))
    forces.velocity_pointing_kernel(np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float), R)
    return R


_object_new = object.__new__

# MuJoCo's instability warnings (mj_checkPos / mj_checkVel / mj_checkAcc: NaN, inf or
# |x| > mjMAXVAL = 1e10) and the state vector each names
_MJ_BAD_STATE = ((int(mujoco.mjtWarning.mjWARN_BADQPOS), "qpos"), (int(mujoco.mjtWarning.mjWARN_BADQVEL), "qvel"),
                 (int(mujoco.mjtWarning.mjWARN_BADQACC), "qacc"))
# the environment refresh asks for at most a day, a grid node (twice across a day
# boundary) and a year in one tick: more passes mean values it can never settle on
_MAX_REFRESH_PASSES = 8


def specific_energy_at(env: EnvironmentConfig, epoch: Epoch, r_eci_m, v_eci_mps) -> float:
    """E = v^2/2 - U of a state (GCRF) in the gravity model `env` chooses, with the
    frames at `epoch` as a plant starting there holds them (Plant.specific_energy_m2ps2
    without a plant): for the energy of a target orbit compared with the truth's."""
    if env.gravity not in _GRAVITY_MODELS:
        raise ValueError(f"environment.gravity: unknown model {env.gravity!r} (expected pointmass, zonal or sh)")
    model = _GRAVITY_MODELS[env.gravity]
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


class PlantDiverged(RuntimeError):
    """The plant's state went non-finite (or beyond MuJoCo's limits): the run cannot go on.

    `tick` is the tick whose step diverged; `state` says which state did (truth field
    names, and MuJoCo's own finding in the 6dof fidelity)."""

    def __init__(self, tick: int, t_s: float, state: str):
        super().__init__(f"plant state diverged at tick {tick} (t = {t_s:.1f} s): {state}")
        self.tick, self.t_s, self.state = tick, t_s, state


def _dof_name(vector: str, i: int) -> str:
    """What entry i of MuJoCo's qpos or qvel/qacc is in the plant's model (free joint
    first, then one hinge per wheel)."""
    if vector == "qpos":
        return ("body origin position" if i < 3 else "attitude quaternion" if i < 7
                else f"wheel {i - 7} angle")
    if vector == "qvel":
        return "body origin velocity" if i < 3 else "body rate" if i < 6 else f"wheel {i - 6} speed"
    return ("body origin acceleration" if i < 3 else "body angular acceleration" if i < 6
            else f"wheel {i - 6} acceleration")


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
        if env.eclipse not in _ECLIPSE_MODELS:
            raise ValueError(f"environment.eclipse: unknown model {env.eclipse!r} "
                             "(expected conical, cylindrical or none)")
        self.spec = spacecraft
        self.env = env
        self.epoch = epoch
        self.fidelity = fidelity
        self.tick_us = int(tick_us)
        self.dt_s = tick_us * 1e-6
        self.substeps = int(substeps)
        seeds = np.random.SeedSequence(seed, spawn_key=(0x504C414E,))  # "PLAN": plant's own streams
        self.n_wheels = len(spacecraft.wheels)
        if self.n_wheels > forces.MAX_WHEELS:
            raise ValueError(f"at most {forces.MAX_WHEELS} wheels are supported")
        self.wheel_cmd = actuators.WheelCommands.zeros(self.n_wheels)
        self.thrusters = actuators.ThrusterState.initial(spacecraft, seeds)
        self._thrust_active = False
        self.dipole_cmd = np.zeros(3)
        self.pointing_error_q = None if pointing_error_q is None else np.asarray(pointing_error_q, float)

        self.plates = spacecraft.all_plates()
        sh_deg = env.sh_degree if env.gravity == "sh" else 0
        self._atm = _atmosphere_spec(env)
        n_user = forces.block_size(len(self.plates), sh_deg, _atmosphere_values(self._atm))
        self._msis = None                      # atmosphere.MsisPointEvaluator (NRLMSIS 2.x)
        # planes: g, h, g_dot, h_dot at the model epoch; g(t), h(t) of the last field
        # refresh; the field kernel's work rows (6) and its recursion tables (7..9), so
        # that the tick allocates nothing. A model of degree below WORK_ROWS - 1 is
        # zero-padded so that plane 6 holds the rows (the padded terms add exact zeros).
        if env.magnetic_model == "none":
            self._mag = None                   # no field: B = 0 (e.g. epochs outside WMM2025's 2025-2030)
            self._wmm = np.zeros((10, geomagnetic.WORK_ROWS, geomagnetic.WORK_ROWS))
        else:
            self._mag = geomagnetic.load_model(env.magnetic_model)
            n1 = self._mag.n_max + 1
            nm = max(n1, geomagnetic.WORK_ROWS)
            self._wmm = np.zeros((10, nm, nm))
            self._wmm[7:10] = geomagnetic.recursion_tables(nm - 1)
            self._wmm[0, :n1, :n1], self._wmm[1, :n1, :n1] = self._mag.g_nT, self._mag.h_nT
            self._wmm[2, :n1, :n1], self._wmm[3, :n1, :n1] = self._mag.g_dot_nTpyr, self._mag.h_dot_nTpyr

        r0 = np.asarray(r_eci_m, float)
        v0 = np.asarray(v_eci_mps, float)
        if q_ib is None:
            q_ib = quat_from_matrix(velocity_pointing_matrix(r0, v0))
        q0 = np.asarray(q_ib, float)
        q0 = q0 / np.linalg.norm(q0)
        self._mass_prop = None

        if fidelity == "6dof":
            xml = spacecraft_mjcf(spacecraft, timestep_s=self.dt_s / substeps, visual=False)
            xml = xml.replace("<compiler", f'<size nuserdata="{n_user}"/>\n  <compiler', 1)
            self.model = mujoco.MjModel.from_xml_string(xml)
            # the wheel motors' torques reach the hinges through the passive callback
            # (forces.wrench_6dof_stage), so MuJoCo's actuation stage has nothing to add
            # at its four RK4 stages (~0.4 us a step); ctrl still shows the torques
            self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
            # a diverged state must end the run with its values, not restart it from the
            # model's rest pose with a zeroed parameter block (MuJoCo's automatic reset);
            # a clean run never reaches the check that reads this flag
            self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
            self.data = mujoco.MjData(self.model)
            self.P = self.data.userdata
            passive.install()
            self._body = self.model.body("spacecraft").id
            # MjData's arrays are fixed views of its buffer: fetch them once
            self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
            self._mj_warnings = self.data.warning.number   # live counters, one per mjtWarning
            self._mj_bad = tuple(i for i, _ in _MJ_BAD_STATE)
            self._tick = passive.tick_kernel()
            self._model_address, self._data_address = self.model._address, self.data._address
        else:
            self.model = self.data = None
            self.P = np.zeros(n_user)
            self._qpos = np.zeros(7 + self.n_wheels)
            self._qvel = np.zeros(6 + self.n_wheels)
            self._ctrl = np.zeros(self.n_wheels)
        self._init_block(sh_deg)
        self._update_mass_properties()
        P = self.P
        if fidelity == "6dof":
            R = quat_to_matrix(q0)
            com = P[forces.COM:forces.COM + 3]
            w = np.asarray(w_body_radps, float)
            # the body origin's GCRF state; MuJoCo holds it relative to the floating origin
            P[forces.R_ORIGIN:forces.R_ORIGIN + 3] = r0 - R @ com
            P[forces.V_ORIGIN:forces.V_ORIGIN + 3] = v0 - R @ np.cross(w, com)
            self.data.qpos[3:7] = q0
            self.data.qvel[3:6] = w
        else:
            P[forces.X_ORBIT:forces.X_ORBIT + 6] = np.concatenate([r0, v0])
            P[forces.R_IB:forces.R_IB + 9] = quat_to_matrix(q0).ravel()
            if P[forces.PERR_ON]:
                # the orbit fidelity flies the commanded attitude from tick 0 on (every
                # tick sets it so): velocity-aligned times the pointing error
                forces.velocity_pointing(P, P[forces.R_IB:forces.R_IB + 9].reshape(3, 3))
        self._truth_len = 28 + 2 * self.n_wheels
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
        P[forces.DENSITY_CADENCE_US] = int(env.density_cadence_s * 1e6)
        n_pl = len(self.plates)
        P[forces.PLATE_REF] = len(P) - 3 * n_pl if n_pl else 0.0
        P[len(P) - 3 * n_pl:] = math.nan          # no expansion point before a first stage
        P[forces.PLATE_TAYLOR] = 1.0 if env.plate_stage_expansion else 0.0
        # the environment refresh: configuration, empty caches (filled on first demand)
        P[forces.ALT_MODE] = 0.0 if env.altitude == "geodetic" else 1.0
        P[forces.ECLIPSE] = _ECLIPSE_MODELS[env.eclipse]
        P[forces.POLE_ECI] = 1.0 if env.pole_frame == "eci" else 0.0
        P[forces.FIDELITY] = 0.0 if self.fidelity == "6dof" else 1.0
        P[forces.T_US] = 0.0
        P[forces.TICK_US] = self.tick_us
        P[forces.SUBSTEPS] = self.substeps
        P[forces.TAI1] = self.epoch.jd1_tai
        P[forces.TAI2] = self.epoch.jd2_tai
        P[forces.DAY_T0_US] = P[forces.DAY_T1_US] = 0.0
        if env.frames_cadence_s <= 0.0:
            raise ValueError("environment.frames_cadence_s must be positive")
        P[forces.FRAMES_CADENCE] = env.frames_cadence_s
        if env.third_body_cadence_s <= 0.0:
            raise ValueError("environment.third_body_cadence_s must be positive")
        P[forces.THIRD_ON] = 1.0 if env.third_body else 0.0
        P[forces.BODY_CADENCE] = env.third_body_cadence_s
        P[forces.BODY_NODE] = math.nan
        P[forces.NODE] = math.nan
        P[forces.NEXT_DENSITY_US] = 0.0
        P[forces.NEXT_FIELD_US] = 0.0
        P[forces.FIELD_CADENCE_US] = int(env.field_cadence_s * 1e6)
        P[forces.YEAR_J0] = math.inf
        if self._mag is None:
            P[forces.NEXT_FIELD_US] = math.inf
        else:
            P[forces.WMM_EPOCH] = self._mag.epoch_year
            P[forces.WMM_RREF] = self._mag.r_ref_m
            P[forces.WMM_FROM] = self._mag.valid_from_year
            P[forces.WMM_TO] = self._mag.valid_to_year
        if self.pointing_error_q is not None:
            P[forces.PERR:forces.PERR + 9] = quat_to_matrix(self.pointing_error_q).ravel()
            P[forces.PERR_ON] = 1.0
        P[forces.WHEEL_GAIN] = actuators.WHEEL_SPEED_GAIN_NMS
        for k, w in enumerate(self.spec.wheels):
            P[forces.WHEEL_FRICTION + 2 * k] = w.coulomb_friction_Nm
            P[forces.WHEEL_FRICTION + 2 * k + 1] = w.viscous_friction_Nmps
            P[forces.WHEEL_TMAX + k] = w.max_torque_Nm
            P[forces.WHEEL_RES + k] = w.torque_resolution_Nm
            P[forces.WHEEL_WMAX + k] = w.max_speed_radps
        if self.spec.magnetorquers is not None:
            P[forces.DIPOLE_MAX:forces.DIPOLE_MAX + 3] = self.spec.magnetorquers.max_dipole_Am2
        pl, tab = self.plates, self._plate_table()
        tab["area"] = pl.area_m2
        tab["normal"] = pl.normal_body
        tab["cp"] = pl.cp_body_m
        tab["two_sided"] = pl.two_sided
        tab["accommodation"] = pl.accommodation
        tab["wall_temperature"] = pl.wall_temperature_K
        tab["absorbed"] = pl.absorbed
        tab["specular"] = pl.specular
        tab["diffuse"] = pl.diffuse
        tab["specular_aero"] = pl.specular_aero
        if sh_deg:
            field = gravity.load_jgm3(sh_deg)
            o = forces.sh_offset(P)
            nc = (sh_deg + 1) ** 2
            P[o:o + nc] = field.c.ravel()
            P[o + nc:o + 2 * nc] = field.s.ravel()
            P[forces.MU] = field.mu
            P[forces.R_EQ] = field.r_eq
        self._load_atmosphere()

    def _plate_table(self) -> np.ndarray:
        """The block's plate table as block.PLATE records (a view into P)."""
        n = len(self.plates)
        return self.P[block.PARAM_HEADER:block.PARAM_HEADER + block.PLATE_STRIDE * n].view(block.PLATE)

    @property
    def _atm(self):
        """The atmosphere spec (None: no atmosphere); assigning one reloads its values
        into the block (the 1-D table, T and mass) for the compiled density refresh."""
        return self._atm_spec

    @_atm.setter
    def _atm(self, spec) -> None:
        self._atm_spec = spec
        if getattr(self, "P", None) is not None:
            self._load_atmosphere()

    def _load_atmosphere(self) -> None:
        """Which density refresh env_update runs itself (forces._refresh_density), with
        its data in the block; any other model is refreshed in Python (NEED_DENSITY)."""
        P, spec = self.P, self._atm_spec
        P[forces.ATM_COMPILED] = 0.0
        self._msis = None
        o = int(forces.atm_offset(P))
        room = (int(P[forces.PLATE_REF]) or len(P)) - o
        if atmosphere.MsisPointEvaluator.supports(spec):
            self._msis = atmosphere.MsisPointEvaluator(spec)
            P[forces.MSIS_FN] = self._msis.fn_address
            if int(P[forces.MSIS_FN]) != self._msis.fn_address:       # user-space addresses < 2^53
                raise RuntimeError("the NRLMSIS routine's address does not fit a float64")
            P[forces.MSIS_F107] = spec.f107_sfu
            P[forces.MSIS_F107A] = spec.f107a_sfu
            P[forces.MSIS_AP] = spec.ap
            P[forces.ATM_COMPILED] = 1.0
        elif isinstance(spec, (atmosphere.ExponentialAtmosphere, atmosphere.TableAtmosphere)):
            cols = ((spec.h0_m, spec.rho0_kgpm3, spec.scale_height_m)
                    if isinstance(spec, atmosphere.ExponentialAtmosphere) else (spec.h_m, spec.ln_rho))
            n = len(cols[0])
            if room >= len(cols) * n:
                for k, c in enumerate(cols):
                    P[o + k * n:o + (k + 1) * n] = c
                P[forces.ATM_N] = n
                P[forces.ATM_TEMP] = spec.temp_K
                P[forces.ATM_MASS] = spec.mean_mass_kg
                P[forces.ATM_COMPILED] = 2.0 if len(cols) == 3 else 3.0

    def propellant_kg(self) -> float:
        return float(self.thrusters.propellant_kg.sum())

    def _update_mass_properties(self, prop: float | None = None) -> None:
        """Mass, CoM and inertia for the propellant left (or `prop`, the value a compiled
        tick loop last updated them for); MuJoCo's body follows."""
        if prop is None:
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
        tab = self._plate_table()
        tab["cp_com"] = tab["cp"] - com         # centres of pressure from the CoM

    # ---- state access ---------------------------------------------------------------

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

    # ---- environment ----------------------------------------------------------------

    def _update_environment(self) -> None:
        """Refresh the tick-held environment values in the parameter block."""
        self._serve(forces.env_update(self.P, self._wmm, self._qpos, self._qvel, self.P[forces.T_US]),
                    self.P[forces.T_US])

    def _serve(self, flags: int, t_end_us: float) -> None:
        """Refresh what env_update asked for (slow, rare: Python), then finish the tick.

        Raises PlantDiverged when the state is not finite or the refresh does not settle."""
        P = self.P
        if not math.isfinite(P[forces.T_US] + P[forces.R_ECI] + P[forces.R_ECI + 1] + P[forces.R_ECI + 2]):
            raise self._divergence(P[forces.T_US])
        passes = 0
        while flags & (forces.NEED_DAY | forces.NEED_NODE | forces.NEED_YEAR | forces.NEED_BODIES):
            passes += 1
            if passes > _MAX_REFRESH_PASSES:
                raise self._divergence(P[forces.T_US], f"the environment refresh did not settle after "
                                       f"{_MAX_REFRESH_PASSES} passes (flags {flags})")
            if flags & forces.NEED_DAY:
                self._refresh_day()
            if flags & forces.NEED_NODE:
                self._refresh_node()
            if flags & forces.NEED_YEAR:
                self._refresh_year()
            if flags & forces.NEED_BODIES:
                self._refresh_bodies()
            flags = forces.env_update(self.P, self._wmm, self._qpos, self._qvel, t_end_us)
        if flags & forces.NEED_DENSITY:
            if not math.isfinite(P[forces.ALT]):
                raise self._divergence(P[forces.T_US])
            self._refresh_density()

    def _divergence(self, t_us: float, why: str = "") -> PlantDiverged:
        """The PlantDiverged error for the tick that started at `t_us`, naming what diverged."""
        tick = int(t_us) // self.tick_us if math.isfinite(t_us) else -1
        parts = []
        try:
            bad = self.truth().nonfinite_fields()
        except Exception:  # noqa: BLE001 - the truth of a diverged state may not even compute
            bad = None
        if bad is None:
            bad = [name for name, v in (("qpos", self._qpos), ("qvel", self._qvel), ("orbit state", self.x))
                   if not np.isfinite(v).all()]
        if bad:
            parts.append("non-finite " + ", ".join(bad))
        if self.fidelity == "6dof":
            for i, vector in _MJ_BAD_STATE:
                if self._mj_warnings[i]:
                    dof = int(self.data.warning[i].lastinfo)
                    parts.append(f"MuJoCo found {vector}[{dof}] ({_dof_name(vector, dof)}) NaN, infinite "
                                 f"or beyond 1e10")
        if why:
            parts.append(why)
        return PlantDiverged(tick, tick * self.dt_s, "; ".join(parts) or "state not finite")

    def _refresh_day(self) -> None:
        """TAI - UTC for the UTC day of now, with the day's start and length in sim time."""
        P = self.P
        u1, u2 = self.epoch.jd_utc_parts(self.t_us)
        day = split_jd_parts(u1, u2)[0]
        tai_a = erfa.utctai(day, 0.0)
        tai_b = erfa.utctai(day + 1.0, 0.0)
        us_per_day = SECONDS_PER_DAY * 1e6
        P[forces.DAY_T0_US] = ((tai_a[0] - P[forces.TAI1]) + (tai_a[1] - P[forces.TAI2])) * us_per_day
        P[forces.DAY_T1_US] = ((tai_b[0] - P[forces.TAI1]) + (tai_b[1] - P[forces.TAI2])) * us_per_day
        P[forces.DAY_JD1] = day
        P[forces.DAY_LEN_S] = (P[forces.DAY_T1_US] - P[forces.DAY_T0_US]) * 1e-6
        # rounded to the whole second of a leap (UTC days since 1972 are 86400 or 86401 s)
        P[forces.DAY_LEN_S] = float(round(P[forces.DAY_LEN_S]))
        tt1, tt2 = erfa.taitt(*tai_a)
        P[forces.TT_UTC_D] = float((tt1 - day) + tt2)   # as GcrfItrfCache: TT - UTC at the day's start

    def _c_at_node(self, k: float) -> np.ndarray:
        return np.ascontiguousarray(erfa.c2i06a(JD_J2000, k * self.env.frames_cadence_s / SECONDS_PER_DAY))

    def _refresh_node(self) -> None:
        P = self.P
        k = P[forces.NODE_WANT]
        if P[forces.NODE] == k - 1:
            P[forces.C_LO:forces.C_LO + 9] = P[forces.C_HI:forces.C_HI + 9]
        else:
            P[forces.C_LO:forces.C_LO + 9] = self._c_at_node(k).ravel()
        P[forces.C_HI:forces.C_HI + 9] = self._c_at_node(k + 1).ravel()
        P[forces.NODE] = k

    def _bodies_at_node(self, k: float) -> np.ndarray:
        """Sun and Moon states at grid node k (sim time k * cadence), from ERFA."""
        t_s = k * self.env.third_body_cadence_s
        return third_body.bodies_pv_gcrf(self.epoch.jd1_tai, self.epoch.jd2_tai
                                         + (t_s + third_body.TT_MINUS_TAI_S) / SECONDS_PER_DAY)

    def _refresh_bodies(self) -> None:
        P = self.P
        k = P[forces.BODY_NODE_WANT]
        n = third_body.NODE_VALUES
        if P[forces.BODY_NODE] == k - 1:
            P[forces.BODY_LO:forces.BODY_LO + n] = P[forces.BODY_HI:forces.BODY_HI + n]
        else:
            P[forces.BODY_LO:forces.BODY_LO + n] = self._bodies_at_node(k)
        P[forces.BODY_HI:forces.BODY_HI + n] = self._bodies_at_node(k + 1)
        P[forces.BODY_NODE] = k

    def _refresh_year(self) -> None:
        P = self.P
        jd = float(P[forces.JD_UTC])
        geomagnetic._check_time(self._mag, np.asarray(decimal_year(jd)))   # raises past the model's validity
        jd1, jd2 = split_jd(jd)
        year = int(erfa.jd2cal(jd1, jd2)[0])
        j0a, j0b = erfa.cal2jd(year, 1, 1)
        j1a, j1b = erfa.cal2jd(year + 1, 1, 1)
        P[forces.YEAR] = year
        P[forces.YEAR_J0] = j0a + j0b
        P[forces.YEAR_DAYS] = (j1a + j1b) - (j0a + j0b)

    def _refresh_density(self) -> None:
        """Density and its local scale height at the tick's position (cadence), for the
        models env_update does not refresh itself (forces._refresh_density_msis)."""
        P, env = self.P, self.env
        alt = float(P[forces.ALT])
        lat, lon = math.degrees(P[forces.LLH]), math.degrees(P[forces.LLH + 1])
        a = atmosphere.evaluate(self._atm, np.array([alt, alt + 1000.0]), lat, lon, float(P[forces.JD_UTC]))
        rho0, rho1 = float(a.rho_kgpm3[0]), float(a.rho_kgpm3[1])
        P[forces.RHO0] = rho0
        P[forces.H0] = alt
        P[forces.HSCALE] = 1000.0 / math.log(rho0 / rho1) if 0 < rho1 < rho0 else 1e4
        # Sentman needs T and the mean molecular mass; 1-D models without them use
        # 1000 K and 16 amu (atomic oxygen dominated, ~200-500 km)
        temp = float(a.temp_K[0])
        mmass = float(a.mean_mass_kg[0])
        P[forces.T_ATM] = temp if math.isfinite(temp) else 1000.0
        P[forces.M_MEAN] = mmass if math.isfinite(mmass) else 16.0 * 1.66053906660e-27
        r0, r1, r2 = P[forces.R_ECI:forces.R_ECI + 3].tolist()
        P[forces.R_ALT] = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2) - alt    # |r| as the kernels take it
        P[forces.NEXT_DENSITY_US] = self.t_us + int(env.density_cadence_s * 1e6)

    # ---- actuators ------------------------------------------------------------------

    def command_wheels(self, mode: np.ndarray, value: np.ndarray) -> None:
        self.wheel_cmd.mode[:] = mode
        self.wheel_cmd.value[:] = value

    def command_thruster(self, index: int, on: bool, thrust_N: float) -> None:
        self.thrusters.on[index] = bool(on)
        self.thrusters.command_N[index] = float(thrust_N)
        self._thrust_active = True

    def command_dipole(self, dipole_Am2) -> None:
        self.dipole_cmd[:] = dipole_Am2

    def _thrust_tick(self) -> None:
        """Thrusters over the coming tick (Python: each draws from its own stream).

        Skipped while every thruster is off and idle: then the step is exactly a no-op
        (zero thrust, no propellant, no random draw)."""
        st, P = self.thrusters, self.P
        thrust = actuators.thrust_step(self.spec, st, self.dt_s)
        F_thr, T_thr = actuators.thrust_wrench_body(self.spec, thrust, P[forces.COM:forces.COM + 3].copy())
        P[forces.F_THR:forces.F_THR + 3] = F_thr
        P[forces.TAU_THR:forces.TAU_THR + 3] = T_thr
        self._thrust_active = bool(st.on.any() or thrust.any())

    # ---- stepping -------------------------------------------------------------------

    def step(self) -> None:
        """Advance one tick with the commands now held."""
        P = self.P
        t_us0 = P[forces.T_US]
        msis = self._msis
        if msis is not None and msis._lib._last_used_options is not msis._options:
            msis.prepare()            # another pymsis user changed the model's switches
        thrusting = self._thrust_active
        if thrusting:
            self._thrust_tick()
        if self.fidelity == "6dof":
            # pre_6dof, mj_step x substeps, post_6dof(+ env_update) in one compiled call
            cmd = self.wheel_cmd
            try:
                flags = self._tick(self._wmm, cmd.mode, cmd.value, self.dipole_cmd, self._model_address,
                                   self._data_address, not thrusting)
            except ArithmeticError as err:   # the environment refresh of a state gone NaN
                raise self._divergence(t_us0, repr(err)) from err
            w, (a, b, c) = self._mj_warnings, self._mj_bad
            if w[a] or w[b] or w[c]:
                raise self._divergence(t_us0)
            if thrusting:
                self._update_mass_properties()
                flags = forces.env_update(P, self._wmm, self._qpos, self._qvel, P[forces.T_US])
        else:
            _, flags = forces.orbit_run(P, self._wmm, self._qpos, self._qvel, self.dipole_cmd, 1,
                                        P[forces.T_US] + self.tick_us)
            if not math.isfinite(P[forces.X_ORBIT] + P[forces.X_ORBIT + 3]):   # NaN spreads to all of x in a step
                raise self._divergence(t_us0)
            if thrusting:
                self._update_mass_properties()
        if flags:
            self._serve(flags, P[forces.T_US])

    def step_many(self, n: int) -> None:
        """Advance n ticks with the commands held (the same result as n `step()` calls).

        In the `orbit` fidelity with the thrusters idle the ticks run in one compiled
        loop (`forces.orbit_run`), leaving it only for the rare cache refreshes; values
        only the truth needs (geodetic position, the field) are evaluated at the last
        tick. Otherwise this is a loop over `step()`.
        """
        if self.fidelity != "orbit" or self._thrust_active:
            for _ in range(n):
                self.step()
            return
        P = self.P
        if self._msis is not None:
            self._msis.prepare()
        t_end = P[forces.T_US] + n * self.tick_us
        left = n
        while left > 0:
            done, flags = forces.orbit_run(P, self._wmm, self._qpos, self._qvel, self.dipole_cmd, left, t_end)
            left -= done
            if not math.isfinite(P[forces.X_ORBIT] + P[forces.X_ORBIT + 3]):
                raise self._divergence(P[forces.T_US] - self.tick_us, f"within the last {done} ticks")
            if flags:
                self._serve(flags, t_end)

    def commanded_attitude(self) -> np.ndarray:
        """Attitude in the `orbit` fidelity: velocity-aligned, times the pointing error."""
        R = np.empty((3, 3))
        forces.velocity_pointing(self.P, R)
        return R

    # ---- truth ----------------------------------------------------------------------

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
