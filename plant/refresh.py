"""The Python side of the plant's environment refresh: the rare cache refreshes the
compiled tick asks for, and the divergence check around them.

`tick.env_update` refreshes the tick-held environment in compiled code and returns
NEED_* flags for what it cannot do itself: a new UTC day (TAI - UTC from ERFA), a new
precession-nutation grid node (erfa.c2i06a), a new calendar year (the WMM decimal
year), a new Sun and Moon grid node (plant.environment.third_body, ERFA), and the
density of a model without a compiled refresh (NRLMSISE-00 through pymsis).
`EnvironmentRefresh` serves them (`_serve`) and calls the kernel again until it
settles; a state gone non-finite, or a refresh that never settles, ends the stepping
with `PlantDiverged` naming what diverged. `Plant` inherits it.
"""

from __future__ import annotations

import math

import erfa
import mujoco
import numpy as np

from plant import forces
from plant.constants import JD_J2000, SECONDS_PER_DAY
from plant.environment import atmosphere, geomagnetic, third_body
from plant.environment.time import decimal_year, split_jd, split_jd_parts

# MuJoCo's instability warnings (mj_checkPos / mj_checkVel / mj_checkAcc: NaN, inf or
# |x| > mjMAXVAL = 1e10) and the state vector each names
_MJ_BAD_STATE = ((int(mujoco.mjtWarning.mjWARN_BADQPOS), "qpos"), (int(mujoco.mjtWarning.mjWARN_BADQVEL), "qvel"),
                 (int(mujoco.mjtWarning.mjWARN_BADQACC), "qacc"))
# the environment refresh asks for at most a day, a grid node (twice across a day
# boundary), a year and a Sun-Moon node in one tick: more passes mean values it can
# never settle on
_MAX_REFRESH_PASSES = 8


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


class EnvironmentRefresh:
    """The cache refreshes of `Plant` (a mixin: it uses the plant's block `P`, epoch,
    environment config and state)."""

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
