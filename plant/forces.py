"""The force model of the plant: every force and torque on the spacecraft at one state,
as compiled kernels over the parameter block (plant.block).

Both fidelities call the same compiled kernel, `wrench_com`, which sums at the
centre of mass: gravity (point mass, zonal J2..J6 or spherical harmonics in the
Earth-fixed frame, plus the Sun and Moon as point masses when switched on), free-
molecular drag and lift of every plate in the co-rotating atmosphere, solar radiation
pressure on the sunlit plates, gravity-gradient and magnetic (m × B) torques, and the
thrusters' force and torque. The `6dof` plant calls it from MuJoCo's passive-force
callback at every RK4 stage (`wrench_6dof_stage`, through `plant.passive`); the
`orbit` plant from its own RK4 with the attitude given (`orbit_rk4_step`). The tick
around them (actuators in, environment refresh out, the truth) is `plant.tick`.

The kernels read the block's named fields (`p = header(P)`: `p.mu`, `p.sun[1]`; the
plates as records, `pl.area`), the tick-held environment among them: the GCRF->pole
matrix and Earth rotation angle at the tick, the density at the tick's altitude with
the local scale height, so that the stage density is rho0·exp(-(h-h0)/H), exact for
an exponential atmosphere and second order otherwise, the Sun direction, radiation
pressure, shadow fraction, geomagnetic field, commanded dipole and thrust. They do no
heap allocation per stage or per tick: the plate table is read in place and work
vectors live in the block's work fields, one set per caller level. The stage-
dependent parts (position, velocity, attitude, the Earth's rotation within the step)
are evaluated at every call, with two reuses: the truth (`tick.truth_fill`) evaluates
the surface wrench (thrust, plates, SRP) at the state the next tick's first RK4 stage
starts from, and that stage takes it over when its state and every block value the
wrench reads are bit-for-bit those the truth used (`_surface_cache_hit`), else
recomputes (exact); and the later RK4 stages take each plate's erf and exp by Taylor
expansion about the first stage's values (`_surface_wrench`, plates.erf_exp_taylor;
error < 5e-9 of the flux terms, measured in tests/unit/test_plant_stage_expansion.py).
Per-call constants are hoisted: the thermal speed sqrt(2kT/m) changes only with the
atmosphere refresh (`_thermal_speed`), the speed ratio's terms once per call, one
erf and one exp per two-sided plate.

The block's field offsets (`MU`, `SUN`, ...) and the tick kernels (`env_update`,
`orbit_run`, `truth_fill`, ...) are importable from here too, for the callers that take
the compiled plant from one module.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from plant.block import *  # noqa: F403 - the field offsets, for numpy callers (forces.MU)
from plant.block import OFFSET, atm_offset, block_size, header, plate, plate_stage, sh_offset  # noqa: F401
from plant.block import ENV_BE, ENV_FNG, ENV_R, ENV_ROT, ENV_RS, ENV_W, WORK_A
from plant.constants import R_EARTH_SHADOW_M, R_SUN_M
from plant.environment import geomagnetic, gravity, sun, third_body
from plant.environment import plates as plate_models

assert third_body.NODE_VALUES == BODY_NODE_VALUES

# every block value _surface_wrench reads that can change during a run (the rest is
# configuration and the plate table, whose CoM-relative centres follow com), as
# offsets into P generated from the field names: the surface cache compares them
_SURFACE_INPUTS = np.array(
    [OFFSET["sun_frac"]] + [OFFSET["npb"] + i for i in (6, 7, 8)]
    + [OFFSET[f] for f in ("r_alt", "rho0", "h0", "hscale", "t_atm", "m_mean")]
    + [OFFSET["sun"] + i for i in range(3)] + [OFFSET["flux"]]
    + [OFFSET["f_thr"] + i for i in range(3)] + [OFFSET["tau_thr"] + i for i in range(3)]
    + [OFFSET["com"] + i for i in range(3)], dtype=np.int64)
assert len(_SURFACE_INPUTS) == HEADER.fields["sc_env"][0].shape[0]

# how _surface_wrench evaluates a plate's erf and exp
STAGE_EXACT = 0       # exactly, nothing kept (truth, batch evaluator, wrench queries)
STAGE_FIRST = 1       # exactly, kept as the step's expansion point (first RK4 stage, 6dof truth)
STAGE_LATER = 2       # by Taylor from the kept values when close enough (later RK4 stages)


@numba.njit(cache=True, inline="always")
def _quat_to_mat(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    w *= n; x *= n; y *= n; z *= n
    R[0, 0] = 1 - 2 * (y * y + z * z); R[0, 1] = 2 * (x * y - w * z); R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z); R[1, 1] = 1 - 2 * (x * x + z * z); R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y); R[2, 1] = 2 * (y * z + w * x); R[2, 2] = 1 - 2 * (x * x + y * y)


@numba.njit(cache=True)
def gravity_eci(P, t, r, out):
    """Gravitational acceleration (m/s^2, GCRF) at r (GCRF), sim time t."""
    _gravity_eci(P, t, r, out)


@numba.njit(cache=True, inline="always")
def _gravity_eci(P, t, r, out):
    # inlined into the stage kernels, which hand it record fields (plant.block's rule)
    p = header(P)
    model = int(p.grav_model)
    mu = p.mu
    if model == 0:
        rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        k = -mu / (rn * rn * rn)
        out[0] = k * r[0]; out[1] = k * r[1]; out[2] = k * r[2]
    else:
        # pole frame (CIRS) coordinates
        rp0 = p.npb[0] * r[0] + p.npb[1] * r[1] + p.npb[2] * r[2]
        rp1 = p.npb[3] * r[0] + p.npb[4] * r[1] + p.npb[5] * r[2]
        rp2 = p.npb[6] * r[0] + p.npb[7] * r[1] + p.npb[8] * r[2]
        a = P[WORK_A:WORK_A + 3]
        if model == 1:
            gravity.accel_zonal_kernel(rp0, rp1, rp2, mu, p.r_eq, p.j[:1 + int(p.zonal_deg)], a)
            ap0 = a[0]; ap1 = a[1]; ap2 = a[2]
        else:
            # Earth-fixed: rotate by the Earth rotation angle at the stage time
            theta = p.era0 + p.omega_e * (t - p.t0)
            c = math.cos(theta); s = math.sin(theta)
            n = int(p.sh_deg)
            o = sh_offset(P)
            nc = (n + 1) * (n + 1)
            gravity.accel_sh_kernel(c * rp0 + s * rp1, -s * rp0 + c * rp1, rp2, mu, p.r_eq,
                                    P[o:o + nc].reshape((n + 1, n + 1)),
                                    P[o + nc:o + 2 * nc].reshape((n + 1, n + 1)), n, a)
            ap0 = c * a[0] - s * a[1]; ap1 = s * a[0] + c * a[1]; ap2 = a[2]
        for i in range(3):
            out[i] = p.npb[i] * ap0 + p.npb[3 + i] * ap1 + p.npb[6 + i] * ap2
    if p.third_on > 0:
        # the Sun and Moon at the stage time, between the two grid nodes env_update keeps
        h = p.body_cadence
        s = (t - p.body_node * h) / h
        a0, a1, a2 = third_body.accel_sun_moon_kernel(p.body_lo, p.body_hi, h, s, r[0], r[1], r[2])
        out[0] += a0; out[1] += a1; out[2] += a2


@numba.njit(cache=True)
def specific_energy(P, r, v):
    """E = v^2/2 - U (m^2/s^2) of the CoM state r, v (GCRF) in the Earth gravity model
    gravity_eci integrates, with the frames held for the instant now (the pole matrix
    and Earth rotation angle of the last env_update). The Sun and Moon are left out:
    their potential depends on time, so no energy of theirs is conserved."""
    p = header(P)
    n = int(p.sh_deg)
    o = sh_offset(P)
    nc = (n + 1) * (n + 1)
    u = gravity.potential_model_kernel(int(p.grav_model), r, p.npb, p.era0, p.mu, p.r_eq,
                                       p.j[:1 + int(p.zonal_deg)], P[o:o + nc].reshape((n + 1, n + 1)),
                                       P[o + nc:o + 2 * nc].reshape((n + 1, n + 1)), n)
    return 0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) - u


@numba.njit(cache=True, inline="always")
def _thermal_speed(P):
    """sqrt(2 k T / m) of the atmosphere held in P (0: hyperthermal), derived once per
    change of T_ATM or M_MEAN (they change only at a density refresh), not per stage."""
    p = header(P)
    if p.thermal_t != p.t_atm or p.thermal_m != p.m_mean:
        p.thermal = plate_models.thermal_speed(p.t_atm, p.m_mean)
        p.thermal_t = p.t_atm
        p.thermal_m = p.m_mean
    return p.thermal


@numba.njit(cache=True, inline="always")
def _surface_wrench(P, r, v, R, stage):
    """Thrust, plate drag and lift, and SRP at one state: (force, torque about the CoM),
    both body frame, as six scalars: the non-gravitational part of wrench_com.

    The plates are read in place from the table in P, one erf and one exp per plate
    (two-sided plates share them between their faces, one-sided faces turned away from
    the flow are skipped: plates.SKIP_X), the speed-ratio constants once per call.
    ``stage`` (STAGE_*): at a later RK4 stage, with PLATE_TAYLOR on, erf and exp come
    from the first stage's values by plates.erf_exp_taylor where |x - x0| <=
    plates.TAYLOR_D_MAX (error < 5e-9 of the flux terms), else exactly."""
    p = header(P)
    Fb0 = p.f_thr[0]; Fb1 = p.f_thr[1]; Fb2 = p.f_thr[2]
    Tb0 = p.tau_thr[0]; Tb1 = p.tau_thr[1]; Tb2 = p.tau_thr[2]
    n_pl = int(p.n_plates)
    if n_pl > 0 and p.aero_on > 0:
        # relative wind of the co-rotating atmosphere, in the body frame
        we = p.omega_e
        pole0 = p.npb[6]; pole1 = p.npb[7]; pole2 = p.npb[8]
        vr0 = v[0] - we * (pole1 * r[2] - pole2 * r[1])
        vr1 = v[1] - we * (pole2 * r[0] - pole0 * r[2])
        vr2 = v[2] - we * (pole0 * r[1] - pole1 * r[0])
        vb0 = R[0, 0] * vr0 + R[1, 0] * vr1 + R[2, 0] * vr2
        vb1 = R[0, 1] * vr0 + R[1, 1] * vr1 + R[2, 1] * vr2
        vb2 = R[0, 2] * vr0 + R[1, 2] * vr1 + R[2, 2] * vr2
        v2 = vb0 * vb0 + vb1 * vb1 + vb2 * vb2
        rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        h = rn - p.r_alt
        rho = p.rho0 * math.exp(-(h - p.h0) / p.hscale)
        lift = p.lift_on > 0
        if v2 > 0.0 and rho != 0.0:
            vn = math.sqrt(v2)
            ux = vb0 / vn; uy = vb1 / vn; uz = vb2 / vn
            s, hyper, e_den, inv_2s2 = plate_models.aero_stage_constants(vn, _thermal_speed(P))
            m_mol = p.m_mean
            rho_v2 = rho * v2
            mv2 = m_mol * v2
            ref = int(p.plate_ref)
            keep = stage == STAGE_FIRST and ref > 0
            expand = stage == STAGE_LATER and ref > 0 and p.plate_taylor > 0
            # plate by plate: each has its own gas-surface model, and without lift only
            # the component along the wind is kept (a drag-only model), torque included
            for k in range(n_pl):
                pl = plate(P, k)
                sk = plate_stage(P, ref, k)         # read and written only when ref > 0
                nx = pl.normal[0]; ny = pl.normal[1]; nz = pl.normal[2]
                two = pl.two_sided > 0.5
                gamma = ux * nx + uy * ny + uz * nz
                x = s * gamma
                if x <= plate_models.SKIP_X and not two:
                    if keep:
                        sk.x0 = math.nan
                    continue
                erf_x = 0.0
                e_raw = 0.0
                if hyper:
                    if keep:
                        sk.x0 = math.nan        # nothing to expand about
                else:
                    if expand and abs(x - sk.x0) <= plate_models.TAYLOR_D_MAX:
                        erf_x, e_raw = plate_models.erf_exp_taylor(x, sk.x0, sk.erf0,
                                                                   sk.exp0)
                    else:
                        erf_x = math.erf(x)
                        e_raw = math.exp(-x ** 2)
                    if keep:
                        sk.x0 = x; sk.erf0 = erf_x; sk.exp0 = e_raw
                specular = pl.specular_aero > 0.5
                vwr = 0.0
                if not specular and m_mol > 0.0:
                    vwr = plate_models.wall_ratio_numerator(pl.wall_temperature) / mv2
                f0, f1, f2 = plate_models.plate_aero_force_given(
                    pl.area, nx, ny, nz, two, pl.accommodation, vwr, specular, ux, uy, uz, rho_v2, gamma, hyper,
                    erf_x, e_raw, e_den, inv_2s2)
                if not lift:
                    d = (f0 * vb0 + f1 * vb1 + f2 * vb2) / v2
                    f0 = d * vb0; f1 = d * vb1; f2 = d * vb2
                Fb0 += f0; Fb1 += f1; Fb2 += f2
                Tb0 += pl.cp_com[1] * f2 - pl.cp_com[2] * f1
                Tb1 += pl.cp_com[2] * f0 - pl.cp_com[0] * f2
                Tb2 += pl.cp_com[0] * f1 - pl.cp_com[1] * f0
    if n_pl > 0 and p.srp_on > 0 and p.sun_frac > 0:
        sb0 = R[0, 0] * p.sun[0] + R[1, 0] * p.sun[1] + R[2, 0] * p.sun[2]
        sb1 = R[0, 1] * p.sun[0] + R[1, 1] * p.sun[1] + R[2, 1] * p.sun[2]
        sb2 = R[0, 2] * p.sun[0] + R[1, 2] * p.sun[1] + R[2, 2] * p.sun[2]
        p_srp = p.flux / plate_models.C_LIGHT_MPS * p.sun_frac
        for k in range(n_pl):
            pl = plate(P, k)
            f0, f1, f2 = plate_models._plate_srp_force(pl.area, pl.normal[0], pl.normal[1], pl.normal[2], pl.two_sided > 0.5,
                                                       pl.specular, pl.diffuse, sb0, sb1, sb2, p_srp)
            Fb0 += f0; Fb1 += f1; Fb2 += f2
            Tb0 += pl.cp_com[1] * f2 - pl.cp_com[2] * f1
            Tb1 += pl.cp_com[2] * f0 - pl.cp_com[0] * f2
            Tb2 += pl.cp_com[0] * f1 - pl.cp_com[1] * f0
    return Fb0, Fb1, Fb2, Tb0, Tb1, Tb2


@numba.njit(cache=True)
def wrench_com(P, t, r, v, R, w_body, F_eci, tau_body, f_ng_body):
    """Total force (GCRF, N) and torque about the CoM (body, N m) at one state.

    r, v: CoM position and velocity (GCRF); R: body->GCRF rotation; w_body: body rate.
    f_ng_body receives the non-gravitational specific force (body, m/s^2), what an
    accelerometer at the CoM measures. No heap allocation: the plate table is read
    in place from P and the work vectors live in P's scratch region.
    """
    _wrench_com_stage(P, t, r, v, R, STAGE_EXACT, F_eci, tau_body, f_ng_body)


@numba.njit(cache=True, inline="always")
def _wrench_com_stage(P, t, r, v, R, stage, F_eci, tau_body, f_ng_body):
    """wrench_com at one integrator stage (``stage``: STAGE_*, see _surface_wrench)."""
    Fb0, Fb1, Fb2, Tb0, Tb1, Tb2 = _surface_wrench(P, r, v, R, stage)
    _wrench_with_surface(P, t, r, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2, F_eci, tau_body, f_ng_body)


@numba.njit(cache=True, inline="always")
def _wrench_with_surface(P, t, r, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2, F_eci, tau_body, f_ng_body):
    """wrench_com's sum given its surface part (body force Fb, torque Tb): gravity,
    gravity-gradient and magnetic torques added."""
    p = header(P)
    m = p.mass
    g = p.work_g
    _gravity_eci(P, t, r, g)
    rn2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    if p.gg_on > 0:
        # 3 mu / r^3 (u x I u), u the nadir-to-zenith unit vector in body (Wertz 1978, eq. 17-43)
        rn = math.sqrt(rn2)
        u0 = (R[0, 0] * r[0] + R[1, 0] * r[1] + R[2, 0] * r[2]) / rn
        u1 = (R[0, 1] * r[0] + R[1, 1] * r[1] + R[2, 1] * r[2]) / rn
        u2 = (R[0, 2] * r[0] + R[1, 2] * r[1] + R[2, 2] * r[2]) / rn
        I = p.inertia
        Iu0 = I[0] * u0 + I[1] * u1 + I[2] * u2
        Iu1 = I[3] * u0 + I[4] * u1 + I[5] * u2
        Iu2 = I[6] * u0 + I[7] * u1 + I[8] * u2
        k = 3.0 * p.mu / (rn2 * rn)
        Tb0 += k * (u1 * Iu2 - u2 * Iu1)
        Tb1 += k * (u2 * Iu0 - u0 * Iu2)
        Tb2 += k * (u0 * Iu1 - u1 * Iu0)
    if p.mag_on > 0:
        bb0 = R[0, 0] * p.b_eci[0] + R[1, 0] * p.b_eci[1] + R[2, 0] * p.b_eci[2]
        bb1 = R[0, 1] * p.b_eci[0] + R[1, 1] * p.b_eci[1] + R[2, 1] * p.b_eci[2]
        bb2 = R[0, 2] * p.b_eci[0] + R[1, 2] * p.b_eci[1] + R[2, 2] * p.b_eci[2]
        mx = p.dipole[0]; my = p.dipole[1]; mz = p.dipole[2]
        Tb0 += my * bb2 - mz * bb1
        Tb1 += mz * bb0 - mx * bb2
        Tb2 += mx * bb1 - my * bb0
    for i in range(3):
        F_eci[i] = m * g[i] + R[i, 0] * Fb0 + R[i, 1] * Fb1 + R[i, 2] * Fb2
    tau_body[0] = Tb0; tau_body[1] = Tb1; tau_body[2] = Tb2
    f_ng_body[0] = Fb0 / m; f_ng_body[1] = Fb1 / m; f_ng_body[2] = Fb2 / m


@numba.njit(cache=True, inline="always")
def _surface_cache_store(P, r, v, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2):
    p = header(P)
    p.sc_val[0] = Fb0; p.sc_val[1] = Fb1; p.sc_val[2] = Fb2
    p.sc_val[3] = Tb0; p.sc_val[4] = Tb1; p.sc_val[5] = Tb2
    for i in range(3):
        p.sc_state[i] = r[i]
        p.sc_state[3 + i] = v[i]
    for i in range(9):
        p.sc_state[6 + i] = R[i // 3, i % 3]
    for j in range(_SURFACE_INPUTS.shape[0]):
        p.sc_env[j] = P[_SURFACE_INPUTS[j]]
    p.sc_valid = 1.0


@numba.njit(cache=True, inline="always")
def _surface_cache_hit(P, r, v, R) -> bool:
    """The stored surface wrench was computed from exactly these inputs."""
    p = header(P)
    if p.sc_valid == 0.0:
        return False
    for i in range(3):
        if p.sc_state[i] != r[i] or p.sc_state[3 + i] != v[i]:
            return False
    for i in range(9):
        if p.sc_state[6 + i] != R[i // 3, i % 3]:
            return False
    for j in range(_SURFACE_INPUTS.shape[0]):
        if p.sc_env[j] != P[_SURFACE_INPUTS[j]]:
            return False
    return True


@numba.njit(cache=True)
def wrench_6dof_stage(P, t, qpos, qvel, qfrc):
    """Add the wrench at one MuJoCo stage to qfrc_passive (free joint + wheel hinges).

    MuJoCo's free joint: qpos = [origin, quat], qvel = [origin velocity, angular
    velocity (body)]; the generalised force dual to them is the force and the
    body-frame torque about the body origin.

    Floating origin: MuJoCo's world is a frame whose origin follows
    r_ref(tau) = R0 + V0 tau + A0 tau^2 / 2 over the tick (tau = t - T0), re-anchored
    at the spacecraft every tick, so MuJoCo sees positions of centimetres and
    velocities of mm/s instead of 7e6 m and 7.5 km/s (whose products lose ~1e-5 of the
    angular momentum per orbit to round-off in MuJoCo's spatial algebra). The frame
    accelerates uniformly, so the only fictitious force is -m A0 at the CoM (no
    torque); RK4 integrates the quadratic r_ref exactly, so the scheme is RK4 of the
    inertial motion.
    """
    p = header(P)
    R = p.stage_rot
    rc = p.stage_rc; vc = p.stage_vc
    F = p.stage_F; T = p.stage_T; fng = p.stage_fng
    _quat_to_mat(qpos[3:7], R)
    com = p.com
    w = qvel[3:6]
    tau = t - p.t0
    wxc0 = w[1] * com[2] - w[2] * com[1]
    wxc1 = w[2] * com[0] - w[0] * com[2]
    wxc2 = w[0] * com[1] - w[1] * com[0]
    for i in range(3):
        rref = p.ref_r[i] + tau * (p.ref_v[i] + 0.5 * tau * p.ref_a[i])
        vref = p.ref_v[i] + tau * p.ref_a[i]
        rc[i] = rref + (qpos[i] + (R[i, 0] * com[0] + R[i, 1] * com[1] + R[i, 2] * com[2]))
        vc[i] = vref + (qvel[i] + (R[i, 0] * wxc0 + R[i, 1] * wxc1 + R[i, 2] * wxc2))
    # The first stage of a tick is the state the truth was just taken at (same r, v, R,
    # bit for bit): its surface wrench, the costly part, is reused when nothing it
    # depends on has changed since (_surface_cache_hit compares every input).
    if tau == 0.0 and _surface_cache_hit(P, rc, vc, R):
        Fb0 = p.sc_val[0]; Fb1 = p.sc_val[1]; Fb2 = p.sc_val[2]
        Tb0 = p.sc_val[3]; Tb1 = p.sc_val[4]; Tb2 = p.sc_val[5]
    else:
        Fb0, Fb1, Fb2, Tb0, Tb1, Tb2 = _surface_wrench(P, rc, vc, R, STAGE_FIRST if tau == 0.0 else STAGE_LATER)
    p.sc_valid = 0.0
    _wrench_with_surface(P, t, rc, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2, F, T, fng)
    m = p.mass
    for i in range(3):
        F[i] -= m * p.ref_a[i]
    # torque about the body origin = torque about the CoM + com x F (body frame)
    Fb0 = R[0, 0] * F[0] + R[1, 0] * F[1] + R[2, 0] * F[2]
    Fb1 = R[0, 1] * F[0] + R[1, 1] * F[1] + R[2, 1] * F[2]
    Fb2 = R[0, 2] * F[0] + R[1, 2] * F[1] + R[2, 2] * F[2]
    qfrc[0] += F[0]; qfrc[1] += F[1]; qfrc[2] += F[2]
    qfrc[3] += T[0] + com[1] * Fb2 - com[2] * Fb1
    qfrc[4] += T[1] + com[2] * Fb0 - com[0] * Fb2
    qfrc[5] += T[2] + com[0] * Fb1 - com[1] * Fb0
    nw = int(p.n_wheels)
    for k in range(nw):
        wk = qvel[6 + k]
        tc = p.wheel_friction[2 * k]
        cv = p.wheel_friction[2 * k + 1]
        # the motor torque of the tick (pre_6dof: clamped to the motor's range, so
        # MuJoCo's own actuation stage, disabled in the plant's model, would add the
        # same), then Coulomb friction smoothed over 0.01 rad/s so that the ODE stays
        # Lipschitz
        qfrc[6 + k] += p.wheel_torque[k] - cv * wk - tc * math.tanh(wk / 0.01)


@numba.njit(cache=True)
def orbit_rk4_step(P, t, h, x, R_ib):
    """One RK4 step of the point-mass translational state x = [r, v] (GCRF), in place.

    The attitude R_ib is held over the step (it is given, not integrated, in the
    `orbit` fidelity). The stage values are left in p.orbit_* (the last stage's).
    """
    p = header(P)
    k = p.orbit_k
    xs = p.orbit_xs
    F = p.orbit_F; T = p.orbit_T; fng = p.orbit_fng; w0 = p.orbit_w0
    w0[0] = 0.0; w0[1] = 0.0; w0[2] = 0.0
    m = p.mass
    for s in range(4):
        if s == 0:
            for i in range(6):
                xs[i] = x[i]
            ts = t
        else:
            c = 0.5 if s < 3 else 1.0
            for i in range(6):
                xs[i] = x[i] + c * h * k[s - 1, i]
            ts = t + c * h
        _wrench_com_stage(P, ts, xs[0:3], xs[3:6], R_ib, STAGE_FIRST if s == 0 else STAGE_LATER, F, T, fng)
        for i in range(3):
            k[s, i] = xs[3 + i]
            k[s, 3 + i] = F[i] / m
    for i in range(6):
        x[i] += h / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])

@numba.njit(cache=True)
def evaluate_states(P, wmm, r_eci, v_eci, q_ib, F_eci, tau_body, b_body_nT):
    """Environment and wrench at many states at the plant's current instant.

    Per state: ITRF position, the WMM field (coefficients at the instant, wmm[4:6]),
    the shadow of the state's own position, density by the tick's scale-height
    extrapolation, and the full wrench_com (gravity, plates with drag/lift and SRP,
    gravity gradient, magnetic torque). Used for Monte Carlo clouds and the benchmarks.
    """
    p = header(P)
    R = P[ENV_ROT:ENV_ROT + 9].reshape((3, 3))
    rs = P[ENV_RS:ENV_RS + 3]
    sun.sun_position_almanac_gcrf_kernel(p.jd_utc, rs)
    w0 = P[ENV_W:ENV_W + 3]
    fng = P[ENV_FNG:ENV_FNG + 3]
    re = P[ENV_R:ENV_R + 3]; be = P[ENV_BE:ENV_BE + 3]
    w0[0] = 0.0; w0[1] = 0.0; w0[2] = 0.0
    b_saved = p.b_eci.copy()
    frac_saved = p.sun_frac
    sun_saved = p.sun.copy()
    ecl = int(p.eclipse)
    for k in range(r_eci.shape[0]):
        r = r_eci[k]
        for i in range(3):
            re[i] = p.r_fi[3 * i] * r[0] + p.r_fi[3 * i + 1] * r[1] + p.r_fi[3 * i + 2] * r[2]
        geomagnetic.b_ecef_work_kernel(wmm[4], wmm[5], p.wmm_rref, re, be, wmm[6, :geomagnetic.WORK_ROWS],
                                       wmm[7:10])
        for i in range(3):
            p.b_eci[i] = 1e-9 * (p.r_fi[i] * be[0] + p.r_fi[3 + i] * be[1] + p.r_fi[6 + i] * be[2])
        d0 = rs[0] - r[0]; d1 = rs[1] - r[1]; d2 = rs[2] - r[2]
        dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        p.sun[0] = d0 / dn; p.sun[1] = d1 / dn; p.sun[2] = d2 / dn
        if ecl == 1:
            p.sun_frac = sun.shadow_fraction_conical_kernel(r, rs, R_SUN_M, R_EARTH_SHADOW_M)
        elif ecl == 2:
            p.sun_frac = sun.shadow_fraction_cylindrical_kernel(r, rs, R_EARTH_SHADOW_M)
        _quat_to_mat(q_ib[k], R)
        wrench_com(P, p.t_us * 1e-6, r, v_eci[k], R, w0, F_eci[k], tau_body[k], fng)
        for i in range(3):
            b_body_nT[k, i] = 1e9 * (R[0, i] * p.b_eci[0] + R[1, i] * p.b_eci[1] + R[2, i] * p.b_eci[2])
    for i in range(3):
        p.b_eci[i] = b_saved[i]
        p.sun[i] = sun_saved[i]
    p.sun_frac = frac_saved


# the tick kernels, for callers that take the whole compiled plant from this module
from plant.tick import (NEED_BODIES, NEED_DAY, NEED_DENSITY, NEED_NODE, NEED_YEAR,  # noqa: E402,F401
                        _clamp_dipole, _refresh_density, com_state_6dof, env_update, orbit_run,
                        post_6dof, post_6dof_env, pre_6dof, truth_fill, velocity_pointing,
                        velocity_pointing_kernel)
