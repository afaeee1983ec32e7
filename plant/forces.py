"""The force model of the plant and its per-tick kernels: every force and torque on the
spacecraft at one state, and the compiled tick around it.

Both fidelities call the same compiled kernel, `wrench_com`, which sums at the
centre of mass: gravity (point mass, zonal J2..J6 or spherical harmonics in the
Earth-fixed frame), free-molecular drag and lift of every plate in the co-rotating
atmosphere, solar radiation pressure on the sunlit plates, gravity-gradient and
magnetic (m × B) torques, and the thrusters' force and torque. The `6dof` plant calls
it from MuJoCo's passive-force callback at every RK4 stage (`plant.passive`); the
`orbit` plant calls it from its own RK4 with the attitude given (`orbit_rk4_step`,
`orbit_run` for many ticks in one call).

Everything lives in one flat float64 parameter block `P` (one array, so it can live
in `mjData.userdata` and reach the callback): configuration, plates, mass
properties, the tick-held environment (the GCRF->pole matrix and Earth rotation
angle at the tick, the density at the tick's altitude with the local scale height,
so that the stage density is rho0·exp(-(h-h0)/H), exact for an exponential
atmosphere and second order otherwise, Sun direction, radiation pressure, shadow
fraction, geomagnetic field, commanded dipole and thrust), the caches of the
environment refresh (`env_update`: TAI - UTC of the day, the two precession-nutation
grid matrices, the WMM year, the density model's data: NRLMSIS's routine and
activity or a 1-D table) and a scratch region. The kernels do no heap allocation
per stage or per tick: the plate table is read in place and work vectors live in
the scratch region, one slot range per caller level. The stage-dependent parts
(position, velocity, attitude, the Earth's rotation within the step) are evaluated
at every call, with two reuses: the truth (`truth_fill`) evaluates the surface
wrench (thrust, plates, SRP) at the state the next tick's first RK4 stage starts
from, and that stage takes it over when its state and every block value the wrench
reads are bit-for-bit those the truth used (`_surface_cache_hit`), else recomputes
(exact); and the later RK4 stages take each plate's erf and exp by Taylor expansion
about the first stage's values (`_surface_wrench`, plates.erf_exp_taylor; error
< 5e-9 of the flux terms, measured in tests/unit/test_plant_stage_expansion.py).
Per-call constants are hoisted: the thermal speed sqrt(2kT/m) changes only with the
atmosphere refresh (`_thermal_speed`), the speed ratio's terms once per call, one
erf and one exp per two-sided plate. The density refresh runs inside `env_update`
for NRLMSIS 2.x and the 1-D models (`_refresh_density`), so a tick leaves compiled
code only for the rare UTC-day, precession-nutation and year refreshes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from plant import actuators
from plant.constants import JD_J2000, R_EARTH_SHADOW_M, R_EQ_WGS84_M, R_SUN_M
from plant.environment import atmosphere, frames, geomagnetic, gravity, sun, third_body
from plant.environment import plates as plate_models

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
# -- the tick's environment refresh (plant.forces.env_update): configuration and caches
ALT_MODE = 96         # 0 geodetic altitude, 1 spherical |r| - R_eq(WGS-84)
ECLIPSE = 97          # 0 none, 1 conical, 2 cylindrical
POLE_ECI = 98         # 1: zonal terms about GCRF z (seed theses), 0: about the CIP
FIDELITY = 99         # 0 6dof, 1 orbit
T_US = 100            # sim time now, integer microseconds held in a float64 (exact to 2^53)
TICK_US = 101
SUBSTEPS = 102
TAI1 = 103            # scenario epoch, two-part JD(TAI)
TAI2 = 104
DAY_T0_US = 105       # [DAY_T0_US, DAY_T1_US): sim times of the cached UTC day
DAY_T1_US = 106
DAT_S = 107           # TAI - UTC (s) on that day
TT_UTC_D = 108        # TT - UTC (days) on that day, as GcrfItrfCache holds it
FRAMES_CADENCE = 109  # precession-nutation grid spacing (s)
NODE = 110            # grid index of C_LO (NaN: none yet)
C_LO = 111            # 111..119 C (GCRF -> CIRS) at the lower grid node
C_HI = 120            # 120..128 at the upper node
JD_U1 = 129           # two-part JD(UTC) now
JD_U2 = 130
JD_UTC = 131          # its single-float sum
R_FI = 132            # 132..140 GCRF -> ITRF now
RDOT_FI = 141         # 141..149 its time derivative
R_ECI = 150           # 150..152 CoM position now (GCRF, m)
V_ECI = 153           # 153..155 CoM velocity now
R_ECEF = 156          # 156..158
V_ECEF = 159          # 159..161 relative to the rotating Earth
LLH = 162             # 162..164 WGS-84 lat, lon (rad), h (m)
ALT = 165             # altitude fed to the 1-D models / MSIS (m)
B_ECI_NT = 166        # 166..168 truth field at its last refresh, GCRF (nT)
NEXT_DENSITY_US = 169
NEXT_FIELD_US = 170
FIELD_CADENCE_US = 171
YEAR = 172            # calendar year cached for the WMM decimal year
YEAR_J0 = 173         # JD(UTC) of its 1 January 0h
YEAR_DAYS = 174       # days in that year
WMM_EPOCH = 175       # decimal year of the coefficients' epoch
WMM_RREF = 176        # reference radius (m)
R_ORIGIN = 177        # 177..179 6dof: GCRF position of MuJoCo's floating origin (body origin at T0)
V_ORIGIN = 180        # 180..182 its velocity
X_ORBIT = 183         # 183..188 orbit fidelity: CoM state [r, v] (GCRF)
R_IB = 189            # 189..197 orbit fidelity: body -> GCRF attitude held over the tick
PERR = 198            # 198..206 pointing error (body -> commanded body), row-major
PERR_ON = 207
WHEEL_TORQUE = 208    # 208..213 motor torque delivered over the tick (N m)
WHEEL_TMAX = 214      # 214..219 per wheel: maximum torque (N m)
WHEEL_RES = 220       # 220..225 torque resolution (N m), 0 none
WHEEL_WMAX = 226      # 226..231 speed limit (rad/s)
DIPOLE_MAX = 232      # 232..234 magnetorquer clamp (A m^2), 0 = none fitted
WHEEL_GAIN = 235      # speed-mode proportional gain (N m s)
DAY_JD1 = 236         # JD(UTC) of the cached day's midnight
DAY_LEN_S = 237       # its length in SI seconds (86401 on a leap-second day)
NODE_WANT = 238       # grid node env_update asked for (with NEED_NODE)
WMM_FROM = 239        # validity of the field model, decimal years [from, to)
WMM_TO = 240
THERMAL = 241         # sqrt(2 k T / m) of the held atmosphere (0: hyperthermal), derived from
THERMAL_T = 242       # the T_ATM and
THERMAL_M = 243       # M_MEAN it was computed for (plant.forces._thermal_speed)
# -- the density refresh inside env_update (NRLMSIS 2.x through its compiled library)
ATM_COMPILED = 244    # the density refresh env_update does itself: 0 none (it returns NEED_DENSITY),
                      # 1 NRLMSIS 2.x, 2 piecewise exponential, 3 log-linear table (both at atm_offset)
MSIS_FN = 245         # address of the model's routine (atmosphere.msis_pair_kernel), exact in a float64
MSIS_F107 = 246       # F10.7, F10.7a and Ap of the scenario
MSIS_F107A = 247
MSIS_AP = 248
DENSITY_CADENCE_US = 249
ATM_N = 250           # rows of the 1-D model at atm_offset: h0, rho0, H (exponential) or h, ln rho (table)
ATM_TEMP = 251        # its temperature (K) and mean molecular mass (kg); NaN: not modelled
ATM_MASS = 252
PLATE_REF = 253       # offset of the plates' first-stage values x0, erf(x0), exp(-x0^2) (3 a plate; 0 none)
PLATE_TAYLOR = 254    # 1: later RK4 stages take erf/exp by Taylor from them (plates.erf_exp_taylor)
SCRATCH = 256         # 256..415 work space of the kernels (no heap allocation per stage)
# the truth's surface wrench, kept for the next tick's first RK4 stage (wrench_6dof_stage)
SC_VALID = 416        # 1: the values below were written by truth_fill and not used yet
SC_VAL = 417          # 417..422 surface force and torque about the CoM (body)
SC_STATE = 423        # 423..437 the CoM state and attitude they were computed at: r(3) v(3) R(9)
SC_ENV = 438          # 438..460 the block values they depend on (_SURFACE_INPUTS, in order)
# -- Sun and Moon gravity (plant.environment.third_body): their states on a sim-time grid
THIRD_ON = 480        # 1: add the Sun's and Moon's point-mass pull to gravity_eci
BODY_CADENCE = 481    # grid spacing (s)
BODY_NODE = 482       # grid index of BODY_LO (NaN: none yet)
BODY_NODE_WANT = 483  # grid node env_update asked for (with NEED_BODIES)
BODY_LO = 484         # 484..495 Sun r, v and Moon r, v (GCRF) at the lower node
BODY_HI = 496         # 496..507 at the upper node
PARAM_HEADER = 512
PLATE_STRIDE = 17    # area, n(3), cp(3) from the body origin, two_sided, accommodation, Tw,
                     # absorbed, specular, diffuse, specular_aero, cp(3) from the CoM

# scratch slots: each caller level has its own, so nested kernels never overwrite
_S_G = SCRATCH             # gravity_eci output inside wrench_com (3)
_S_AF = SCRATCH + 3        # zonal / SH acceleration (3)
_S_STAGE = SCRATCH + 16    # wrench_6dof_stage: R(9) rc(3) vc(3) F(3) T(3) fng(3)
_S_ORBIT = SCRATCH + 48    # orbit_rk4_step: k(24) xs(6) F(3) T(3) fng(3) w0(3)
_S_ENV = SCRATCH + 96      # env_update / truth: g(3) sun(3) b_ecef(3) R(9) r(3) v(3) F(3) T(3) fng(3) w(3) (to +36)

assert _S_ENV + 36 <= SC_VALID, "scratch region overlaps the surface-wrench cache"

# every block value _surface_wrench reads that can change during a run (the rest is
# configuration and the plate table, whose CoM-relative centres follow COM)
_SURFACE_INPUTS = np.array([SUN_FRAC, NPB + 6, NPB + 7, NPB + 8, R_ALT, RHO0, H0, HSCALE, T_ATM, M_MEAN,
                            SUN, SUN + 1, SUN + 2, FLUX, F_THR, F_THR + 1, F_THR + 2,
                            TAU_THR, TAU_THR + 1, TAU_THR + 2, COM, COM + 1, COM + 2], dtype=np.int64)
assert SC_ENV + len(_SURFACE_INPUTS) <= THIRD_ON
assert BODY_HI + third_body.NODE_VALUES <= PARAM_HEADER

# flags returned by env_update: what the plant must refresh in Python before going on
NEED_DAY = 1          # a new UTC day (TAI - UTC, or a leap-second day: slow path)
NEED_NODE = 2         # the precession-nutation grid moved on
NEED_YEAR = 4         # a new calendar year for the WMM decimal year
NEED_DENSITY = 8      # density refresh due (done after the call: the tick is complete)
NEED_BODIES = 16      # the Sun and Moon grid moved on


def block_size(n_plates: int, sh_degree: int, n_atmosphere: int = 0) -> int:
    """Length of P: header, plate table, SH coefficients, 1-D atmosphere table, and the
    plates' first-stage values (the last 3 n_plates, PLATE_REF)."""
    return PARAM_HEADER + PLATE_STRIDE * n_plates + 2 * (sh_degree + 1) ** 2 + n_atmosphere + 3 * n_plates


@numba.njit(cache=True)
def sh_offset(P) -> int:
    return PARAM_HEADER + PLATE_STRIDE * int(P[N_PLATES])


@numba.njit(cache=True)
def atm_offset(P) -> int:
    return sh_offset(P) + 2 * (int(P[SH_DEG]) + 1) ** 2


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
    else:
        # pole frame (CIRS) coordinates
        rp0 = P[NPB] * r[0] + P[NPB + 1] * r[1] + P[NPB + 2] * r[2]
        rp1 = P[NPB + 3] * r[0] + P[NPB + 4] * r[1] + P[NPB + 5] * r[2]
        rp2 = P[NPB + 6] * r[0] + P[NPB + 7] * r[1] + P[NPB + 8] * r[2]
        a = P[_S_AF:_S_AF + 3]
        if model == 1:
            gravity.accel_zonal_kernel(rp0, rp1, rp2, mu, P[R_EQ], P[J0:J0 + 1 + int(P[ZONAL_DEG])], a)
            ap0 = a[0]; ap1 = a[1]; ap2 = a[2]
        else:
            # Earth-fixed: rotate by the Earth rotation angle at the stage time
            theta = P[ERA0] + P[OMEGA_E] * (t - P[T0])
            c = math.cos(theta); s = math.sin(theta)
            n = int(P[SH_DEG])
            o = sh_offset(P)
            nc = (n + 1) * (n + 1)
            gravity.accel_sh_kernel(c * rp0 + s * rp1, -s * rp0 + c * rp1, rp2, mu, P[R_EQ],
                                    P[o:o + nc].reshape((n + 1, n + 1)),
                                    P[o + nc:o + 2 * nc].reshape((n + 1, n + 1)), n, a)
            ap0 = c * a[0] - s * a[1]; ap1 = s * a[0] + c * a[1]; ap2 = a[2]
        for i in range(3):
            out[i] = P[NPB + i] * ap0 + P[NPB + 3 + i] * ap1 + P[NPB + 6 + i] * ap2
    if P[THIRD_ON] > 0:
        # the Sun and Moon at the stage time, between the two grid nodes env_update keeps
        h = P[BODY_CADENCE]
        s = (t - P[BODY_NODE] * h) / h
        a0, a1, a2 = third_body.accel_sun_moon_kernel(P[BODY_LO:BODY_LO + third_body.NODE_VALUES],
                                                      P[BODY_HI:BODY_HI + third_body.NODE_VALUES],
                                                      h, s, r[0], r[1], r[2])
        out[0] += a0; out[1] += a1; out[2] += a2


@numba.njit(cache=True)
def specific_energy(P, r, v):
    """E = v^2/2 - U (m^2/s^2) of the CoM state r, v (GCRF) in the Earth gravity model
    gravity_eci integrates, with the frames held for the instant now (the pole matrix
    and Earth rotation angle of the last env_update). The Sun and Moon are left out:
    their potential depends on time, so no energy of theirs is conserved."""
    n = int(P[SH_DEG])
    o = sh_offset(P)
    nc = (n + 1) * (n + 1)
    u = gravity.potential_model_kernel(int(P[GRAV_MODEL]), r, P[NPB:NPB + 9], P[ERA0], P[MU], P[R_EQ],
                                       P[J0:J0 + 1 + int(P[ZONAL_DEG])], P[o:o + nc].reshape((n + 1, n + 1)),
                                       P[o + nc:o + 2 * nc].reshape((n + 1, n + 1)), n)
    return 0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) - u


@numba.njit(cache=True, inline="always")
def _thermal_speed(P):
    """sqrt(2 k T / m) of the atmosphere held in P (0: hyperthermal), derived once per
    change of T_ATM or M_MEAN (they change only at a density refresh), not per stage."""
    if P[THERMAL_T] != P[T_ATM] or P[THERMAL_M] != P[M_MEAN]:
        P[THERMAL] = plate_models.thermal_speed(P[T_ATM], P[M_MEAN])
        P[THERMAL_T] = P[T_ATM]
        P[THERMAL_M] = P[M_MEAN]
    return P[THERMAL]


# how _surface_wrench evaluates a plate's erf and exp
STAGE_EXACT = 0       # exactly, nothing kept (truth, batch evaluator, wrench queries)
STAGE_FIRST = 1       # exactly, kept as the step's expansion point (first RK4 stage, 6dof truth)
STAGE_LATER = 2       # by Taylor from the kept values when close enough (later RK4 stages)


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
    Fb0 = P[F_THR]; Fb1 = P[F_THR + 1]; Fb2 = P[F_THR + 2]
    Tb0 = P[TAU_THR]; Tb1 = P[TAU_THR + 1]; Tb2 = P[TAU_THR + 2]
    n_pl = int(P[N_PLATES])
    if n_pl > 0 and P[AERO_ON] > 0:
        # relative wind of the co-rotating atmosphere, in the body frame
        we = P[OMEGA_E]
        pole0 = P[NPB + 6]; pole1 = P[NPB + 7]; pole2 = P[NPB + 8]
        vr0 = v[0] - we * (pole1 * r[2] - pole2 * r[1])
        vr1 = v[1] - we * (pole2 * r[0] - pole0 * r[2])
        vr2 = v[2] - we * (pole0 * r[1] - pole1 * r[0])
        vb0 = R[0, 0] * vr0 + R[1, 0] * vr1 + R[2, 0] * vr2
        vb1 = R[0, 1] * vr0 + R[1, 1] * vr1 + R[2, 1] * vr2
        vb2 = R[0, 2] * vr0 + R[1, 2] * vr1 + R[2, 2] * vr2
        v2 = vb0 * vb0 + vb1 * vb1 + vb2 * vb2
        rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        h = rn - P[R_ALT]
        rho = P[RHO0] * math.exp(-(h - P[H0]) / P[HSCALE])
        lift = P[LIFT_ON] > 0
        if v2 > 0.0 and rho != 0.0:
            vn = math.sqrt(v2)
            ux = vb0 / vn; uy = vb1 / vn; uz = vb2 / vn
            s, hyper, e_den, inv_2s2 = plate_models.aero_stage_constants(vn, _thermal_speed(P))
            m_mol = P[M_MEAN]
            rho_v2 = rho * v2
            mv2 = m_mol * v2
            ref = int(P[PLATE_REF])
            keep = stage == STAGE_FIRST and ref > 0
            expand = stage == STAGE_LATER and ref > 0 and P[PLATE_TAYLOR] > 0
            # plate by plate: each has its own gas-surface model, and without lift only
            # the component along the wind is kept (a drag-only model), torque included
            for k in range(n_pl):
                o = PARAM_HEADER + PLATE_STRIDE * k
                nx = P[o + 1]; ny = P[o + 2]; nz = P[o + 3]
                two = P[o + 7] > 0.5
                gamma = ux * nx + uy * ny + uz * nz
                x = s * gamma
                if x <= plate_models.SKIP_X and not two:
                    if keep:
                        P[ref + 3 * k] = math.nan
                    continue
                erf_x = 0.0
                e_raw = 0.0
                if hyper:
                    if keep:
                        P[ref + 3 * k] = math.nan        # nothing to expand about
                else:
                    if expand and abs(x - P[ref + 3 * k]) <= plate_models.TAYLOR_D_MAX:
                        erf_x, e_raw = plate_models.erf_exp_taylor(x, P[ref + 3 * k], P[ref + 3 * k + 1],
                                                                   P[ref + 3 * k + 2])
                    else:
                        erf_x = math.erf(x)
                        e_raw = math.exp(-x ** 2)
                    if keep:
                        P[ref + 3 * k] = x; P[ref + 3 * k + 1] = erf_x; P[ref + 3 * k + 2] = e_raw
                specular = P[o + 13] > 0.5
                vwr = 0.0
                if not specular and m_mol > 0.0:
                    vwr = plate_models.wall_ratio_numerator(P[o + 9]) / mv2
                f0, f1, f2 = plate_models.plate_aero_force_given(
                    P[o], nx, ny, nz, two, P[o + 8], vwr, specular, ux, uy, uz, rho_v2, gamma, hyper,
                    erf_x, e_raw, e_den, inv_2s2)
                if not lift:
                    d = (f0 * vb0 + f1 * vb1 + f2 * vb2) / v2
                    f0 = d * vb0; f1 = d * vb1; f2 = d * vb2
                Fb0 += f0; Fb1 += f1; Fb2 += f2
                Tb0 += P[o + 15] * f2 - P[o + 16] * f1
                Tb1 += P[o + 16] * f0 - P[o + 14] * f2
                Tb2 += P[o + 14] * f1 - P[o + 15] * f0
    if n_pl > 0 and P[SRP_ON] > 0 and P[SUN_FRAC] > 0:
        sb0 = R[0, 0] * P[SUN] + R[1, 0] * P[SUN + 1] + R[2, 0] * P[SUN + 2]
        sb1 = R[0, 1] * P[SUN] + R[1, 1] * P[SUN + 1] + R[2, 1] * P[SUN + 2]
        sb2 = R[0, 2] * P[SUN] + R[1, 2] * P[SUN + 1] + R[2, 2] * P[SUN + 2]
        p_srp = P[FLUX] / plate_models.C_LIGHT_MPS * P[SUN_FRAC]
        for k in range(n_pl):
            o = PARAM_HEADER + PLATE_STRIDE * k
            f0, f1, f2 = plate_models._plate_srp_force(P[o], P[o + 1], P[o + 2], P[o + 3], P[o + 7] > 0.5,
                                                       P[o + 11], P[o + 12], sb0, sb1, sb2, p_srp)
            Fb0 += f0; Fb1 += f1; Fb2 += f2
            Tb0 += P[o + 15] * f2 - P[o + 16] * f1
            Tb1 += P[o + 16] * f0 - P[o + 14] * f2
            Tb2 += P[o + 14] * f1 - P[o + 15] * f0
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
    m = P[MASS]
    g = P[_S_G:_S_G + 3]
    gravity_eci(P, t, r, g)
    rn2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    if P[GG_ON] > 0:
        # 3 mu / r^3 (u x I u), u the nadir-to-zenith unit vector in body (Wertz 1978, eq. 17-43)
        rn = math.sqrt(rn2)
        u0 = (R[0, 0] * r[0] + R[1, 0] * r[1] + R[2, 0] * r[2]) / rn
        u1 = (R[0, 1] * r[0] + R[1, 1] * r[1] + R[2, 1] * r[2]) / rn
        u2 = (R[0, 2] * r[0] + R[1, 2] * r[1] + R[2, 2] * r[2]) / rn
        I = INERTIA
        Iu0 = P[I] * u0 + P[I + 1] * u1 + P[I + 2] * u2
        Iu1 = P[I + 3] * u0 + P[I + 4] * u1 + P[I + 5] * u2
        Iu2 = P[I + 6] * u0 + P[I + 7] * u1 + P[I + 8] * u2
        k = 3.0 * P[MU] / (rn2 * rn)
        Tb0 += k * (u1 * Iu2 - u2 * Iu1)
        Tb1 += k * (u2 * Iu0 - u0 * Iu2)
        Tb2 += k * (u0 * Iu1 - u1 * Iu0)
    if P[MAG_ON] > 0:
        bb0 = R[0, 0] * P[B_ECI] + R[1, 0] * P[B_ECI + 1] + R[2, 0] * P[B_ECI + 2]
        bb1 = R[0, 1] * P[B_ECI] + R[1, 1] * P[B_ECI + 1] + R[2, 1] * P[B_ECI + 2]
        bb2 = R[0, 2] * P[B_ECI] + R[1, 2] * P[B_ECI + 1] + R[2, 2] * P[B_ECI + 2]
        mx = P[DIPOLE]; my = P[DIPOLE + 1]; mz = P[DIPOLE + 2]
        Tb0 += my * bb2 - mz * bb1
        Tb1 += mz * bb0 - mx * bb2
        Tb2 += mx * bb1 - my * bb0
    for i in range(3):
        F_eci[i] = m * g[i] + R[i, 0] * Fb0 + R[i, 1] * Fb1 + R[i, 2] * Fb2
    tau_body[0] = Tb0; tau_body[1] = Tb1; tau_body[2] = Tb2
    f_ng_body[0] = Fb0 / m; f_ng_body[1] = Fb1 / m; f_ng_body[2] = Fb2 / m


@numba.njit(cache=True, inline="always")
def _surface_cache_store(P, r, v, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2):
    P[SC_VAL] = Fb0; P[SC_VAL + 1] = Fb1; P[SC_VAL + 2] = Fb2
    P[SC_VAL + 3] = Tb0; P[SC_VAL + 4] = Tb1; P[SC_VAL + 5] = Tb2
    for i in range(3):
        P[SC_STATE + i] = r[i]
        P[SC_STATE + 3 + i] = v[i]
    for i in range(9):
        P[SC_STATE + 6 + i] = R[i // 3, i % 3]
    for j in range(_SURFACE_INPUTS.shape[0]):
        P[SC_ENV + j] = P[_SURFACE_INPUTS[j]]
    P[SC_VALID] = 1.0


@numba.njit(cache=True, inline="always")
def _surface_cache_hit(P, r, v, R) -> bool:
    """The stored surface wrench was computed from exactly these inputs."""
    if P[SC_VALID] == 0.0:
        return False
    for i in range(3):
        if P[SC_STATE + i] != r[i] or P[SC_STATE + 3 + i] != v[i]:
            return False
    for i in range(9):
        if P[SC_STATE + 6 + i] != R[i // 3, i % 3]:
            return False
    for j in range(_SURFACE_INPUTS.shape[0]):
        if P[SC_ENV + j] != P[_SURFACE_INPUTS[j]]:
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
    o = _S_STAGE
    R = P[o:o + 9].reshape((3, 3))
    rc = P[o + 9:o + 12]; vc = P[o + 12:o + 15]
    F = P[o + 15:o + 18]; T = P[o + 18:o + 21]; fng = P[o + 21:o + 24]
    _quat_to_mat(qpos[3:7], R)
    com = P[COM:COM + 3]
    w = qvel[3:6]
    tau = t - P[T0]
    wxc0 = w[1] * com[2] - w[2] * com[1]
    wxc1 = w[2] * com[0] - w[0] * com[2]
    wxc2 = w[0] * com[1] - w[1] * com[0]
    for i in range(3):
        rref = P[REF_R + i] + tau * (P[REF_V + i] + 0.5 * tau * P[REF_A + i])
        vref = P[REF_V + i] + tau * P[REF_A + i]
        rc[i] = rref + (qpos[i] + (R[i, 0] * com[0] + R[i, 1] * com[1] + R[i, 2] * com[2]))
        vc[i] = vref + (qvel[i] + (R[i, 0] * wxc0 + R[i, 1] * wxc1 + R[i, 2] * wxc2))
    # The first stage of a tick is the state the truth was just taken at (same r, v, R,
    # bit for bit): its surface wrench, the costly part, is reused when nothing it
    # depends on has changed since (_surface_cache_hit compares every input).
    if tau == 0.0 and _surface_cache_hit(P, rc, vc, R):
        Fb0 = P[SC_VAL]; Fb1 = P[SC_VAL + 1]; Fb2 = P[SC_VAL + 2]
        Tb0 = P[SC_VAL + 3]; Tb1 = P[SC_VAL + 4]; Tb2 = P[SC_VAL + 5]
    else:
        Fb0, Fb1, Fb2, Tb0, Tb1, Tb2 = _surface_wrench(P, rc, vc, R, STAGE_FIRST if tau == 0.0 else STAGE_LATER)
    P[SC_VALID] = 0.0
    _wrench_with_surface(P, t, rc, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2, F, T, fng)
    m = P[MASS]
    for i in range(3):
        F[i] -= m * P[REF_A + i]
    # torque about the body origin = torque about the CoM + com x F (body frame)
    Fb0 = R[0, 0] * F[0] + R[1, 0] * F[1] + R[2, 0] * F[2]
    Fb1 = R[0, 1] * F[0] + R[1, 1] * F[1] + R[2, 1] * F[2]
    Fb2 = R[0, 2] * F[0] + R[1, 2] * F[1] + R[2, 2] * F[2]
    qfrc[0] += F[0]; qfrc[1] += F[1]; qfrc[2] += F[2]
    qfrc[3] += T[0] + com[1] * Fb2 - com[2] * Fb1
    qfrc[4] += T[1] + com[2] * Fb0 - com[0] * Fb2
    qfrc[5] += T[2] + com[0] * Fb1 - com[1] * Fb0
    nw = int(P[N_WHEELS])
    for k in range(nw):
        wk = qvel[6 + k]
        tc = P[WHEEL_FRICTION + 2 * k]
        cv = P[WHEEL_FRICTION + 2 * k + 1]
        # the motor torque of the tick (pre_6dof: clamped to the motor's range, so
        # MuJoCo's own actuation stage, disabled in the plant's model, would add the
        # same), then Coulomb friction smoothed over 0.01 rad/s so that the ODE stays
        # Lipschitz
        qfrc[6 + k] += P[WHEEL_TORQUE + k] - cv * wk - tc * math.tanh(wk / 0.01)


@numba.njit(cache=True)
def orbit_rk4_step(P, t, h, x, R_ib):
    """One RK4 step of the point-mass translational state x = [r, v] (GCRF), in place.

    The attitude R_ib is held over the step (it is given, not integrated, in the
    `orbit` fidelity). The non-gravitational specific force in body at the step start
    is left in P[_S_ORBIT + 33 : + 36].
    """
    o = _S_ORBIT
    k = P[o:o + 24].reshape((4, 6))
    xs = P[o + 24:o + 30]
    F = P[o + 30:o + 33]; T = P[o + 33:o + 36]; fng = P[o + 36:o + 39]; w0 = P[o + 39:o + 42]
    w0[0] = 0.0; w0[1] = 0.0; w0[2] = 0.0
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
        _wrench_com_stage(P, ts, xs[0:3], xs[3:6], R_ib, STAGE_FIRST if s == 0 else STAGE_LATER, F, T, fng)
        for i in range(3):
            k[s, i] = xs[3 + i]
            k[s, 3 + i] = F[i] / m
    for i in range(6):
        x[i] += h / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


# ---- the tick: actuators in, environment refresh out ------------------------------

@numba.njit(cache=True)
def _clamp_dipole(P, dipole_cmd):
    actuators.dipole_clamp_kernel(P[DIPOLE_MAX:DIPOLE_MAX + 3], dipole_cmd, P[DIPOLE:DIPOLE + 3])


@numba.njit(cache=True)
def com_state_6dof(P, qpos, qvel, r, v):
    """CoM position and velocity (GCRF) from the floating origin and MuJoCo's state."""
    R = P[_S_ENV + 9:_S_ENV + 18].reshape((3, 3))
    _quat_to_mat(qpos[3:7], R)
    com = P[COM:COM + 3]
    w = qvel[3:6]
    wxc0 = w[1] * com[2] - w[2] * com[1]
    wxc1 = w[2] * com[0] - w[0] * com[2]
    wxc2 = w[0] * com[1] - w[1] * com[0]
    for i in range(3):
        r[i] = P[R_ORIGIN + i] + (qpos[i] + (R[i, 0] * com[0] + R[i, 1] * com[1] + R[i, 2] * com[2]))
        v[i] = P[V_ORIGIN + i] + (qvel[i] + (R[i, 0] * wxc0 + R[i, 1] * wxc1 + R[i, 2] * wxc2))


@numba.njit(cache=True)
def pre_6dof(P, qpos, qvel, ctrl, wheel_mode, wheel_value, dipole_cmd):
    """Before mj_step: wheel torques into ctrl, dipole clamp, floating-origin anchor."""
    nw = int(P[N_WHEELS])
    actuators.wheel_torque_kernel(P[WHEEL_TMAX:WHEEL_TMAX + nw], P[WHEEL_RES:WHEEL_RES + nw],
                                  P[WHEEL_WMAX:WHEEL_WMAX + nw], P[WHEEL_GAIN], qvel[6:6 + nw],
                                  wheel_mode, wheel_value, P[WHEEL_TORQUE:WHEEL_TORQUE + nw])
    for k in range(nw):
        ctrl[k] = P[WHEEL_TORQUE + k]
    _clamp_dipole(P, dipole_cmd)
    t0 = P[T_US] * 1e-6
    r = P[_S_ENV + 18:_S_ENV + 21]; v = P[_S_ENV + 21:_S_ENV + 24]
    com_state_6dof(P, qpos, qvel, r, v)
    g = P[_S_ENV:_S_ENV + 3]
    gravity_eci(P, t0, r, g)
    for i in range(3):
        P[REF_R + i] = P[R_ORIGIN + i]
        P[REF_V + i] = P[V_ORIGIN + i]
        P[REF_A + i] = g[i]
    P[T0] = t0
    return t0


@numba.njit(cache=True)
def post_6dof(P, qpos, qvel):
    """After mj_step: move the floating origin on by the tick and zero MuJoCo's offset."""
    tau = P[TICK_US] * 1e-6
    for i in range(3):
        a = P[REF_A + i]
        P[R_ORIGIN + i] = (P[R_ORIGIN + i] + tau * (P[V_ORIGIN + i] + 0.5 * tau * a)) + qpos[i]
        P[V_ORIGIN + i] = (P[V_ORIGIN + i] + tau * a) + qvel[i]
        qpos[i] = 0.0
        qvel[i] = 0.0
    P[T_US] += P[TICK_US]


@numba.njit(cache=True)
def env_update(P, wmm, qpos, qvel, t_end_us):
    """Refresh the tick-held environment in P at sim time P[T_US]; returns NEED_* flags.

    In order: UTC (TAI - UTC of the cached day), GCRF -> ITRF (C interpolated on its
    grid, ERA exact), the CoM state, ITRF state and geodetic position, Sun and shadow,
    the geomagnetic field on its cadence, and whether the density is due. A missing
    cache (new day, grid node or year) returns its flag before anything is written
    that depends on it; the plant refreshes the cache and calls again (idempotent).
    ``t_end_us``: the last tick of a batch (step_many); before it, values only the
    truth needs (geodetic, field when the dynamics do not use it) are skipped.
    """
    t_us = P[T_US]
    full = t_us >= t_end_us
    if not (P[DAY_T0_US] <= t_us < P[DAY_T1_US]):
        return NEED_DAY
    # UTC within the cached day: SOFA's iauUtctai inverted, the day of DAY_LEN_S SI
    # seconds (86400, or 86401 with a leap second at its end) mapped onto one day of JD
    u1 = P[DAY_JD1]
    u2 = (t_us - P[DAY_T0_US]) / (P[DAY_LEN_S] * 1e6)
    # GcrfItrfCache: C on the TT grid, linear in between (frames module docstring)
    t_tt_days = (u1 - JD_J2000) + (u2 + P[TT_UTC_D])
    x = t_tt_days * 86400.0 / P[FRAMES_CADENCE]
    kn = math.floor(x)
    if kn != P[NODE]:
        P[NODE_WANT] = kn
        return NEED_NODE
    if P[THIRD_ON] > 0:
        # a tick crossing a node runs its last stages a fraction of a tick past the
        # upper node on the same cubic (its error there is the interpolation's)
        kb = math.floor(t_us * 1e-6 / P[BODY_CADENCE])
        if kb != P[BODY_NODE]:
            P[BODY_NODE_WANT] = kb
            return NEED_BODIES
    P[JD_U1] = u1; P[JD_U2] = u2
    jd = u1 + u2
    P[JD_UTC] = jd
    sgrid = x - kn
    era = frames.earth_rotation_angle(u1, u2)
    ce = math.cos(era); se = math.sin(era)
    w_e = frames.OMEGA_ERA_RADPS
    eci_pole = P[POLE_ECI] > 0
    for j in range(3):
        c0 = (1.0 - sgrid) * P[C_LO + j] + sgrid * P[C_HI + j]
        c1 = (1.0 - sgrid) * P[C_LO + 3 + j] + sgrid * P[C_HI + 3 + j]
        c2 = (1.0 - sgrid) * P[C_LO + 6 + j] + sgrid * P[C_HI + 6 + j]
        P[R_FI + j] = ce * c0 + se * c1
        P[R_FI + 3 + j] = -se * c0 + ce * c1
        P[R_FI + 6 + j] = c2
        P[RDOT_FI + j] = w_e * (-se * c0 + ce * c1)
        P[RDOT_FI + 3 + j] = w_e * (-ce * c0 - se * c1)
        P[RDOT_FI + 6 + j] = 0.0
        if eci_pole:
            P[NPB + j] = 1.0 if j == 0 else 0.0
            P[NPB + 3 + j] = 1.0 if j == 1 else 0.0
            P[NPB + 6 + j] = 1.0 if j == 2 else 0.0
        else:
            P[NPB + j] = c0; P[NPB + 3 + j] = c1; P[NPB + 6 + j] = c2
    if eci_pole:
        era = math.atan2(P[R_FI + 1], P[R_FI])
    P[ERA0] = era
    P[T0] = t_us * 1e-6
    # the CoM state now
    r = P[R_ECI:R_ECI + 3]; v = P[V_ECI:V_ECI + 3]
    if P[FIDELITY] == 0:
        com_state_6dof(P, qpos, qvel, r, v)
    else:
        for i in range(3):
            r[i] = P[X_ORBIT + i]; v[i] = P[X_ORBIT + 3 + i]
    rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    density_due = P[AERO_ON] > 0 and t_us >= P[NEXT_DENSITY_US]
    field_due = t_us >= P[NEXT_FIELD_US]
    field_eval = field_due and (full or P[MAG_ON] > 0 or t_us + P[FIELD_CADENCE_US] > t_end_us)
    if full or density_due or field_eval:
        for i in range(3):
            P[R_ECEF + i] = P[R_FI + 3 * i] * r[0] + P[R_FI + 3 * i + 1] * r[1] + P[R_FI + 3 * i + 2] * r[2]
            P[V_ECEF + i] = (P[R_FI + 3 * i] * v[0] + P[R_FI + 3 * i + 1] * v[1] + P[R_FI + 3 * i + 2] * v[2]
                             + P[RDOT_FI + 3 * i] * r[0] + P[RDOT_FI + 3 * i + 1] * r[1]
                             + P[RDOT_FI + 3 * i + 2] * r[2])
    if full or density_due:
        frames.ecef_to_geodetic_kernel(P[R_ECEF], P[R_ECEF + 1], P[R_ECEF + 2], P[LLH:LLH + 3])
        P[ALT] = P[LLH + 2] if P[ALT_MODE] == 0 else rn - R_EQ_WGS84_M
    # Sun, flux, shadow
    rs = P[_S_ENV + 3:_S_ENV + 6]
    sun.sun_position_almanac_gcrf_kernel(jd, rs)
    d0 = rs[0] - r[0]; d1 = rs[1] - r[1]; d2 = rs[2] - r[2]
    dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    P[SUN] = d0 / dn; P[SUN + 1] = d1 / dn; P[SUN + 2] = d2 / dn
    P[FLUX] = sun.solar_flux_kernel(r, rs)
    ecl = int(P[ECLIPSE])
    if ecl == 0:
        P[SUN_FRAC] = 1.0
    elif ecl == 1:
        P[SUN_FRAC] = sun.shadow_fraction_conical_kernel(r, rs, R_SUN_M, R_EARTH_SHADOW_M)
    else:
        P[SUN_FRAC] = sun.shadow_fraction_cylindrical_kernel(r, rs, R_EARTH_SHADOW_M)
    # geomagnetic field (truth), GCRF, on its cadence
    if field_due:
        if field_eval:
            # decimal year as NOAA defines it (plant.environment.time.decimal_year)
            jd1 = math.floor(jd - 0.5) + 0.5
            jd2 = jd - jd1
            if not (P[YEAR_J0] <= jd1 < P[YEAR_J0] + P[YEAR_DAYS]):
                return NEED_YEAR
            year = P[YEAR] + ((jd1 - P[YEAR_J0]) + jd2) / P[YEAR_DAYS]
            if not (P[WMM_FROM] <= year < P[WMM_TO]):
                return NEED_YEAR                # the plant raises the model's validity error
            dt_yr = year - P[WMM_EPOCH]
            g_t = wmm[4]; h_t = wmm[5]
            n1 = wmm.shape[1]
            for a in range(n1):
                for b in range(n1):
                    g_t[a, b] = wmm[0, a, b] + dt_yr * wmm[2, a, b]
                    h_t[a, b] = wmm[1, a, b] + dt_yr * wmm[3, a, b]
            be = P[_S_ENV + 6:_S_ENV + 9]
            geomagnetic.b_ecef_work_kernel(g_t, h_t, P[WMM_RREF], P[R_ECEF:R_ECEF + 3], be,
                                           wmm[6, :geomagnetic.WORK_ROWS], wmm[7:10])
            for i in range(3):
                bi = P[R_FI + i] * be[0] + P[R_FI + 3 + i] * be[1] + P[R_FI + 6 + i] * be[2]
                P[B_ECI_NT + i] = bi
                P[B_ECI + i] = bi * 1e-9
        P[NEXT_FIELD_US] = t_us + P[FIELD_CADENCE_US]
    if density_due and P[ATM_COMPILED] > 0:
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
    alt = P[ALT]
    kind = int(P[ATM_COMPILED])
    if kind == 1:
        rho0, rho1, temp, _, mmass, _ = atmosphere.msis_pair_kernel(
            np.int64(P[MSIS_FN]), P[JD_UTC], P[LLH] * _DEG_PER_RAD, P[LLH + 1] * _DEG_PER_RAD, alt, 1000.0,
            P[MSIS_F107], P[MSIS_F107A], P[MSIS_AP])
    else:
        o = atm_offset(P)
        n = int(P[ATM_N])
        if kind == 2:
            h0 = P[o:o + n]; r0 = P[o + n:o + 2 * n]; hs = P[o + 2 * n:o + 3 * n]
            rho0 = atmosphere.rho_exponential_kgpm3(alt, h0, r0, hs)
            rho1 = atmosphere.rho_exponential_kgpm3(alt + 1000.0, h0, r0, hs)
        else:
            h = P[o:o + n]; ln_rho = P[o + n:o + 2 * n]
            rho0 = atmosphere.rho_table_kgpm3(alt, h, ln_rho)
            rho1 = atmosphere.rho_table_kgpm3(alt + 1000.0, h, ln_rho)
        temp = P[ATM_TEMP]
        mmass = P[ATM_MASS]
    P[RHO0] = rho0
    P[H0] = alt
    P[HSCALE] = 1000.0 / math.log(rho0 / rho1) if 0 < rho1 < rho0 else 1e4
    P[T_ATM] = temp if math.isfinite(temp) else 1000.0
    P[M_MEAN] = mmass if math.isfinite(mmass) else _AMU_16_KG
    P[R_ALT] = rn - alt
    P[NEXT_DENSITY_US] = t_us + P[DENSITY_CADENCE_US]


@numba.njit(cache=True)
def post_6dof_env(P, wmm, qpos, qvel):
    """post_6dof then env_update: the whole Python-free part after mj_step."""
    post_6dof(P, qpos, qvel)
    return env_update(P, wmm, qpos, qvel, P[T_US])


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
    """Orbit-fidelity attitude: velocity pointing from the CoM state in P[X_ORBIT], then
    the pointing error (R = R_vel @ R_err)."""
    x = P[X_ORBIT:X_ORBIT + 6]
    velocity_pointing_kernel(x[0:3], x[3:6], R)
    if P[PERR_ON] > 0:
        for i in range(3):
            a0 = R[i, 0]; a1 = R[i, 1]; a2 = R[i, 2]
            for j in range(3):
                R[i, j] = a0 * P[PERR + j] + a1 * P[PERR + 3 + j] + a2 * P[PERR + 6 + j]


@numba.njit(cache=True)
def orbit_run(P, wmm, qpos, qvel, dipole_cmd, n, t_end_us):
    """Up to n orbit-fidelity ticks with the commands held; returns (ticks done, flags).

    Each tick: the commanded attitude, `SUBSTEPS` RK4 steps, the environment refresh.
    Stops early, after the tick, when env_update asks the plant for a cache refresh.
    """
    _clamp_dipole(P, dipole_cmd)
    R = P[R_IB:R_IB + 9].reshape((3, 3))
    x = P[X_ORBIT:X_ORBIT + 6]
    ns = int(P[SUBSTEPS])
    h = P[TICK_US] * 1e-6 / ns
    for i in range(n):
        velocity_pointing(P, R)
        t0 = P[T_US] * 1e-6
        for k in range(ns):
            orbit_rk4_step(P, t0 + k * h, h, x, R)
        P[T_US] += P[TICK_US]
        flags = env_update(P, wmm, qpos, qvel, t_end_us)
        if flags:
            return i + 1, flags
    return n, 0


@numba.njit(cache=True)
def truth_fill(P, qpos, qvel, out):
    """The truth vectors now into out: r(3) v(3) q(4) w(3) b_body_nT(3) sun_body(3)
    f_ng_body(3) wheel speed(n) wheel torque(n) r_ecef(3) v_ecef(3); returns the scalars
    (t_us, jd_utc, sun fraction, solar flux, mass, altitude)."""
    R = P[_S_ENV + 9:_S_ENV + 18].reshape((3, 3))
    r = out[0:3]; v = out[3:6]
    w = P[_S_ENV + 33:_S_ENV + 36]
    nw = int(P[N_WHEELS])
    if P[FIDELITY] == 0:
        com_state_6dof(P, qpos, qvel, r, v)     # leaves R from qpos
        for i in range(4):
            out[6 + i] = qpos[3 + i]
        for i in range(3):
            w[i] = qvel[3 + i]
        for k in range(nw):
            out[22 + k] = qvel[6 + k]
    else:
        for i in range(9):
            R[i // 3, i % 3] = P[R_IB + i]
        for i in range(3):
            r[i] = P[X_ORBIT + i]; v[i] = P[X_ORBIT + 3 + i]; w[i] = 0.0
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
        out[13 + i] = R[0, i] * P[B_ECI_NT] + R[1, i] * P[B_ECI_NT + 1] + R[2, i] * P[B_ECI_NT + 2]
        out[16 + i] = R[0, i] * P[SUN] + R[1, i] * P[SUN + 1] + R[2, i] * P[SUN + 2]
    # f_ng: the surface forces only (what wrench_com adds to gravity, same arithmetic);
    # in 6dof kept for the next tick's first RK4 stage, which starts from this state
    six_dof = P[FIDELITY] == 0
    Fb0, Fb1, Fb2, Tb0, Tb1, Tb2 = _surface_wrench(P, r, v, R, STAGE_FIRST if six_dof else STAGE_EXACT)
    if six_dof:
        _surface_cache_store(P, r, v, R, Fb0, Fb1, Fb2, Tb0, Tb1, Tb2)
    m = P[MASS]
    out[19] = Fb0 / m; out[20] = Fb1 / m; out[21] = Fb2 / m
    for k in range(nw):
        out[22 + nw + k] = P[WHEEL_TORQUE + k]
    o = 22 + 2 * nw
    for i in range(3):
        out[o + i] = P[R_ECEF + i]
        out[o + 3 + i] = P[V_ECEF + i]
    return P[T_US], P[JD_UTC], P[SUN_FRAC], P[FLUX], P[MASS], P[ALT]


@numba.njit(cache=True)
def evaluate_states(P, wmm, r_eci, v_eci, q_ib, F_eci, tau_body, b_body_nT):
    """Environment and wrench at many states at the plant's current instant.

    Per state: ITRF position, the WMM field (coefficients at the instant, wmm[4:6]),
    the shadow of the state's own position, density by the tick's scale-height
    extrapolation, and the full wrench_com (gravity, plates with drag/lift and SRP,
    gravity gradient, magnetic torque). Used for Monte Carlo clouds and the benchmarks.
    """
    R = P[_S_ENV + 9:_S_ENV + 18].reshape((3, 3))
    rs = P[_S_ENV + 3:_S_ENV + 6]
    sun.sun_position_almanac_gcrf_kernel(P[JD_UTC], rs)
    w0 = P[_S_ENV + 33:_S_ENV + 36]
    fng = P[_S_ENV + 30:_S_ENV + 33]
    re = P[_S_ENV + 18:_S_ENV + 21]; be = P[_S_ENV + 6:_S_ENV + 9]
    w0[0] = 0.0; w0[1] = 0.0; w0[2] = 0.0
    b_saved = P[B_ECI:B_ECI + 3].copy()
    frac_saved = P[SUN_FRAC]
    sun_saved = P[SUN:SUN + 3].copy()
    ecl = int(P[ECLIPSE])
    for k in range(r_eci.shape[0]):
        r = r_eci[k]
        for i in range(3):
            re[i] = P[R_FI + 3 * i] * r[0] + P[R_FI + 3 * i + 1] * r[1] + P[R_FI + 3 * i + 2] * r[2]
        geomagnetic.b_ecef_work_kernel(wmm[4], wmm[5], P[WMM_RREF], re, be, wmm[6, :geomagnetic.WORK_ROWS],
                                       wmm[7:10])
        for i in range(3):
            P[B_ECI + i] = 1e-9 * (P[R_FI + i] * be[0] + P[R_FI + 3 + i] * be[1] + P[R_FI + 6 + i] * be[2])
        d0 = rs[0] - r[0]; d1 = rs[1] - r[1]; d2 = rs[2] - r[2]
        dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        P[SUN] = d0 / dn; P[SUN + 1] = d1 / dn; P[SUN + 2] = d2 / dn
        if ecl == 1:
            P[SUN_FRAC] = sun.shadow_fraction_conical_kernel(r, rs, R_SUN_M, R_EARTH_SHADOW_M)
        elif ecl == 2:
            P[SUN_FRAC] = sun.shadow_fraction_cylindrical_kernel(r, rs, R_EARTH_SHADOW_M)
        _quat_to_mat(q_ib[k], R)
        wrench_com(P, P[T_US] * 1e-6, r, v_eci[k], R, w0, F_eci[k], tau_body[k], fng)
        for i in range(3):
            b_body_nT[k, i] = 1e9 * (R[0, i] * P[B_ECI] + R[1, i] * P[B_ECI + 1] + R[2, i] * P[B_ECI + 2])
    P[B_ECI:B_ECI + 3] = b_saved
    P[SUN_FRAC] = frac_saved
    P[SUN:SUN + 3] = sun_saved
