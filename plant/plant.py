"""The plant: the truth of a run, in either fidelity, stepped one tick at a time.

`Plant` owns the mutable state of the spacecraft (the MjData of our own code): the
MuJoCo model and data in the `6dof` fidelity (free body, wheels on hinges, the
passive-force callback applying every environment force at every RK4 stage), or
the point-mass state in the `orbit` fidelity (same force kernel, attitude given by
the commanded pointing plus an optional pointing error, as the seed theses
simulate). Each tick it takes the actuator commands as they arrived from the flight
software, advances by one tick, and hands out a `TruthSample`.

All per-tick work is compiled (`plant.tick` around the force model `plant.forces`,
both over the parameter block P whose named fields `plant.block` defines) and, in the
`6dof` fidelity, runs as one call (`passive.tick_kernel`): the wheel law, dipole clamp
and floating-origin anchor (`pre_6dof`), MuJoCo's C `mj_step` (called from compiled
code, not through the bindings), then `post_6dof_env`, which moves the origin on and
refreshes the environment held in P: UTC, GCRF -> ITRF, the CoM's ITRF state and
geodetic position, Sun, shadow, the geomagnetic field, the Sun and Moon grid and, on
its cadence, the density (NRLMSIS 2.x through its compiled routine, the 1-D models
through their kernels: `tick._refresh_density`). This module builds the plant and
steps it; what it is configured with is `plant.config`, the Python side of the rare
cache refreshes `plant.refresh`, what it reports (state, truth, wrench, energy)
`plant.readout`. MuJoCo steps the spacecraft's model without its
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
- Sun and Moon gravity (`third_body`, off by default): ERFA's epv00 / moon98 states on
  a 1 h grid, cubic Hermite in between (~1 m of the Moon: tests/unit/test_plant_third_body.py).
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
The plant's public views for compiled loops that compose its kernels (`state_views`,
`truth_width`, `serve`, `set_propellant_mass`, `thrusters_changed`) are here beside the
state they expose, which keeps this module a little over 500 lines.
Speed: benchmarks/bench_plant.py (a 12-plate 3U with the full environment: about
16-17 us a 6dof tick with truth, 2 us an orbit tick through step_many, on a 2-core
machine shared with other work).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from plant import actuators, block, forces, passive, tick
from plant.config import ECLIPSE_MODELS, GRAVITY_MODELS, EnvironmentConfig, atmosphere_spec, atmosphere_values
from plant.constants import G0_MPS2, GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M
from plant.environment import atmosphere, frames, geomagnetic, gravity
from plant.environment.time import Epoch
from plant.mjcf import spacecraft_mjcf
from plant.readout import TruthReadout, specific_energy_at
from plant.attitude import quat_from_matrix, quat_to_matrix, velocity_pointing_matrix
from plant.refresh import _MJ_BAD_STATE, EnvironmentRefresh, PlantDiverged
from plant.spacecraft import SpacecraftSpec

__all__ = ["EnvironmentConfig", "Plant", "PlantDiverged", "quat_from_matrix", "quat_to_matrix",
           "specific_energy_at", "velocity_pointing_matrix"]


class StateViews(NamedTuple):
    """The plant's in-place arrays for compiled loops that compose its kernels."""

    wmm: np.ndarray                  # the field model's planes (forces.env_update)
    qpos: np.ndarray                 # MuJoCo's qpos (6dof) or its stand-in (orbit)
    qvel: np.ndarray
    held_propellant_kg: np.ndarray   # (1,) the propellant the mass was last set for
    tank_share: np.ndarray           # (k,) each tank's share of the propellant
    dry_mass_kg: float               # the spacecraft without propellant


class Plant(EnvironmentRefresh, TruthReadout):
    """The truth plant. Build once from the frozen specs; `step()` advances one tick."""

    def __init__(self, spacecraft: SpacecraftSpec, env: EnvironmentConfig, epoch: Epoch,
                 r_eci_m, v_eci_mps, q_ib=None, w_body_radps=(0.0, 0.0, 0.0), *,
                 tick_us: int = 100_000, fidelity: str = "6dof", substeps: int = 1,
                 seed: int = 0, pointing_error_q=None):
        if fidelity not in ("6dof", "orbit"):
            raise ValueError(f"run.fidelity: unknown fidelity {fidelity!r} (expected 6dof or orbit)")
        if tick_us <= 0 or tick_us % substeps:
            raise ValueError("tick_us must be a positive multiple of substeps")
        if env.eclipse not in ECLIPSE_MODELS:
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
        self._atm = atmosphere_spec(env)
        n_user = forces.block_size(len(self.plates), sh_deg, atmosphere_values(self._atm))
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
        self._mass_prop = None                 # the propellant (kg) the CoM and inertia were last set for
        # the propellant the mass was last set for (NaN: never), updated by the compiled
        # mass kernel (tick.mass_update_kernel) from Python and compiled loops alike
        self._held_prop = np.full(1, math.nan)
        total = spacecraft.propellant_kg
        self._tank_share = np.array([t.propellant_kg / total if total > 0 else 0.0 for t in spacecraft.thrusters],
                                    float)
        self.delta_v_mps = 0.0                 # ΔV delivered by the thrusters so far (sum of T/m dt)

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
        self.set_propellant_mass()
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

    @property
    def spec(self) -> SpacecraftSpec:
        return self._spec

    @spec.setter
    def spec(self, spec: SpacecraftSpec) -> None:
        """A spec swapped during a run (a thruster fault's misalignment): the thrusters'
        geometry the thrusting kernel reads follows it."""
        self._spec = spec
        st = getattr(self, "thrusters", None)
        if st is not None:
            st.direction_body, st.position_body_m = actuators.thruster_geometry(spec)

    # ---- what compiled loops composing the plant's kernels need -----------------------

    @property
    def truth_width(self) -> int:
        """Length of the buffer `tick.truth_fill` fills (TruthSample's vectors)."""
        return self._truth_len

    def state_views(self) -> "StateViews":
        """The arrays the plant's compiled kernels step in place (views, not copies)."""
        return StateViews(self._wmm, self._qpos, self._qvel, self._held_prop, self._tank_share,
                          self.spec.dry_mass_kg)

    def serve(self, flags: int, t_end_us: float) -> None:
        """Serve the cache refreshes a compiled `env_update` asked for (its NEED_* flags)."""
        self._serve(flags, t_end_us)

    def thrusters_changed(self) -> None:
        """Call after the thruster state was stepped outside `step()` (a compiled loop):
        the next step runs the thrusters while any is commanded on or still thrusting,
        and the CoM and inertia follow the mass the loop left."""
        st = self.thrusters
        self._thrust_active = bool(st.on.any() or st.thrust_N.any())
        held = float(self._held_prop[0])
        if held == held and held != self._mass_prop:
            self._mass_properties_for(held)

    # ---- parameter block ----------------------------------------------------------

    def _init_block(self, sh_deg: int) -> None:
        P, env = self.P, self.env
        P[forces.N_USERDATA] = len(P)
        P[forces.MAGIC] = forces.MAGIC_VALUE
        P[forces.N_WHEELS] = self.n_wheels
        P[forces.N_PLATES] = len(self.plates)
        P[forces.GRAV_MODEL] = GRAVITY_MODELS[env.gravity]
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
        P[forces.ECLIPSE] = ECLIPSE_MODELS[env.eclipse]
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

    @property
    def atmosphere(self):
        """The atmosphere spec the plant flies in (None: none); assigning one (e.g. a
        variant of it, dataclasses.replace) reloads it into the block."""
        return self._atm

    @atmosphere.setter
    def atmosphere(self, spec) -> None:
        self._atm = spec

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

    def set_propellant_mass(self) -> None:
        """Mass, CoM and inertia for the propellant left; MuJoCo's body follows. The mass
        comes from the compiled kernel the compiled loops call (tick.mass_update_kernel)."""
        v = self.state_views()
        _, changed = tick.mass_update_kernel(self.P, v.held_propellant_kg, v.dry_mass_kg, v.tank_share,
                                             self.thrusters.propellant_kg)
        if changed:
            self._mass_properties_for(float(self._held_prop[0]))

    _update_mass_properties = set_propellant_mass

    def _mass_properties_for(self, prop: float) -> None:
        self._mass_prop = prop
        _, com, inertia = self.spec.mass_properties(prop)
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
            m = P[forces.MASS]
            mdl.body_subtreemass[self._body] = m
            mdl.body_subtreemass[0] = m
        P[forces.COM:forces.COM + 3] = com
        P[forces.INERTIA:forces.INERTIA + 9] = inertia.ravel()
        tab = self._plate_table()
        tab["cp_com"] = tab["cp"] - com         # centres of pressure from the CoM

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
        st = self.thrusters
        st.refill_noise()
        self.delta_v_mps += tick.thrust_tick_kernel(self.P, st.table, st.on, st.command_N, st.propellant_kg,
                                                    st.thrust_N, st.impulse_Ns, st.noise_u, st.noise_row,
                                                    st.direction_body, st.position_body_m, self.dt_s, G0_MPS2)
        self._thrust_active = bool(st.on.any() or st.thrust_N.any())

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
                self.set_propellant_mass()
                flags = forces.env_update(P, self._wmm, self._qpos, self._qvel, P[forces.T_US])
        else:
            _, flags = forces.orbit_run(P, self._wmm, self._qpos, self._qvel, self.dipole_cmd, 1,
                                        P[forces.T_US] + self.tick_us)
            if not math.isfinite(P[forces.X_ORBIT] + P[forces.X_ORBIT + 3]):   # NaN spreads to all of x in a step
                raise self._divergence(t_us0)
            if thrusting:
                self.set_propellant_mass()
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
