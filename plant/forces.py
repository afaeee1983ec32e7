"""The force model of the plant: every force and torque on the spacecraft at one state.

Both fidelities call the same compiled kernel, `wrench_com`, which sums at the
centre of mass: gravity (point mass, zonal J2..J6 or spherical harmonics in the
Earth-fixed frame), free-molecular drag and lift of every plate in the co-rotating
atmosphere, solar radiation pressure on the sunlit plates, gravity-gradient and
magnetic (m × B) torques, and the thrusters' force and torque. The `6dof` plant calls
it from MuJoCo's passive-force callback at every RK4 stage (`plant.passive`); the
`orbit` plant calls it from its own RK4 with the attitude given.

What changes slowly is evaluated by the plant once per tick and held in the flat
float64 parameter block `P` (one array, so it can live in `mjData.userdata`):
the GCRF->pole matrix and the Earth rotation angle at the tick, the density at the
tick's altitude with the local scale height (the stage density is
rho0·exp(-(h-h0)/H), exact for an exponential atmosphere and second order
otherwise), the Sun direction and radiation pressure with the shadow fraction, the
geomagnetic field, the commanded dipole and thrust. The stage-dependent parts
(position, velocity, attitude, the Earth's rotation within the step) are evaluated
at every call.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from plant.environment import gravity, plates as plate_models

# ---- parameter block layout (indices into P) ------------------------------------
N_USERDATA = 0       # total length of the block (read by the callback)
N_WHEELS = 1
N_PLATES = 2
GRAV_MODEL = 3       # 0 point mass, 1 zonal, 2 spherical harmonics
ZONAL_DEG = 4
SH_DEG = 5
AERO_ON = 6          # 0 none, 1 drag and lift
LIFT_ON = 7          # 0: keep only the drag component of the plate force
SRP_ON = 8
GG_ON = 9
MAG_ON = 10
MU = 11
R_EQ = 12
J0 = 13              # J[0..6] at 13..19
OMEGA_E = 20
NPB = 21             # 21..29: GCRF -> CIRS (pole frame) matrix, row-major
ERA0 = 30            # Earth rotation angle at T0 (rad)
T0 = 31              # sim time of the tick start (s)
RHO0 = 32            # density at the tick (kg/m^3)
H0 = 33              # altitude at the tick (m, above the spherical/local radius)
HSCALE = 34          # local density scale height (m)
T_ATM = 35           # atmospheric temperature (K)
M_MEAN = 36          # mean molecular mass (kg)
SUN = 37             # 37..39 unit vector to the Sun, GCRF
FLUX = 40            # solar flux at the spacecraft, unshadowed (W/m^2)
B_ECI = 41           # 41..43 geomagnetic field, GCRF (T)
DIPOLE = 44          # 44..46 magnetorquer dipole, body (A m^2)
F_THR = 47           # 47..49 thruster force, body (N)
TAU_THR = 50         # 50..52 thruster torque about the CoM, body (N m)
MASS = 53
COM = 54             # 54..56 centre of mass from the body origin, body (m)
INERTIA = 57         # 57..65 inertia about the CoM, body (row-major)
R_ALT = 66           # radius subtracted from |r| to get the altitude (m) at the tick
WHEEL_FRICTION = 67  # 67..78: (coulomb N m, viscous N m s) for up to 6 wheels
MAX_WHEELS = 6
SUN_FRAC = 79         # visible fraction of the solar disc (1 sunlit, 0 umbra)
MAGIC = 80            # marks a block written by the plant (other MjData are left alone)
MAGIC_VALUE = 7.2973525693e-3
REF_R = 84            # 84..86 floating origin at T0: position (GCRF, m)
REF_V = 87            # 87..89 its velocity (m/s)
REF_A = 90            # 90..92 its constant acceleration over the tick (m/s^2)
PARAM_HEADER = 96
PLATE_STRIDE = 14    # area, n(3), cp(3) from the body origin, two_sided, accommodation, Tw,
                     # absorbed, specular, diffuse, specular_aero


def block_size(n_plates: int, sh_degree: int) -> int:
    return PARAM_HEADER + PLATE_STRIDE * n_plates + 2 * (sh_degree + 1) ** 2


@numba.njit(cache=True)
def sh_offset(P) -> int:
    return PARAM_HEADER + PLATE_STRIDE * int(P[N_PLATES])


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
    model = int(P[GRAV_MODEL])
    mu = P[MU]
    if model == 0:
        rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        k = -mu / (rn * rn * rn)
        out[0] = k * r[0]; out[1] = k * r[1]; out[2] = k * r[2]
        return
    # pole frame (CIRS) coordinates
    rp = np.empty(3)
    for i in range(3):
        rp[i] = P[NPB + 3 * i] * r[0] + P[NPB + 3 * i + 1] * r[1] + P[NPB + 3 * i + 2] * r[2]
    ap = np.empty(3)
    if model == 1:
        gravity.accel_zonal_kernel(rp[0], rp[1], rp[2], mu, P[R_EQ], P[J0:J0 + 1 + int(P[ZONAL_DEG])], ap)
    else:
        # Earth-fixed: rotate by the Earth rotation angle at the stage time
        theta = P[ERA0] + P[OMEGA_E] * (t - P[T0])
        c = math.cos(theta); s = math.sin(theta)
        rf = np.empty(3)
        rf[0] = c * rp[0] + s * rp[1]; rf[1] = -s * rp[0] + c * rp[1]; rf[2] = rp[2]
        n = int(P[SH_DEG])
        o = sh_offset(P)
        nc = (n + 1) * (n + 1)
        af = np.empty(3)
        gravity.accel_sh_kernel(rf[0], rf[1], rf[2], mu, P[R_EQ], P[o:o + nc].reshape((n + 1, n + 1)),
                                P[o + nc:o + 2 * nc].reshape((n + 1, n + 1)), n, af)
        ap[0] = c * af[0] - s * af[1]; ap[1] = s * af[0] + c * af[1]; ap[2] = af[2]
    for i in range(3):
        out[i] = P[NPB + i] * ap[0] + P[NPB + 3 + i] * ap[1] + P[NPB + 6 + i] * ap[2]


@numba.njit(cache=True)
def wrench_com(P, t, r, v, R, w_body, F_eci, tau_body, f_ng_body):
    """Total force (GCRF, N) and torque about the CoM (body, N m) at one state.

    r, v: CoM position and velocity (GCRF); R: body->GCRF rotation; w_body: body rate.
    f_ng_body receives the non-gravitational specific force (body, m/s^2), what an
    accelerometer at the CoM measures.
    """
    m = P[MASS]
    g = np.empty(3)
    gravity_eci(P, t, r, g)
    Fb = np.zeros(3)
    Tb = np.zeros(3)
    for i in range(3):
        Fb[i] = P[F_THR + i]
        Tb[i] = P[TAU_THR + i]
    n_pl = int(P[N_PLATES])
    base = PARAM_HEADER
    com = P[COM:COM + 3]
    if n_pl > 0 and (P[AERO_ON] > 0 or (P[SRP_ON] > 0 and P[SUN_FRAC] > 0)):
        area = np.empty(n_pl); nrm = np.empty((n_pl, 3)); cp = np.empty((n_pl, 3))
        two = np.empty(n_pl, dtype=np.bool_); acc = np.empty(n_pl); tw = np.empty(n_pl)
        ab = np.empty(n_pl); sp = np.empty(n_pl); di = np.empty(n_pl); spa = np.empty(n_pl)
        for k in range(n_pl):
            o = base + PLATE_STRIDE * k
            area[k] = P[o]
            for i in range(3):
                nrm[k, i] = P[o + 1 + i]
                cp[k, i] = P[o + 4 + i] - com[i]
            two[k] = P[o + 7] > 0.5; acc[k] = P[o + 8]; tw[k] = P[o + 9]
            ab[k] = P[o + 10]; sp[k] = P[o + 11]; di[k] = P[o + 12]; spa[k] = P[o + 13]
        fk = np.zeros(3); tk = np.zeros(3)
        if P[AERO_ON] > 0:
            # relative wind of the co-rotating atmosphere, in the body frame
            we = P[OMEGA_E]
            pole0 = P[NPB + 6]; pole1 = P[NPB + 7]; pole2 = P[NPB + 8]
            vr = np.empty(3)
            vr[0] = v[0] - we * (pole1 * r[2] - pole2 * r[1])
            vr[1] = v[1] - we * (pole2 * r[0] - pole0 * r[2])
            vr[2] = v[2] - we * (pole0 * r[1] - pole1 * r[0])
            vb = np.empty(3)
            for i in range(3):
                vb[i] = R[0, i] * vr[0] + R[1, i] * vr[1] + R[2, i] * vr[2]
            vn = math.sqrt(vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2])
            rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
            h = rn - P[R_ALT]
            rho = P[RHO0] * math.exp(-(h - P[H0]) / P[HSCALE])
            lift = P[LIFT_ON] > 0
            # plate by plate: each has its own gas-surface model, and without lift only the
            # component along the wind is kept (a drag-only model), torque included
            for k in range(n_pl):
                model = plate_models.AERO_SPECULAR if spa[k] > 0.5 else plate_models.AERO_SENTMAN
                plate_models.aero_force_torque_kernel(area[k:k + 1], nrm[k:k + 1], cp[k:k + 1], two[k:k + 1],
                                                      acc[k:k + 1], tw[k:k + 1], vb, rho, P[T_ATM], P[M_MEAN],
                                                      model, fk, tk)
                if not lift and vn > 0:
                    d = (fk[0] * vb[0] + fk[1] * vb[1] + fk[2] * vb[2]) / (vn * vn)
                    for i in range(3):
                        fk[i] = d * vb[i]
                    tk[0] = cp[k, 1] * fk[2] - cp[k, 2] * fk[1]
                    tk[1] = cp[k, 2] * fk[0] - cp[k, 0] * fk[2]
                    tk[2] = cp[k, 0] * fk[1] - cp[k, 1] * fk[0]
                for i in range(3):
                    Fb[i] += fk[i]; Tb[i] += tk[i]
        if P[SRP_ON] > 0 and P[SUN_FRAC] > 0:
            sb = np.empty(3)
            for i in range(3):
                sb[i] = R[0, i] * P[SUN] + R[1, i] * P[SUN + 1] + R[2, i] * P[SUN + 2]
            plate_models.srp_force_torque_kernel(area, nrm, cp, two, ab, sp, di, sb, P[FLUX], P[SUN_FRAC], fk, tk)
            for i in range(3):
                Fb[i] += fk[i]; Tb[i] += tk[i]
    rn2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    if P[GG_ON] > 0:
        # 3 mu / r^3 (u x I u), u the nadir-to-zenith unit vector in body (Wertz 1978, eq. 17-43)
        rn = math.sqrt(rn2)
        u = np.empty(3)
        for i in range(3):
            u[i] = (R[0, i] * r[0] + R[1, i] * r[1] + R[2, i] * r[2]) / rn
        Iu = np.empty(3)
        for i in range(3):
            Iu[i] = P[INERTIA + 3 * i] * u[0] + P[INERTIA + 3 * i + 1] * u[1] + P[INERTIA + 3 * i + 2] * u[2]
        k = 3.0 * P[MU] / (rn2 * rn)
        Tb[0] += k * (u[1] * Iu[2] - u[2] * Iu[1])
        Tb[1] += k * (u[2] * Iu[0] - u[0] * Iu[2])
        Tb[2] += k * (u[0] * Iu[1] - u[1] * Iu[0])
    if P[MAG_ON] > 0:
        bb = np.empty(3)
        for i in range(3):
            bb[i] = R[0, i] * P[B_ECI] + R[1, i] * P[B_ECI + 1] + R[2, i] * P[B_ECI + 2]
        mx = P[DIPOLE]; my = P[DIPOLE + 1]; mz = P[DIPOLE + 2]
        Tb[0] += my * bb[2] - mz * bb[1]
        Tb[1] += mz * bb[0] - mx * bb[2]
        Tb[2] += mx * bb[1] - my * bb[0]
    for i in range(3):
        F_eci[i] = m * g[i] + R[i, 0] * Fb[0] + R[i, 1] * Fb[1] + R[i, 2] * Fb[2]
        tau_body[i] = Tb[i]
        f_ng_body[i] = Fb[i] / m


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
    R = np.empty((3, 3))
    _quat_to_mat(qpos[3:7], R)
    com = P[COM:COM + 3]
    w = qvel[3:6]
    tau = t - P[T0]
    rc = np.empty(3); vc = np.empty(3)
    wxc = np.empty(3)
    wxc[0] = w[1] * com[2] - w[2] * com[1]
    wxc[1] = w[2] * com[0] - w[0] * com[2]
    wxc[2] = w[0] * com[1] - w[1] * com[0]
    for i in range(3):
        rref = P[REF_R + i] + tau * (P[REF_V + i] + 0.5 * tau * P[REF_A + i])
        vref = P[REF_V + i] + tau * P[REF_A + i]
        rc[i] = rref + (qpos[i] + (R[i, 0] * com[0] + R[i, 1] * com[1] + R[i, 2] * com[2]))
        vc[i] = vref + (qvel[i] + (R[i, 0] * wxc[0] + R[i, 1] * wxc[1] + R[i, 2] * wxc[2]))
    F = np.empty(3); T = np.empty(3); fng = np.empty(3)
    wrench_com(P, t, rc, vc, R, w, F, T, fng)
    m = P[MASS]
    for i in range(3):
        F[i] -= m * P[REF_A + i]
    # torque about the body origin = torque about the CoM + com x F (body frame)
    Fb = np.empty(3)
    for i in range(3):
        Fb[i] = R[0, i] * F[0] + R[1, i] * F[1] + R[2, i] * F[2]
    qfrc[0] += F[0]; qfrc[1] += F[1]; qfrc[2] += F[2]
    qfrc[3] += T[0] + com[1] * Fb[2] - com[2] * Fb[1]
    qfrc[4] += T[1] + com[2] * Fb[0] - com[0] * Fb[2]
    qfrc[5] += T[2] + com[0] * Fb[1] - com[1] * Fb[0]
    nw = int(P[N_WHEELS])
    for k in range(nw):
        wk = qvel[6 + k]
        tc = P[WHEEL_FRICTION + 2 * k]
        cv = P[WHEEL_FRICTION + 2 * k + 1]
        # Coulomb friction smoothed over 0.01 rad/s so that the ODE stays Lipschitz
        qfrc[6 + k] += -cv * wk - tc * math.tanh(wk / 0.01)


@numba.njit(cache=True)
def orbit_rk4_step(P, t, h, x, R_ib):
    """One RK4 step of the point-mass translational state x = [r, v] (GCRF), in place.

    The attitude R_ib is held over the step (it is given, not integrated, in the
    `orbit` fidelity). Returns the non-gravitational specific force in body at the
    step start.
    """
    w0 = np.zeros(3)
    F = np.empty(3); T = np.empty(3); fng = np.empty(3); fng0 = np.empty(3)
    k = np.empty((4, 6))
    xs = np.empty(6)
    m = P[MASS]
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
        wrench_com(P, ts, xs[0:3], xs[3:6], R_ib, w0, F, T, fng)
        if s == 0:
            fng0[:] = fng
        for i in range(3):
            k[s, i] = xs[3 + i]
            k[s, 3 + i] = F[i] / m
    for i in range(6):
        x[i] += h / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    return fng0
