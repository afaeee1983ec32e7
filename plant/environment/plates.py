"""Flat-plate surface forces of the truth plant: free-molecular drag and lift, and SRP.

This module owns the forces and torques that the rarefied flow and sunlight put on a
spacecraft described as a set of flat plates (:class:`PlateSet`: area, outward unit
normal, centre of pressure relative to the centre of mass, one- or two-sided,
energy accommodation coefficient, wall temperature, and the absorbed/specular/diffuse
optical fractions). Aerodynamics follow free-molecular flow over each face:
Sentman's diffuse re-emission with energy accommodation (Sentman 1961, in the closed
form of Moe & Moe 2005 and Doornbos 2012, §3.3), and pure specular
reflection (Schaaf & Chambre 1958; seed thesis 002, Eqs. 2.12/2.14, whose speed-ratio
-> infinity limit is C_L = 4 sin^2(a) cos(a), C_D = 4 sin^3(a)). Solar radiation
pressure is the Montenbruck & Gill (2000, §3.4) / Vallado (4th ed., §8.6.4)
plate model. Everything is in the body frame; the per-plate kernels
(:func:`_plate_aero_force`, :func:`plate_aero_force_given`, :func:`_plate_srp_force`)
are inlined scalar functions, so that the plant reads its plate table in place at
every integrator stage from a native callback; :func:`aero_force_torque_kernel`,
:func:`srp_force_torque_kernel` sum them over float64 arrays and
:func:`aero_forces` / :func:`srp_forces` are the friendly wrappers. Per plate there
is one erf and one exp, shared by the two faces of a two-sided plate (exactly the
face-by-face values); a one-sided face turned away from the flow is skipped where
its force is below round-off (SKIP_X); later RK4 stages may take erf and exp by
Taylor expansion (erf_exp_taylor, TAYLOR_D_MAX).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from plant.constants import C_LIGHT_MPS

K_BOLTZMANN_JPK = 1.380649e-23      # exact (SI 2019)

AERO_SENTMAN = 0                     # diffuse re-emission, energy accommodation (Sentman 1961)
AERO_SPECULAR = 1                    # specular reflection (Schaaf & Chambre; seed 002)
_AERO_MODELS = {"sentman": AERO_SENTMAN, "specular": AERO_SPECULAR}

_SQRT_PI = math.sqrt(math.pi)


@dataclass(frozen=True)
class PlateSet:
    """n flat plates fixed in the body frame (arrays are read-only).

    ``area_m2`` (n,); ``normal_body`` (n, 3) unit outward normals; ``cp_body_m`` (n, 3)
    centres of pressure relative to the centre of mass; ``two_sided`` (n,) bool (a
    thin panel: both faces exposed, the back face has normal -n); ``accommodation``
    (n,) energy accommodation coefficient alpha in [0, 1]; ``wall_temp_K`` (n,);
    ``frac_absorbed``, ``frac_specular``, ``frac_diffuse`` (n,) optical fractions
    summing to 1."""

    area_m2: np.ndarray
    normal_body: np.ndarray
    cp_body_m: np.ndarray
    two_sided: np.ndarray
    accommodation: np.ndarray
    wall_temp_K: np.ndarray
    frac_absorbed: np.ndarray
    frac_specular: np.ndarray
    frac_diffuse: np.ndarray


def make_plates(area_m2, normal_body, cp_body_m, two_sided=False, accommodation=1.0,
                wall_temp_K=300.0, frac_absorbed=1.0, frac_specular=0.0,
                frac_diffuse=0.0) -> PlateSet:
    """Build a validated :class:`PlateSet`; scalars broadcast to all plates."""
    area = np.atleast_1d(np.asarray(area_m2, dtype=float))
    n = area.size

    def col(v, dtype=float):
        a = np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=dtype), (n,)))
        return a.copy()

    normal = np.ascontiguousarray(np.asarray(normal_body, dtype=float).reshape(n, 3))
    norms = np.linalg.norm(normal, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
        raise ValueError("plate normals must be unit vectors")
    fa, fs, fd = col(frac_absorbed), col(frac_specular), col(frac_diffuse)
    if np.any(np.abs(fa + fs + fd - 1.0) > 1e-9) or np.any(np.stack([fa, fs, fd]) < 0):
        raise ValueError("optical fractions must be >= 0 and sum to 1")
    acc = col(accommodation)
    if np.any((acc < 0) | (acc > 1)):
        raise ValueError("accommodation coefficient must lie in [0, 1]")
    arrays = dict(area_m2=area.copy(), normal_body=normal.copy(),
                  cp_body_m=np.ascontiguousarray(np.asarray(cp_body_m, dtype=float).reshape(n, 3)).copy(),
                  two_sided=col(two_sided, bool), accommodation=acc, wall_temp_K=col(wall_temp_K),
                  frac_absorbed=fa, frac_specular=fs, frac_diffuse=fd)
    for a in arrays.values():
        a.flags.writeable = False
    return PlateSet(**arrays)


# ----------------------------------------------------------------------------- aerodynamics

# A one-sided face turned away from the flow (x = s u.n <= -6) is skipped. There
# erf(x) is exactly -1 in double precision (erfc(6) = 2.2e-17, below half an ulp of 1),
# so chi = 0 exactly and the face's force is its exp(-x^2) tail alone,
# |f| <= rho V^2 A exp(-36) (1 + sqrt(pi)/2 v_re/V) / (2 s sqrt(pi)) < 1.3e-16 rho V^2 A / s:
# below the round-off of the plate sum (tests/unit/test_env_plates.py measures it). In
# the hyperthermal limit (s = inf) such a face feels exactly nothing.
SKIP_X = -6.0


# Within one integrator step the argument x = s u.n of each face moves little (the wind
# turns in the body frame by (|w| + n) dt, ~3e-4 rad at 0.1 s; x by s times that), so
# the later RK4 stages may take erf(x) and exp(-x^2) from the first stage's values by
# their third-order Taylor expansion (erf_exp_taylor) when |x - x0| <= TAYLOR_D_MAX.
# The remainders are below 0.19 d^4 (erf) and 0.5 d^4 (exp), i.e. 5e-9 at the limit:
# per face, errors below 1e-8 rho V^2 A, against model uncertainties of percents.
TAYLOR_D_MAX = 0.01
_TWO_OVER_SQRT_PI = 2.0 / math.sqrt(math.pi)


@njit(cache=True, inline="always")
def erf_exp_taylor(x, x0, erf0, e0):
    """(erf(x), exp(-x^2)) from erf0 = erf(x0), e0 = exp(-x0^2), third order in d = x - x0:
      erf(x)    = erf0 + (2/sqrt(pi)) e0 (d - x0 d^2 + (2 x0^2 - 1) d^3 / 3)
      exp(-x^2) = e0 (1 - 2 x0 d + (2 x0^2 - 1) d^2 + x0 (6 - 4 x0^2) d^3 / 3)
    (the derivatives of exp(-x^2) are Hermite polynomials times exp(-x^2))."""
    d = x - x0
    a = 2.0 * x0 * x0 - 1.0
    erf_x = erf0 + _TWO_OVER_SQRT_PI * e0 * (d * (1.0 + d * (-x0 + d * a / 3.0)))
    e = e0 * (1.0 + d * (-2.0 * x0 + d * (a + d * (x0 * (6.0 - 4.0 * x0 * x0) / 3.0))))
    return erf_x, e


@njit(cache=True, inline="always")
def _plate_aero_force(area, nx, ny, nz, two_sided, acc, v_wall_ratio, specular,
                      ux, uy, uz, rho_v2, s, hyper, e_den, inv_2s2):
    """Force (N, as three floats) on one plate with outward normal n (and -n on the back
    of a two-sided plate), for a spacecraft moving at speed V along u relative to the
    gas (the gas streams at the face along -u).

    With gamma = u.n, chi = (1 + erf(s gamma))/2, e = exp(-s^2 gamma^2), the incident
    free-molecular fluxes per unit area (Schaaf & Chambre 1958) are
      number flux / (n V)        Gamma = gamma chi + e / (2 s sqrt(pi))
      momentum flux / (rho V^2)  Gamma u + chi / (2 s^2) n        (towards the face)
    Specular reflection returns the normal part: F = -2 rho V^2 A p_n n with
      p_n = (gamma^2 + 1/(2 s^2)) chi + gamma e / (2 s sqrt(pi)).
    Diffuse (Sentman) re-emission keeps the incident force and adds the re-emitted
    pressure rho V^2 Gamma (sqrt(pi)/2) (v_re / V) along -n, with
      v_re / V = sqrt( (1 + alpha (4 k T_w / (m V^2) - 1)) / 2 )
    (Moe & Moe 2005; Doornbos 2012, §3.3). s = inf (``hyper``) is the hyperthermal
    limit. The stage constants come from the caller: ``e_den`` = 2 s sqrt(pi),
    ``inv_2s2`` = 1/(2 s^2), ``v_wall_ratio`` = 4 k T_w / (m V^2) (Sentman plates).

    The back face of a two-sided plate has gamma' = -gamma, so erf(s gamma') = -erf(s
    gamma) and e' = e: one erf and one exp serve both faces, with the same values a
    face-by-face evaluation gives (erf is odd in IEEE arithmetic). A one-sided face
    with s gamma <= SKIP_X is skipped (see SKIP_X)."""
    gamma = ux * nx + uy * ny + uz * nz
    x = s * gamma
    if x <= SKIP_X and not two_sided:
        return 0.0, 0.0, 0.0
    erf_x = 0.0
    e_raw = 0.0
    if not hyper:
        erf_x = math.erf(x)
        e_raw = math.exp(-x ** 2)
    return plate_aero_force_given(area, nx, ny, nz, two_sided, acc, v_wall_ratio, specular, ux, uy, uz,
                                  rho_v2, gamma, hyper, erf_x, e_raw, e_den, inv_2s2)


@njit(cache=True, inline="always")
def plate_aero_force_given(area, nx, ny, nz, two_sided, acc, v_wall_ratio, specular, ux, uy, uz,
                           rho_v2, gamma, hyper, erf_x, e_raw, e_den, inv_2s2):
    """_plate_aero_force with its two transcendentals given: erf_x = erf(s gamma),
    e_raw = exp(-s^2 gamma^2) (unused in the hyperthermal limit)."""
    if hyper:
        chi = 1.0 if gamma > 0.0 else (0.5 if gamma == 0.0 else 0.0)
        chi_b = 1.0 - chi
        e_term = 0.0
    else:
        chi = 0.5 * (1.0 + erf_x)
        chi_b = 0.5 * (1.0 - erf_x)
        e_term = e_raw / e_den
    if specular:
        p_n = (gamma * gamma + inv_2s2) * chi + gamma * e_term
        c_n = -2.0 * rho_v2 * area * p_n
        f0 = c_n * nx
        f1 = c_n * ny
        f2 = c_n * nz
        if two_sided:
            gb = -gamma
            p_n = (gb * gb + inv_2s2) * chi_b + gb * e_term
            c_n = -2.0 * rho_v2 * area * p_n
            f0 -= c_n * nx
            f1 -= c_n * ny
            f2 -= c_n * nz
    else:
        v_re_ratio = math.sqrt(0.5 * (1.0 + acc * (v_wall_ratio - 1.0)))
        ra = -rho_v2 * area
        big_gamma = gamma * chi + e_term
        c_u = ra * big_gamma
        c_n = ra * (chi * inv_2s2 + 0.5 * _SQRT_PI * v_re_ratio * big_gamma)
        f0 = c_u * ux + c_n * nx
        f1 = c_u * uy + c_n * ny
        f2 = c_u * uz + c_n * nz
        if two_sided:
            big_gamma = -gamma * chi_b + e_term
            c_u = ra * big_gamma
            c_n = ra * (chi_b * inv_2s2 + 0.5 * _SQRT_PI * v_re_ratio * big_gamma)
            f0 += c_u * ux - c_n * nx
            f1 += c_u * uy - c_n * ny
            f2 += c_u * uz - c_n * nz
    return f0, f1, f2


@njit(cache=True)
def _speed_ratio(v, t_atm_K, m_mol_kg):
    """s = V / sqrt(2 k T / m); T <= 0 or m <= 0 selects the hyperthermal limit s = inf."""
    return v / thermal_speed(t_atm_K, m_mol_kg)


@njit(cache=True)
def thermal_speed(t_atm_K, m_mol_kg):
    """Most probable molecular speed sqrt(2 k T / m) (m/s), the speed ratio's
    denominator; 0 (s = inf, the hyperthermal limit) when T <= 0 or m <= 0 or T is not
    finite. Constant between atmosphere refreshes: the plant holds it over the tick."""
    if t_atm_K <= 0.0 or m_mol_kg <= 0.0 or not math.isfinite(t_atm_K):
        return 0.0
    return math.sqrt(2.0 * K_BOLTZMANN_JPK * t_atm_K / m_mol_kg)


@njit(cache=True, inline="always")
def aero_stage_constants(v, c_thermal):
    """(s, hyperthermal, 2 s sqrt(pi), 1 / (2 s^2)) at speed v for a thermal speed c."""
    if c_thermal == 0.0:
        return math.inf, True, math.inf, 0.0
    s = v / c_thermal
    return s, False, 2.0 * s * _SQRT_PI, 1.0 / (2.0 * s * s)


@njit(cache=True, inline="always")
def wall_ratio_numerator(t_wall_K):
    """4 k T_w: the wall term of the Sentman re-emission speed is this / (m V^2)."""
    return 4.0 * K_BOLTZMANN_JPK * t_wall_K


@njit(cache=True, inline="always")
def aero_stage(v_rel_body, t_atm_K, m_mol_kg):
    """(v^2, u, s, hyperthermal, 2 s sqrt(pi), 1/(2 s^2)) of one relative wind (body)."""
    v2 = v_rel_body[0] ** 2 + v_rel_body[1] ** 2 + v_rel_body[2] ** 2
    v = math.sqrt(v2)
    ux, uy, uz = v_rel_body[0] / v, v_rel_body[1] / v, v_rel_body[2] / v
    s, hyper, e_den, inv_2s2 = aero_stage_constants(v, thermal_speed(t_atm_K, m_mol_kg))
    return v2, ux, uy, uz, s, hyper, e_den, inv_2s2


@njit(cache=True, inline="always")
def _plate_i_aero(i, area, normal, two_sided, acc, t_wall, specular, ux, uy, uz, rho_v2, mv2, m_mol_kg,
                  s, hyper, e_den, inv_2s2):
    vwr = 0.0
    if not specular and m_mol_kg > 0.0:
        vwr = wall_ratio_numerator(t_wall[i]) / mv2
    return _plate_aero_force(area[i], normal[i, 0], normal[i, 1], normal[i, 2], two_sided[i], acc[i], vwr,
                             specular, ux, uy, uz, rho_v2, s, hyper, e_den, inv_2s2)


@njit(cache=True)
def aero_force_torque_kernel(area, normal, cp, two_sided, acc, t_wall, v_rel_body, rho,
                             t_atm_K, m_mol_kg, model, f_out, tau_out):
    """Total aerodynamic force (N) and torque about the centre of mass (N m), body frame.

    ``v_rel_body`` (3,) is the spacecraft velocity relative to the local atmosphere in
    body axes; ``model`` AERO_SENTMAN or AERO_SPECULAR; T_atm <= 0 gives s = inf."""
    for k in range(3):
        f_out[k] = 0.0
        tau_out[k] = 0.0
    if rho == 0.0 or (v_rel_body[0] == 0.0 and v_rel_body[1] == 0.0 and v_rel_body[2] == 0.0):
        return
    v2, ux, uy, uz, s, hyper, e_den, inv_2s2 = aero_stage(v_rel_body, t_atm_K, m_mol_kg)
    specular = model == AERO_SPECULAR
    for i in range(area.shape[0]):
        f0, f1, f2 = _plate_i_aero(i, area, normal, two_sided, acc, t_wall, specular, ux, uy, uz, rho * v2,
                                   m_mol_kg * v2, m_mol_kg, s, hyper, e_den, inv_2s2)
        _accumulate(cp, i, f0, f1, f2, f_out, tau_out)


@njit(cache=True, inline="always")
def _accumulate(cp, i, f0, f1, f2, f_out, tau_out):
    f_out[0] += f0
    f_out[1] += f1
    f_out[2] += f2
    tau_out[0] += cp[i, 1] * f2 - cp[i, 2] * f1
    tau_out[1] += cp[i, 2] * f0 - cp[i, 0] * f2
    tau_out[2] += cp[i, 0] * f1 - cp[i, 1] * f0


@njit(cache=True)
def _aero_per_plate(area, normal, two_sided, acc, t_wall, v_rel_body, rho, t_atm_K, m_mol_kg, model, out):
    out[:] = 0.0
    if rho == 0.0 or (v_rel_body[0] == 0.0 and v_rel_body[1] == 0.0 and v_rel_body[2] == 0.0):
        return
    v2, ux, uy, uz, s, hyper, e_den, inv_2s2 = aero_stage(v_rel_body, t_atm_K, m_mol_kg)
    specular = model == AERO_SPECULAR
    for i in range(area.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _plate_i_aero(i, area, normal, two_sided, acc, t_wall, specular,
                                                        ux, uy, uz, rho * v2, m_mol_kg * v2, m_mol_kg, s,
                                                        hyper, e_den, inv_2s2)


# ----------------------------------------------------------------------------- SRP


@njit(cache=True, inline="always")
def _plate_srp_force(area, nx, ny, nz, two_sided, f_spec, f_diff, sx, sy, sz, p_srp):
    """F = -P A cos(th) [ (1 - rho_s) s + 2 (rho_s cos(th) + rho_d / 3) n ] on the lit
    face (Montenbruck & Gill 2000, §3.4), with rho_s, rho_d the specular and
    diffuse fractions (1 - rho_s = absorbed + diffuse); zero if the face is unlit.
    Three floats (N)."""
    cos_th = sx * nx + sy * ny + sz * nz
    if cos_th < 0.0 and two_sided:
        nx, ny, nz, cos_th = -nx, -ny, -nz, -cos_th
    if cos_th <= 0.0:
        return 0.0, 0.0, 0.0
    c_s = -p_srp * area * cos_th * (1.0 - f_spec)
    c_n = -p_srp * area * cos_th * 2.0 * (f_spec * cos_th + f_diff / 3.0)
    return c_s * sx + c_n * nx, c_s * sy + c_n * ny, c_s * sz + c_n * nz


@njit(cache=True)
def srp_force_torque_kernel(area, normal, cp, two_sided, f_abs, f_spec, f_diff, sun_body_unit,
                            flux_Wpm2, shadow_fraction, f_out, tau_out):
    """Total SRP force (N) and torque (N m) in body axes. P = flux / c times the
    fraction of the solar disc visible (1 sunlit, 0 umbra)."""
    for k in range(3):
        f_out[k] = 0.0
        tau_out[k] = 0.0
    p_srp = flux_Wpm2 / C_LIGHT_MPS * shadow_fraction
    if p_srp == 0.0:
        return
    for i in range(area.shape[0]):
        f0, f1, f2 = _plate_srp_force(area[i], normal[i, 0], normal[i, 1], normal[i, 2], two_sided[i],
                                      f_spec[i], f_diff[i], sun_body_unit[0], sun_body_unit[1],
                                      sun_body_unit[2], p_srp)
        _accumulate(cp, i, f0, f1, f2, f_out, tau_out)


@njit(cache=True)
def _srp_per_plate(area, normal, two_sided, f_abs, f_spec, f_diff, sun_body_unit, p_srp, out):
    for i in range(area.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _plate_srp_force(
            area[i], normal[i, 0], normal[i, 1], normal[i, 2], two_sided[i], f_spec[i], f_diff[i],
            sun_body_unit[0], sun_body_unit[1], sun_body_unit[2], p_srp)


# ----------------------------------------------------------------------------- wrappers


def aero_forces(plates: PlateSet, v_rel_body_mps, rho_kgpm3: float, temp_K: float = 0.0,
                mean_mass_kg: float = 0.0, model: str = "sentman",
                per_plate: bool = False):
    """Free-molecular force (N) and torque about the CoM (N m), body frame.

    ``temp_K``/``mean_mass_kg`` of the ambient gas set the speed ratio; temp_K = 0 (or
    NaN) selects the hyperthermal limit s = inf. Sentman needs ``mean_mass_kg`` > 0
    (its wall-temperature term) even then. ``model`` is 'sentman' or 'specular'.
    With ``per_plate`` the (n, 3) per-plate forces are returned instead."""
    m = _AERO_MODELS[model]
    v = np.ascontiguousarray(v_rel_body_mps, dtype=float)
    t_atm = 0.0 if not np.isfinite(temp_K) else float(temp_K)
    m_mol = 0.0 if not np.isfinite(mean_mass_kg) else float(mean_mass_kg)
    if m == AERO_SENTMAN and m_mol <= 0:
        raise ValueError("the Sentman model needs the mean molecular mass (wall-temperature term)")
    if per_plate:
        out = np.empty((plates.area_m2.size, 3))
        _aero_per_plate(plates.area_m2, plates.normal_body, plates.two_sided, plates.accommodation,
                        plates.wall_temp_K, v, float(rho_kgpm3), t_atm, m_mol, m, out)
        return out
    f, tau = np.empty(3), np.empty(3)
    aero_force_torque_kernel(plates.area_m2, plates.normal_body, plates.cp_body_m, plates.two_sided,
                             plates.accommodation, plates.wall_temp_K, v, float(rho_kgpm3),
                             t_atm, m_mol, m, f, tau)
    return f, tau


def srp_forces(plates: PlateSet, sun_body_unit, flux_Wpm2: float, shadow_fraction: float = 1.0,
               per_plate: bool = False):
    """Solar radiation pressure force (N) and torque (N m) in body axes; with
    ``per_plate`` the (n, 3) per-plate forces."""
    s = np.ascontiguousarray(sun_body_unit, dtype=float)
    if per_plate:
        out = np.empty((plates.area_m2.size, 3))
        _srp_per_plate(plates.area_m2, plates.normal_body, plates.two_sided, plates.frac_absorbed,
                       plates.frac_specular, plates.frac_diffuse, s,
                       float(flux_Wpm2) / C_LIGHT_MPS * float(shadow_fraction), out)
        return out
    f, tau = np.empty(3), np.empty(3)
    srp_force_torque_kernel(plates.area_m2, plates.normal_body, plates.cp_body_m, plates.two_sided,
                            plates.frac_absorbed, plates.frac_specular, plates.frac_diffuse, s,
                            float(flux_Wpm2), float(shadow_fraction), f, tau)
    return f, tau


def specular_plate_coefficients(alpha_rad, s=np.inf):
    """C_L, C_D of a thin two-sided specular plate at angle of attack alpha (between the
    flow and the plate), referenced to one side's area (seed thesis 002, Eqs. 2.12 and
    2.14, with the thesis's exponent exp(-(s sin a)^2)); s = inf gives
    C_L = 4 sin^2(a) cos(a), C_D = 4 |sin(a)|^3 (extract 002 §2.7)."""
    a = np.asarray(alpha_rad, dtype=float)
    sa, ca = np.sin(a), np.cos(a)
    if np.isinf(s):
        c_n = 4.0 * sa * np.abs(sa)
    else:
        from scipy.special import erf

        c_n = 4.0 / (_SQRT_PI * s) * sa * np.exp(-(s * sa) ** 2) + (4.0 * sa**2 + 2.0 / s**2) * erf(s * sa)
    return c_n * ca, c_n * sa
