"""The layout of the plant's parameter block: every named field of the one float64
array `P` the compiled kernels share, defined once.

`P` is one flat float64 array so that it can live in MuJoCo's `mjData.userdata` and
reach the passive-force callback as a pointer. Its header is described here as a
numpy structured dtype (`HEADER`), built from the table `_HEADER_FIELDS` (name, shape,
meaning): the kernels take the header as a record (`p = header(P)`) and read `p.mu`,
`p.sun[1]`, `p.stage_rot[i, j]`; the plate table after it as `PLATE` records
(`pl = plate(P, k)`: `pl.area`, `pl.normal[2]`), and the plates' first-stage values
as `PLATE_STAGE` records (`plate_stage(P, ref, k)`). The field offsets in float64 units
(`OFFSET["mu"]`, and the same as module constants, `MU`, for the Python side that
fills and reads the block with numpy slices) are derived from the same table, so a
field added, resized or moved here moves everywhere. One rule of use in the kernels:
a vector handed on to another compiled function is passed as a slice of P at its
generated offset (`P[X_ORBIT:X_ORBIT + 6]`), not as the record's field: numba passes
a record's nested array to a function it does not inline at a measured cost (15 % of
an orbit tick); reading and writing elements through the record costs nothing. After the plate table come the
variable-length parts: the spherical-harmonic coefficients (`sh_offset`), the 1-D
atmosphere table (`atm_offset`) and the plates' first-stage values (last, at
`plate_ref`).
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import intrinsic

MAX_WHEELS = 6
MAGIC_VALUE = 7.2973525693e-3   # marks a block written by the plant (other MjData are left alone)
BODY_NODE_VALUES = 12           # Sun r, v and Moon r, v (plant.environment.third_body.NODE_VALUES)

# (name, shape, meaning); shape () is a scalar. Flags and counts are float64 too.
_HEADER_FIELDS = (
    # -- sizes and switches
    ("n_userdata", (), "total length of the block (read by the callback first)"),
    ("magic", (), "MAGIC_VALUE in a block written by the plant"),
    ("n_wheels", (), "wheels fitted"),
    ("n_plates", (), "plates in the plate table"),
    ("grav_model", (), "0 point mass, 1 zonal, 2 spherical harmonics"),
    ("zonal_deg", (), "zonal degree (J2..Jn)"),
    ("sh_deg", (), "spherical-harmonic degree and order"),
    ("aero_on", (), "0 none, 1 drag and lift"),
    ("lift_on", (), "0: keep only the drag component of the plate force"),
    ("srp_on", (), "solar radiation pressure"),
    ("gg_on", (), "gravity-gradient torque"),
    ("mag_on", (), "magnetic torque m x B"),
    ("third_on", (), "1: add the Sun's and Moon's point-mass pull to gravity_eci"),
    ("alt_mode", (), "0 geodetic altitude, 1 spherical |r| - R_eq(WGS-84)"),
    ("eclipse", (), "0 none, 1 conical, 2 cylindrical"),
    ("pole_eci", (), "1: zonal terms about GCRF z (seed theses), 0: about the CIP"),
    ("fidelity", (), "0 6dof, 1 orbit"),
    ("plate_taylor", (), "1: later RK4 stages take erf/exp by Taylor from the first stage"),
    ("plate_ref", (), "offset of the plates' first-stage values (PLATE_STAGE records; 0 none)"),
    # -- Earth gravity
    ("mu", (), "GM of the Earth (m^3/s^2)"),
    ("r_eq", (), "reference radius of the coefficients (m)"),
    ("j", (7,), "J[0..6] (J0 = J1 = 0)"),
    ("omega_e", (), "Earth rotation rate (rad/s)"),
    # -- the tick-held environment
    ("npb", (9,), "GCRF -> CIRS (pole frame) matrix, row-major"),
    ("era0", (), "Earth rotation angle at t0 (rad)"),
    ("t0", (), "sim time of the tick start (s)"),
    ("rho0", (), "density at the tick (kg/m^3)"),
    ("h0", (), "altitude at the tick (m, above the spherical/local radius)"),
    ("hscale", (), "local density scale height (m)"),
    ("t_atm", (), "atmospheric temperature (K)"),
    ("m_mean", (), "mean molecular mass (kg)"),
    ("r_alt", (), "radius subtracted from |r| to get the altitude at the tick (m)"),
    ("sun", (3,), "unit vector to the Sun, GCRF"),
    ("flux", (), "solar flux at the spacecraft, unshadowed (W/m^2)"),
    ("sun_frac", (), "visible fraction of the solar disc (1 sunlit, 0 umbra)"),
    ("b_eci", (3,), "geomagnetic field, GCRF (T)"),
    ("thermal", (), "sqrt(2 k T / m) of the held atmosphere (0: hyperthermal), derived from"),
    ("thermal_t", (), "the t_atm and"),
    ("thermal_m", (), "m_mean it was computed for (forces._thermal_speed)"),
    # -- actuators and mass properties
    ("dipole", (3,), "magnetorquer dipole, body (A m^2)"),
    ("dipole_max", (3,), "magnetorquer clamp (A m^2), 0 = none fitted"),
    ("f_thr", (3,), "thruster force, body (N)"),
    ("tau_thr", (3,), "thruster torque about the CoM, body (N m)"),
    ("mass", (), "mass (kg)"),
    ("com", (3,), "centre of mass from the body origin, body (m)"),
    ("inertia", (9,), "inertia about the CoM, body (kg m^2, row-major)"),
    ("wheel_friction", (2 * MAX_WHEELS,), "(coulomb N m, viscous N m s) per wheel"),
    ("wheel_torque", (MAX_WHEELS,), "motor torque delivered over the tick (N m)"),
    ("wheel_tmax", (MAX_WHEELS,), "maximum torque (N m)"),
    ("wheel_res", (MAX_WHEELS,), "torque resolution (N m), 0 none"),
    ("wheel_wmax", (MAX_WHEELS,), "speed limit (rad/s)"),
    ("wheel_gain", (), "speed-mode proportional gain (N m s)"),
    # -- the floating origin of the 6dof fidelity, over the tick
    ("ref_r", (3,), "floating origin at t0: position (GCRF, m)"),
    ("ref_v", (3,), "its velocity (m/s)"),
    ("ref_a", (3,), "its constant acceleration over the tick (m/s^2)"),
    ("r_origin", (3,), "6dof: GCRF position of MuJoCo's floating origin (body origin at t0)"),
    ("v_origin", (3,), "its velocity"),
    # -- the orbit fidelity's state and attitude
    ("x_orbit", (6,), "CoM state [r, v] (GCRF)"),
    ("r_ib", (9,), "body -> GCRF attitude held over the tick"),
    ("perr", (9,), "pointing error (body -> commanded body), row-major"),
    ("perr_on", (), "1: a pointing error is applied"),
    # -- the environment refresh (forces.env_update): configuration and caches
    ("t_us", (), "sim time now, integer microseconds held in a float64 (exact to 2^53)"),
    ("tick_us", (), "tick (us)"),
    ("substeps", (), "integrator steps per tick"),
    ("tai1", (), "scenario epoch, two-part JD(TAI)"),
    ("tai2", (), ""),
    ("day_t0_us", (), "[day_t0_us, day_t1_us): sim times of the cached UTC day"),
    ("day_t1_us", (), ""),
    ("dat_s", (), "TAI - UTC (s) on that day"),
    ("tt_utc_d", (), "TT - UTC (days) on that day, as GcrfItrfCache holds it"),
    ("day_jd1", (), "JD(UTC) of the cached day's midnight"),
    ("day_len_s", (), "its length in SI seconds (86401 on a leap-second day)"),
    ("frames_cadence", (), "precession-nutation grid spacing (s)"),
    ("node", (), "grid index of c_lo (NaN: none yet)"),
    ("node_want", (), "grid node env_update asked for (with NEED_NODE)"),
    ("c_lo", (9,), "C (GCRF -> CIRS) at the lower grid node"),
    ("c_hi", (9,), "at the upper node"),
    ("jd_u1", (), "two-part JD(UTC) now"),
    ("jd_u2", (), ""),
    ("jd_utc", (), "its single-float sum"),
    ("r_fi", (9,), "GCRF -> ITRF now"),
    ("rdot_fi", (9,), "its time derivative"),
    ("r_eci", (3,), "CoM position now (GCRF, m)"),
    ("v_eci", (3,), "CoM velocity now"),
    ("r_ecef", (3,), ""),
    ("v_ecef", (3,), "relative to the rotating Earth"),
    ("llh", (3,), "WGS-84 lat, lon (rad), h (m)"),
    ("alt", (), "altitude fed to the 1-D models / MSIS (m)"),
    ("b_eci_nt", (3,), "truth field at its last refresh, GCRF (nT)"),
    ("next_density_us", (), ""),
    ("next_field_us", (), ""),
    ("field_cadence_us", (), ""),
    ("year", (), "calendar year cached for the WMM decimal year"),
    ("year_j0", (), "JD(UTC) of its 1 January 0h"),
    ("year_days", (), "days in that year"),
    ("wmm_epoch", (), "decimal year of the coefficients' epoch"),
    ("wmm_rref", (), "reference radius (m)"),
    ("wmm_from", (), "validity of the field model, decimal years [from, to)"),
    ("wmm_to", (), ""),
    # -- the density refresh inside env_update
    ("atm_compiled", (), "0 none (env_update returns NEED_DENSITY), 1 NRLMSIS 2.x, "
                         "2 piecewise exponential, 3 log-linear table (both at atm_offset)"),
    ("msis_fn", (), "address of the model's routine (atmosphere.msis_pair_kernel), exact in a float64"),
    ("msis_f107", (), "F10.7, F10.7a and Ap of the scenario"),
    ("msis_f107a", (), ""),
    ("msis_ap", (), ""),
    ("density_cadence_us", (), ""),
    ("atm_n", (), "rows of the 1-D model at atm_offset: h0, rho0, H (exponential) or h, ln rho (table)"),
    ("atm_temp", (), "its temperature (K) and mean molecular mass (kg); NaN: not modelled"),
    ("atm_mass", (), ""),
    # -- Sun and Moon gravity (plant.environment.third_body): their states on a sim-time grid
    ("body_cadence", (), "grid spacing (s)"),
    ("body_node", (), "grid index of body_lo (NaN: none yet)"),
    ("body_node_want", (), "grid node env_update asked for (with NEED_BODIES)"),
    ("body_lo", (BODY_NODE_VALUES,), "Sun r, v and Moon r, v (GCRF) at the lower node"),
    ("body_hi", (BODY_NODE_VALUES,), "at the upper node"),
    # -- the truth's surface wrench, kept for the next tick's first RK4 stage
    ("sc_valid", (), "1: the values below were written by truth_fill and not used yet"),
    ("sc_val", (6,), "surface force and torque about the CoM (body)"),
    ("sc_state", (15,), "the CoM state and attitude they were computed at: r(3) v(3) R(9)"),
    ("sc_env", (23,), "the block values they depend on (forces._SURFACE_INPUTS, in order)"),
    # -- work space of the kernels (no heap allocation per stage): one set per caller level
    ("work_g", (3,), "gravity_eci output inside wrench_com"),
    ("work_a", (3,), "zonal / SH acceleration in the pole frame"),
    ("stage_rot", (3, 3), "wrench_6dof_stage: attitude"),
    ("stage_rc", (3,), "CoM position"),
    ("stage_vc", (3,), "CoM velocity"),
    ("stage_F", (3,), "force"),
    ("stage_T", (3,), "torque"),
    ("stage_fng", (3,), "non-gravitational specific force"),
    ("orbit_k", (4, 6), "orbit_rk4_step: the four slopes"),
    ("orbit_xs", (6,), "stage state"),
    ("orbit_F", (3,), ""),
    ("orbit_T", (3,), ""),
    ("orbit_fng", (3,), ""),
    ("orbit_w0", (3,), "zero body rate"),
    ("env_g", (3,), "env_update / truth / pre_6dof: gravity"),
    ("env_rs", (3,), "Sun position"),
    ("env_be", (3,), "field, ITRF"),
    ("env_rot", (3, 3), "attitude (com_state_6dof leaves it for truth_fill)"),
    ("env_r", (3,), "position"),
    ("env_v", (3,), "velocity"),
    ("env_fng", (3,), "non-gravitational specific force"),
    ("env_w", (3,), "body rate"),
)

# a plate of the plate table (the plates of SpacecraftSpec.all_plates, in order)
_PLATE_FIELDS = (
    ("area", (), "m^2"),
    ("normal", (3,), "outward unit normal, body"),
    ("cp", (3,), "centre of pressure from the body origin, body (m)"),
    ("two_sided", (), "1: both faces see the flow and the light"),
    ("accommodation", (), "energy accommodation coefficient"),
    ("wall_temperature", (), "K"),
    ("absorbed", (), "SRP: absorbed fraction"),
    ("specular", (), "SRP: specular fraction"),
    ("diffuse", (), "SRP: diffuse fraction"),
    ("specular_aero", (), "1: specular gas-surface model (else diffuse, Sentman)"),
    ("cp_com", (3,), "centre of pressure from the CoM, body (m), follows the mass properties"),
)

# the first RK4 stage's values a later stage expands about (forces._surface_wrench)
_PLATE_STAGE_FIELDS = (
    ("x0", (), "s u.n at the first stage (NaN: nothing to expand about)"),
    ("erf0", (), "erf(x0)"),
    ("exp0", (), "exp(-x0^2)"),
)


def _dtype(fields) -> tuple[np.dtype, dict[str, int]]:
    names, formats, offsets, index = [], [], [], {}
    at = 0
    for name, shape, _ in fields:
        if name.lower() in {n.lower() for n in index}:
            raise ValueError(f"block field {name!r} defined twice (names differ in more than case)")
        names.append(name)
        formats.append((np.float64, shape) if shape else np.float64)
        offsets.append(8 * at)
        index[name] = at
        at += int(np.prod(shape)) if shape else 1
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 8 * at}), index


HEADER, OFFSET = _dtype(_HEADER_FIELDS)
PLATE, PLATE_OFFSET = _dtype(_PLATE_FIELDS)
PLATE_STAGE, _ = _dtype(_PLATE_STAGE_FIELDS)
PARAM_HEADER = HEADER.itemsize // 8
PLATE_STRIDE = PLATE.itemsize // 8
PLATE_STAGE_STRIDE = PLATE_STAGE.itemsize // 8

# the offsets as constants for numpy code (P[forces.MU], P[forces.SUN:forces.SUN + 3])
globals().update({name.upper(): at for name, at in OFFSET.items()})
J0 = OFFSET["j"]                # the zonal coefficients start at J0 (P[J0 + n] = J_n)
__all__ = sorted([name.upper() for name in OFFSET] + [
    "J0", "HEADER", "OFFSET", "PLATE", "PLATE_OFFSET", "PLATE_STAGE", "PARAM_HEADER", "PLATE_STRIDE",
    "PLATE_STAGE_STRIDE", "MAX_WHEELS", "MAGIC_VALUE", "BODY_NODE_VALUES", "block_size", "header",
    "plate", "plate_stage", "sh_offset", "atm_offset", "describe"])


def describe() -> list[tuple[str, int, tuple, str]]:
    """The header's fields as (name, offset, shape, meaning), for docs and debugging."""
    return [(name, OFFSET[name], shape, meaning) for name, shape, meaning in _HEADER_FIELDS]


def block_size(n_plates: int, sh_degree: int, n_atmosphere: int = 0) -> int:
    """Length of P: header, plate table, SH coefficients, 1-D atmosphere table, and the
    plates' first-stage values (last, at plate_ref)."""
    return (PARAM_HEADER + PLATE_STRIDE * n_plates + 2 * (sh_degree + 1) ** 2 + n_atmosphere
            + PLATE_STAGE_STRIDE * n_plates)


def _record_at(rec_type):
    """A compiled cast: the record of `rec_type` whose fields start at P[offset] (a
    pointer into P's data, no copy, no reference count, no bounds check: the plant
    sizes P by block_size). An array view (P[a:b].view(dtype)[0]) costs ~90 ns a call
    in numba, more than many kernels it would serve; this costs nothing."""

    @intrinsic
    def at(typingctx, arr, offset):
        def codegen(context, builder, signature, args):
            ary = context.make_array(signature.args[0])(context, builder, args[0])
            ptr = builder.gep(ary.data, [args[1]])
            return builder.bitcast(ptr, context.get_value_type(signature.return_type))
        return rec_type(arr, offset), codegen

    return at


_header_at = _record_at(numba.from_dtype(HEADER))
_plate_at = _record_at(numba.from_dtype(PLATE))
_plate_stage_at = _record_at(numba.from_dtype(PLATE_STAGE))


@numba.njit(cache=True, inline="always")
def header(P):
    """The header of P as a record (writing a field writes P)."""
    return _header_at(P, 0)


@numba.njit(cache=True, inline="always")
def plate(P, k):
    """Plate k of P's plate table as a PLATE record."""
    return _plate_at(P, PARAM_HEADER + PLATE_STRIDE * k)


@numba.njit(cache=True, inline="always")
def plate_stage(P, ref, k):
    """Plate k's first-stage values in the table at offset ref, a PLATE_STAGE record."""
    return _plate_stage_at(P, ref + PLATE_STAGE_STRIDE * k)


@numba.njit(cache=True)
def sh_offset(P) -> int:
    return PARAM_HEADER + PLATE_STRIDE * int(header(P).n_plates)


@numba.njit(cache=True)
def atm_offset(P) -> int:
    return sh_offset(P) + 2 * (int(header(P).sh_deg) + 1) ** 2
