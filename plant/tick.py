"""The plant's compiled tick: actuators in, the step of each fidelity, the environment
refresh, and the truth out.

Owns what happens once per tick around the force model (`plant.forces`): the wheel
law, dipole clamp and floating-origin anchor before MuJoCo's step (`pre_6dof`) and the
origin moved on after it (`post_6dof`); the orbit fidelity's commanded attitude
(`velocity_pointing`) and its tick loop (`orbit_run`); the refresh of the tick-held
environment in the block (`env_update`: UTC from TAI - UTC of the day, GCRF -> ITRF
with the two precession-nutation grid matrices, the CoM's ITRF state and geodetic
position, Sun and shadow, the WMM field, the Sun and Moon grid, and the density:
NRLMSIS 2.x through its compiled routine or a 1-D table, `_refresh_density`); and the
truth vectors (`truth_fill`). A tick leaves compiled code only for the rare UTC-day,
precession-nutation, year and Sun-Moon grid refreshes, which `env_update` asks the
plant for with its NEED_* flags.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from plant import actuators
from plant.block import (DIPOLE, DIPOLE_MAX, ENV_BE, ENV_G, ENV_R, ENV_ROT, ENV_RS, ENV_V, ENV_W, LLH, R_ECEF, R_ECI,
                         R_IB, V_ECI, X_ORBIT, atm_offset, header)
from plant.constants import JD_J2000, R_EARTH_SHADOW_M, R_EQ_WGS84_M, R_SUN_M
from plant.environment import atmosphere, frames, geomagnetic, sun
from plant.forces import STAGE_EXACT, STAGE_FIRST, _quat_to_mat, _surface_cache_store, _surface_wrench, gravity_eci
from plant.forces import orbit_rk4_step

# flags returned by env_update: what the plant must refresh in Python before going on
NEED_DAY = 1          # a new UTC day (TAI - UTC, or a leap-second day: slow path)
NEED_NODE = 2         # the precession-nutation grid moved on
NEED_YEAR = 4         # a new calendar year for the WMM decimal year
NEED_DENSITY = 8      # density refresh due (done after the call: the tick is complete)
NEED_BODIES = 16      # the Sun and Moon grid moved on


@numba.njit(cache=True)
def _clamp_dipole(P, dipole_cmd):
    p = header(P)
    actuators.dipole_clamp_kernel(P[DIPOLE_MAX:DIPOLE_MAX + 3], dipole_cmd, P[DIPOLE:DIPOLE + 3])


@numba.njit(cache=True)
def com_state_6dof(P, qpos, qvel, r, v):
    """CoM position and velocity (GCRF) from the floating origin and MuJoCo's state."""
    p = header(P)
    R = P[ENV_ROT:ENV_ROT + 9].reshape((3, 3))
    _quat_to_mat(qpos[3:7], R)
    com = p.com
    w = qvel[3:6]
    wxc0 = w[1] * com[2] - w[2] * com[1]
    wxc1 = w[2] * com[0] - w[0] * com[2]
    wxc2 = w[0] * com[1] - w[1] * com[0]
    for i in range(3):
        r[i] = p.r_origin[i] + (qpos[i] + (R[i, 0] * com[0] + R[i, 1] * com[1] + R[i, 2] * com[2]))
        v[i] = p.v_origin[i] + (qvel[i] + (R[i, 0] * wxc0 + R[i, 1] * wxc1 + R[i, 2] * wxc2))


@numba.njit(cache=True)
def pre_6dof(P, qpos, qvel, ctrl, wheel_mode, wheel_value, dipole_cmd):
    """Before mj_step: wheel torques into ctrl, dipole clamp, floating-origin anchor."""
    p = header(P)
    nw = int(p.n_wheels)
    actuators.wheel_torque_kernel(p.wheel_tmax[:nw], p.wheel_res[:nw],
                                  p.wheel_wmax[:nw], p.wheel_gain, qvel[6:6 + nw],
                                  wheel_mode, wheel_value, p.wheel_torque[:nw])
    for k in range(nw):
        ctrl[k] = p.wheel_torque[k]
    _clamp_dipole(P, dipole_cmd)
    t0 = p.t_us * 1e-6
    r = P[ENV_R:ENV_R + 3]; v = P[ENV_V:ENV_V + 3]
    com_state_6dof(P, qpos, qvel, r, v)
    g = P[ENV_G:ENV_G + 3]
    gravity_eci(P, t0, r, g)
    for i in range(3):
        p.ref_r[i] = p.r_origin[i]
        p.ref_v[i] = p.v_origin[i]
        p.ref_a[i] = g[i]
    p.t0 = t0
    return t0


@numba.njit(cache=True)
def post_6dof(P, qpos, qvel):
    """After mj_step: move the floating origin on by the tick and zero MuJoCo's offset."""
    p = header(P)
    tau = p.tick_us * 1e-6
    for i in range(3):
        a = p.ref_a[i]
        p.r_origin[i] = (p.r_origin[i] + tau * (p.v_origin[i] + 0.5 * tau * a)) + qpos[i]
        p.v_origin[i] = (p.v_origin[i] + tau * a) + qvel[i]
        qpos[i] = 0.0
        qvel[i] = 0.0
    p.t_us += p.tick_us


@numba.njit(cache=True)
def env_update(P, wmm, qpos, qvel, t_end_us):
    """Refresh the tick-held environment in P at sim time p.t_us; returns NEED_* flags.

    In order: UTC (TAI - UTC of the cached day), GCRF -> ITRF (C interpolated on its
    grid, ERA exact), the CoM state, ITRF state and geodetic position, Sun and shadow,
    the geomagnetic field on its cadence, and whether the density is due. A missing
    cache (new day, grid node or year) returns its flag before anything is written
    that depends on it; the plant refreshes the cache and calls again (idempotent).
    ``t_end_us``: the last tick of a batch (step_many); before it, values only the
    truth needs (geodetic, field when the dynamics do not use it) are skipped.
    """
    p = header(P)
    t_us = p.t_us
    full = t_us >= t_end_us
    if not (p.day_t0_us <= t_us < p.day_t1_us):
        return NEED_DAY
    # UTC within the cached day: SOFA's iauUtctai inverted, the day of DAY_LEN_S SI
    # seconds (86400, or 86401 with a leap second at its end) mapped onto one day of JD
    u1 = p.day_jd1
    u2 = (t_us - p.day_t0_us) / (p.day_len_s * 1e6)
    # GcrfItrfCache: C on the TT grid, linear in between (frames module docstring)
    t_tt_days = (u1 - JD_J2000) + (u2 + p.tt_utc_d)
    x = t_tt_days * 86400.0 / p.frames_cadence
    kn = math.floor(x)
    if kn != p.node:
        p.node_want = kn
        return NEED_NODE
    if p.third_on > 0:
        # a tick crossing a node runs its last stages a fraction of a tick past the
        # upper node on the same cubic (its error there is the interpolation's)
        kb = math.floor(t_us * 1e-6 / p.body_cadence)
        if kb != p.body_node:
            p.body_node_want = kb
            return NEED_BODIES
    p.jd_u1 = u1; p.jd_u2 = u2
    jd = u1 + u2
    p.jd_utc = jd
    sgrid = x - kn
    era = frames.earth_rotation_angle(u1, u2)
    ce = math.cos(era); se = math.sin(era)
    w_e = frames.OMEGA_ERA_RADPS
    eci_pole = p.pole_eci > 0
    for j in range(3):
        c0 = (1.0 - sgrid) * p.c_lo[j] + sgrid * p.c_hi[j]
        c1 = (1.0 - sgrid) * p.c_lo[3 + j] + sgrid * p.c_hi[3 + j]
        c2 = (1.0 - sgrid) * p.c_lo[6 + j] + sgrid * p.c_hi[6 + j]
        p.r_fi[j] = ce * c0 + se * c1
        p.r_fi[3 + j] = -se * c0 + ce * c1
        p.r_fi[6 + j] = c2
        p.rdot_fi[j] = w_e * (-se * c0 + ce * c1)
        p.rdot_fi[3 + j] = w_e * (-ce * c0 - se * c1)
        p.rdot_fi[6 + j] = 0.0
        if eci_pole:
            p.npb[j] = 1.0 if j == 0 else 0.0
            p.npb[3 + j] = 1.0 if j == 1 else 0.0
            p.npb[6 + j] = 1.0 if j == 2 else 0.0
        else:
            p.npb[j] = c0; p.npb[3 + j] = c1; p.npb[6 + j] = c2
    if eci_pole:
        era = math.atan2(p.r_fi[1], p.r_fi[0])
    p.era0 = era
    p.t0 = t_us * 1e-6
    # the CoM state now
    r = P[R_ECI:R_ECI + 3]; v = P[V_ECI:V_ECI + 3]
    if p.fidelity == 0:
        com_state_6dof(P, qpos, qvel, r, v)
    else:
        for i in range(3):
            r[i] = p.x_orbit[i]; v[i] = p.x_orbit[3 + i]
    rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    density_due = p.aero_on > 0 and t_us >= p.next_density_us
    field_due = t_us >= p.next_field_us
    field_eval = field_due and (full or p.mag_on > 0 or t_us + p.field_cadence_us > t_end_us)
    if full or density_due or field_eval:
        for i in range(3):
            p.r_ecef[i] = p.r_fi[3 * i] * r[0] + p.r_fi[3 * i + 1] * r[1] + p.r_fi[3 * i + 2] * r[2]
            p.v_ecef[i] = (p.r_fi[3 * i] * v[0] + p.r_fi[3 * i + 1] * v[1] + p.r_fi[3 * i + 2] * v[2]
                             + p.rdot_fi[3 * i] * r[0] + p.rdot_fi[3 * i + 1] * r[1]
                             + p.rdot_fi[3 * i + 2] * r[2])
    if full or density_due:
        frames.ecef_to_geodetic_kernel(p.r_ecef[0], p.r_ecef[1], p.r_ecef[2], P[LLH:LLH + 3])
        p.alt = p.llh[2] if p.alt_mode == 0 else rn - R_EQ_WGS84_M
    # Sun, flux, shadow
    rs = P[ENV_RS:ENV_RS + 3]
    sun.sun_position_almanac_gcrf_kernel(jd, rs)
    d0 = rs[0] - r[0]; d1 = rs[1] - r[1]; d2 = rs[2] - r[2]
    dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    p.sun[0] = d0 / dn; p.sun[1] = d1 / dn; p.sun[2] = d2 / dn
    p.flux = sun.solar_flux_kernel(r, rs)
    ecl = int(p.eclipse)
    if ecl == 0:
        p.sun_frac = 1.0
    elif ecl == 1:
        p.sun_frac = sun.shadow_fraction_conical_kernel(r, rs, R_SUN_M, R_EARTH_SHADOW_M)
    else:
        p.sun_frac = sun.shadow_fraction_cylindrical_kernel(r, rs, R_EARTH_SHADOW_M)
    # geomagnetic field (truth), GCRF, on its cadence
    if field_due:
        if field_eval:
            # decimal year as NOAA defines it (plant.environment.time.decimal_year)
            jd1 = math.floor(jd - 0.5) + 0.5
            jd2 = jd - jd1
            if not (p.year_j0 <= jd1 < p.year_j0 + p.year_days):
                return NEED_YEAR
            year = p.year + ((jd1 - p.year_j0) + jd2) / p.year_days
            if not (p.wmm_from <= year < p.wmm_to):
                return NEED_YEAR                # the plant raises the model's validity error
            dt_yr = year - p.wmm_epoch
            g_t = wmm[4]; h_t = wmm[5]
            n1 = wmm.shape[1]
            for a in range(n1):
                for b in range(n1):
                    g_t[a, b] = wmm[0, a, b] + dt_yr * wmm[2, a, b]
                    h_t[a, b] = wmm[1, a, b] + dt_yr * wmm[3, a, b]
            be = P[ENV_BE:ENV_BE + 3]
            geomagnetic.b_ecef_work_kernel(g_t, h_t, p.wmm_rref, P[R_ECEF:R_ECEF + 3], be,
                                           wmm[6, :geomagnetic.WORK_ROWS], wmm[7:10])
            for i in range(3):
                bi = p.r_fi[i] * be[0] + p.r_fi[3 + i] * be[1] + p.r_fi[6 + i] * be[2]
                p.b_eci_nt[i] = bi
                p.b_eci[i] = bi * 1e-9
        p.next_field_us = t_us + p.field_cadence_us
    if density_due and p.atm_compiled > 0:
        _refresh_density(P, t_us, rn)
        return 0
    return NEED_DENSITY if density_due else 0


_AMU_16_KG = 16.0 * 1.66053906660e-27
_DEG_PER_RAD = 180.0 / math.pi      # as Python's math.degrees


@numba.njit(cache=True)
def _refresh_density(P, t_us, rn):
    """Plant._refresh_density compiled, for the models env_update refreshes itself
    (ATM_COMPILED): the density at the tick's altitude and 1 km above, the local scale
    height, T and the mean molecular mass (1000 K and 16 amu where the model gives
    none). NRLMSIS 2.x at the geodetic position through its compiled routine, the 1-D
    models through their kernels on the table held in P: the values of
    atmosphere.evaluate."""
    p = header(P)
    alt = p.alt
    kind = int(p.atm_compiled)
    if kind == 1:
        rho0, rho1, temp, _, mmass, _ = atmosphere.msis_pair_kernel(
            np.int64(p.msis_fn), p.jd_utc, p.llh[0] * _DEG_PER_RAD, p.llh[1] * _DEG_PER_RAD, alt, 1000.0,
            p.msis_f107, p.msis_f107a, p.msis_ap)
    else:
        o = atm_offset(P)
        n = int(p.atm_n)
        if kind == 2:
            h0 = P[o:o + n]; r0 = P[o + n:o + 2 * n]; hs = P[o + 2 * n:o + 3 * n]
            rho0 = atmosphere.rho_exponential_kgpm3(alt, h0, r0, hs)
            rho1 = atmosphere.rho_exponential_kgpm3(alt + 1000.0, h0, r0, hs)
        else:
            h = P[o:o + n]; ln_rho = P[o + n:o + 2 * n]
            rho0 = atmosphere.rho_table_kgpm3(alt, h, ln_rho)
            rho1 = atmosphere.rho_table_kgpm3(alt + 1000.0, h, ln_rho)
        temp = p.atm_temp
        mmass = p.atm_mass
    p.rho0 = rho0
    p.h0 = alt
    p.hscale = 1000.0 / math.log(rho0 / rho1) if 0 < rho1 < rho0 else 1e4
    p.t_atm = temp if math.isfinite(temp) else 1000.0
    p.m_mean = mmass if math.isfinite(mmass) else _AMU_16_KG
    p.r_alt = rn - alt
    p.next_density_us = t_us + p.density_cadence_us


@numba.njit(cache=True)
def post_6dof_env(P, wmm, qpos, qvel):
    """post_6dof then env_update: the whole Python-free part after mj_step."""
    post_6dof(P, qpos, qvel)
    return env_update(P, wmm, qpos, qvel, header(P).t_us)


@numba.njit(cache=True)
def velocity_pointing_kernel(r, v, R):
    """Body -> GCRF for velocity-aligned flight: +z along T = v/|v|, +x along the orbit
    normal W = r x v / |r x v|, +y = T x W (seed thesis 000's thrust along T)."""
    vn = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    t0 = v[0] / vn; t1 = v[1] / vn; t2 = v[2] / vn
    w0 = r[1] * v[2] - r[2] * v[1]
    w1 = r[2] * v[0] - r[0] * v[2]
    w2 = r[0] * v[1] - r[1] * v[0]
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    w0 /= wn; w1 /= wn; w2 /= wn
    R[0, 0] = w0; R[0, 1] = t1 * w2 - t2 * w1; R[0, 2] = t0
    R[1, 0] = w1; R[1, 1] = t2 * w0 - t0 * w2; R[1, 2] = t1
    R[2, 0] = w2; R[2, 1] = t0 * w1 - t1 * w0; R[2, 2] = t2


@numba.njit(cache=True)
def velocity_pointing(P, R):
    """Orbit-fidelity attitude: velocity pointing from the CoM state in p.x_orbit, then
    the pointing error (R = R_vel @ R_err)."""
    p = header(P)
    x = P[X_ORBIT:X_ORBIT + 6]
    velocity_pointing_kernel(x[0:3], x[3:6], R)
    if p.perr_on > 0:
        for i in range(3):
            a0 = R[i, 0]; a1 = R[i, 1]; a2 = R[i, 2]
            for j in range(3):
                R[i, j] = a0 * p.perr[j] + a1 * p.perr[3 + j] + a2 * p.perr[6 + j]


@numba.njit(cache=True)
def orbit_run(P, wmm, qpos, qvel, dipole_cmd, n, t_end_us):
    """Up to n orbit-fidelity ticks with the commands held; returns (ticks done, flags).

    Each tick: the commanded attitude, `SUBSTEPS` RK4 steps, the environment refresh.
    Stops early, after the tick, when env_update asks the plant for a cache refresh.
    """
    p = header(P)
    _clamp_dipole(P, dipole_cmd)
    R = P[R_IB:R_IB + 9].reshape((3, 3))
    x = P[X_ORBIT:X_ORBIT + 6]
    ns = int(p.substeps)
    h = p.tick_us * 1e-6 / ns
    for i in range(n):
        velocity_pointing(P, R)
        t0 = p.t_us * 1e-6
        for k in range(ns):
            orbit_rk4_step(P, t0 + k * h, h, x, R)
        p.t_us += p.tick_us
        flags = env_update(P, wmm, qpos, qvel, t_end_us)
        if flags:
            return i + 1, flags
    return n, 0


@numba.njit(cache=True)
def truth_fill(P, qpos, qvel, out):
    """The truth vectors now into out: r(3) v(3) q(4) w(3) b_body_nT(3) sun_body(3)
    f_ng_body(3) wheel speed(n) wheel torque(n) r_ecef(3) v_ecef(3); returns the scalars
    (t_us, jd_utc, sun fraction, solar flux, mass, altitude)."""
    p = header(P)
    R = P[ENV_ROT:ENV_ROT + 9].reshape((3, 3))
    r = out[0:3]; v = out[3:6]
    w = P[ENV_W:ENV_W + 3]
    nw = int(p.n_wheels)
    if p.fidelity == 0:
        com_state_6dof(P, qpos, qvel, r, v)     # leaves R from qpos
        for i in range(4):
            out[6 + i] = qpos[3 + i]
        for i in range(3):
            w[i] = qvel[3 + i]
        for k in range(nw):
            out[22 + k] = qvel[6 + k]
    else:
        for i in range(9):
            R[i // 3, i % 3] = p.r_ib[i]
        for i in range(3):
            r[i] = p.x_orbit[i]; v[i] = p.x_orbit[3 + i]; w[i] = 0.0
        # Shepperd's method, w >= 0 (as quat_from_matrix)
        tr = R[0, 0] + R[1, 1] + R[2, 2]
        if tr > 0:
            s = 2.0 * math.sqrt(tr + 1.0)
            q0 = 0.25 * s; q1 = (R[2, 1] - R[1, 2]) / s; q2 = (R[0, 2] - R[2, 0]) / s; q3 = (R[1, 0] - R[0, 1]) / s
        elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
            s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
            q0 = (R[2, 1] - R[1, 2]) / s; q1 = 0.25 * s; q2 = (R[0, 1] + R[1, 0]) / s; q3 = (R[0, 2] + R[2, 0]) / s
        elif R[1, 1] > R[2, 2]:
            s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
            q0 = (R[0, 2] - R[2, 0]) / s; q1 = (R[0, 1] + R[1, 0]) / s; q2 = 0.25 * s; q3 = (R[1, 2] + R[2, 1]) / s
        else:
            s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
            q0 = (R[1, 0] - R[0, 1]) / s; q1 = (R[0, 2] + R[2, 0]) / s; q2 = (R[1, 2] + R[2, 1]) / s; q3 = 0.25 * s
        qn = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        if q0 < 0:
            qn = -qn
        out[6] = q0 / qn; out[7] = q1 / qn; out[8] = q2 / qn; out[9] = q3 / qn
        for k in range(nw):
            out[22 + k] = 0.0
    for i in range(3):
        out[10 + i] = w[i]
        out[13 + i] = R[0, i] * p.b_eci_nt[0] + R[1, i] * p.b_eci_nt[1] + R[2, i] * p.b_eci_nt[2]
        out[16 + i] = R[0, i] * p.sun[0] + R[1, i] * p.sun[1] + R[2, i] * p.sun[2]
    # f_ng: the surface forces only (what wrench_com adds to gravity, same arithmetic);
    # in 6dof kept for the next tick's first RK4 stage, which starts from this state
    six_dof = p.fidelity == 0
    Fb0, Fb1, Fb2, Tb0, Tb1, Tb2 = _surface_wrench(P, r, v, R, STAGE_FIRST if six_dof else STAGE_EXACT)
    if six_dof:
        _surface_cache_store(P, r, v, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2)
    m = p.mass
    out[19] = Fb0 / m; out[20] = Fb1 / m; out[21] = Fb2 / m
    for k in range(nw):
        out[22 + nw + k] = p.wheel_torque[k]
    o = 22 + 2 * nw
    for i in range(3):
        out[o + i] = p.r_ecef[i]
        out[o + 3 + i] = p.v_ecef[i]
    return p.t_us, p.jd_utc, p.sun_frac, p.flux, p.mass, p.alt




@numba.njit(cache=True)
def thrust_tick_kernel(P, table, on, command_N, propellant_kg, thrust_N, impulse_Ns, noise_u, noise_row,
                       direction_body, position_body_m, dt_s, g0):
    """The thrusters over one tick and their wrench into the block; returns the tick's
    ΔV (m/s: the thrust summed over the thrusters, over the mass before the tick).

    The one implementation of a thrusting tick: `Plant.step` and the compiled
    long-mission loop of the bench both call it. The torque is about the CoM the block
    holds (body axes); each thruster pushes along its own force direction."""
    p = header(P)
    m_before = p.mass
    actuators.thrust_kernel(table, on, command_N, propellant_kg, thrust_N, impulse_Ns, noise_u, noise_row,
                            dt_s, g0)
    f0 = f1 = f2 = t0 = t1 = t2 = 0.0
    thrust_sum_N = 0.0
    for i in range(table.shape[0]):
        a0 = thrust_N[i] * direction_body[i, 0]
        a1 = thrust_N[i] * direction_body[i, 1]
        a2 = thrust_N[i] * direction_body[i, 2]
        d0 = position_body_m[i, 0] - p.com[0]
        d1 = position_body_m[i, 1] - p.com[1]
        d2 = position_body_m[i, 2] - p.com[2]
        f0 += a0
        f1 += a1
        f2 += a2
        t0 += d1 * a2 - d2 * a1
        t1 += d2 * a0 - d0 * a2
        t2 += d0 * a1 - d1 * a0
        thrust_sum_N += thrust_N[i]
    p.f_thr[0] = f0
    p.f_thr[1] = f1
    p.f_thr[2] = f2
    p.tau_thr[0] = t0
    p.tau_thr[1] = t1
    p.tau_thr[2] = t2
    return thrust_sum_N / m_before * dt_s


@numba.njit(cache=True)
def mass_update_kernel(P, held_propellant_kg, dry_mass_kg, tank_share, propellant_kg):
    """The block's mass for the propellant left; returns (propellant left, kg; whether
    the mass changed). `held_propellant_kg[0]`: the propellant the mass was last set
    for (NaN: never); a change under 1 µg is not applied (the mass properties, and in
    6dof MuJoCo's body, are not recomputed for round-off). The mass is the dry mass
    plus each tank's share, summed in the order `SpacecraftSpec.mass_properties` sums
    its parts, so both give the same value bit for bit."""
    prop = 0.0
    for i in range(propellant_kg.shape[0]):
        prop += propellant_kg[i]
    held = held_propellant_kg[0]
    if held == held and abs(held - prop) < 1e-6:
        return prop, False
    held_propellant_kg[0] = prop
    m = dry_mass_kg
    for i in range(tank_share.shape[0]):
        mp = prop * tank_share[i]
        if mp > 0:
            m += mp
    header(P).mass = m
    return prop, True
