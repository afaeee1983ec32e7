"""Onboard orbit force models: zonal gravity J2–J6, an exponential atmosphere and
cannonball drag, and the along-track thrust, for the orbit EKF and the energy
controller.

Owns the flight code's own (deliberately simpler than the plant's) translational
model, seed thesis 000 §2.2 Eq. 14: r̈ = −μ r/r³ + a_J2..J6 + a_drag + a_T, with
the J2/J3 gravity-gradient partials the thesis' Riccati equation uses, and the
zonal potential of Eq. 4.  Constants are those of seed 000 App. B5.1 (μ, R_E,
ω⊕) with EGM-96 unnormalised zonals (extract-000 §2.2 gap note).  Kernels are
numba-compiled, take a packed parameter vector (``ForceModelSpec.packed``) and
keep no state; the same spec always gives bit-identical results.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

# Seed thesis 000, App. B5.1 (converted to SI).
MU_EARTH_M3PS2 = 3.986004415e14
R_EARTH_M = 6378136.3
OMEGA_EARTH_RADPS = 7.292115e-5
# EGM-96 unnormalised zonal coefficients J2..J6 (extract-000 §2.2, [gap] note).
J_ZONAL = (1.08262668e-3, -2.53265649e-6, -1.61962159e-6, -2.27296082e-7, 5.40681239e-7)

# Exponential density through the two points implied by seed 000's reported
# T-axis drag range (extract-000 §2.4 "Calibration"): ρ(210.4 km) = 2.19e-10,
# ρ(239.5 km) = 9.33e-11 kg/m³, i.e. a scale height of 34.1 km.
RHO_REF_KGPM3 = 2.19e-10
H_REF_M = 210.4e3
SCALE_HEIGHT_M = (239.5e3 - 210.4e3) / np.log(2.19e-10 / 9.33e-11)

# Indices into the packed parameter vector shared by every kernel.
P_MU, P_RE, P_J2, P_J3, P_J4, P_J5, P_J6, P_WE, P_RHO0, P_H0, P_HS, P_CDA_M = range(12)
N_PARAMS = 12


@dataclass(frozen=True)
class ForceModelSpec:
    """Frozen onboard force-model constants.  ``cd_area_m2`` is C_d·S and
    ``mass_kg`` the nominal mass for drag (seed 000: 2.2 × 0.01 m², 3.92 kg);
    ``zonal_degree`` 1 (two-body) … 6 (J2–J6); ``drag`` on/off."""
    mu_m3ps2: float = MU_EARTH_M3PS2
    r_earth_m: float = R_EARTH_M
    j_zonal: tuple = J_ZONAL
    zonal_degree: int = 6
    omega_earth_radps: float = OMEGA_EARTH_RADPS
    rho_ref_kgpm3: float = RHO_REF_KGPM3
    h_ref_m: float = H_REF_M
    scale_height_m: float = SCALE_HEIGHT_M
    cd_area_m2: float = 2.2 * 0.01
    mass_kg: float = 3.92222
    drag: bool = True
    packed: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        p = np.zeros(N_PARAMS)
        p[P_MU] = self.mu_m3ps2
        p[P_RE] = self.r_earth_m
        for k in range(5):
            p[P_J2 + k] = self.j_zonal[k] if k + 2 <= self.zonal_degree else 0.0
        p[P_WE] = self.omega_earth_radps
        p[P_RHO0] = self.rho_ref_kgpm3 if self.drag else 0.0
        p[P_H0] = self.h_ref_m
        p[P_HS] = self.scale_height_m
        p[P_CDA_M] = self.cd_area_m2 / self.mass_kg
        p.setflags(write=False)
        object.__setattr__(self, "packed", p)


@njit(cache=True)
def gravity_accel(r, p):
    """Two-body + zonal J2–J6 acceleration [m/s²] in ECI (seed thesis 000 Eq. 14
    with Vallado's zonal terms; closed forms of extract-000 §2.2, a = −∇V)."""
    mu, R = p[P_MU], p[P_RE]
    x, y, z = r[0], r[1], r[2]
    r2 = x * x + y * y + z * z
    rn = np.sqrt(r2)
    z2 = z * z
    r3 = r2 * rn
    ax = -mu * x / r3
    ay = -mu * y / r3
    az = -mu * z / r3
    J2, J3, J4, J5, J6 = p[P_J2], p[P_J3], p[P_J4], p[P_J5], p[P_J6]
    r4 = r2 * r2
    r6 = r4 * r2
    z4 = z2 * z2
    z6 = z4 * z2
    # J2
    c = 1.5 * J2 * mu * R ** 2 / (r6 * rn)
    ax += c * x * (5.0 * z2 - r2)
    ay += c * y * (5.0 * z2 - r2)
    az += c * z * (5.0 * z2 - 3.0 * r2)
    # J3
    c = mu * R ** 3 * J3 / (r6 * r2 * rn)
    ax += 2.5 * c * x * z * (7.0 * z2 - 3.0 * r2)
    ay += 2.5 * c * y * z * (7.0 * z2 - 3.0 * r2)
    az += 0.5 * c * (3.0 * r4 - 30.0 * r2 * z2 + 35.0 * z4)
    # J4
    c = mu * R ** 4 * J4 / (r6 * r4 * rn)
    ax += 1.875 * c * x * (r4 - 14.0 * r2 * z2 + 21.0 * z4)
    ay += 1.875 * c * y * (r4 - 14.0 * r2 * z2 + 21.0 * z4)
    az += 0.625 * c * z * (15.0 * r4 - 70.0 * r2 * z2 + 63.0 * z4)
    # J5
    c = mu * R ** 5 * J5 / (r6 * r6 * rn)
    ax += 2.625 * c * x * z * (5.0 * r4 - 30.0 * r2 * z2 + 33.0 * z4)
    ay += 2.625 * c * y * z * (5.0 * r4 - 30.0 * r2 * z2 + 33.0 * z4)
    az += 0.375 * c * (-5.0 * r6 + 105.0 * r4 * z2 - 315.0 * r2 * z4 + 231.0 * z6)
    # J6
    c = mu * R ** 6 * J6 / (r6 * r6 * r2 * rn)
    ax += 0.4375 * c * x * (-5.0 * r6 + 135.0 * r4 * z2 - 495.0 * r2 * z4 + 429.0 * z6)
    ay += 0.4375 * c * y * (-5.0 * r6 + 135.0 * r4 * z2 - 495.0 * r2 * z4 + 429.0 * z6)
    az += 0.4375 * c * z * (-35.0 * r6 + 315.0 * r4 * z2 - 693.0 * r2 * z4 + 429.0 * z6)
    return np.array((ax, ay, az))


@njit(cache=True)
def gravity_potential(r, p):
    """Zonal gravitational potential V [m²/s²] (V = −μ/r [1 − Σ J_l (R/r)^l P_l(z/r)],
    seed thesis 000 Eq. 4, summed l = 2..6), so that E = ½v² + V."""
    mu, R = p[P_MU], p[P_RE]
    rn = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    s = r[2] / rn
    # Legendre polynomials P_l(s) by Bonnet's recursion
    pl_prev, pl = 1.0, s
    acc = 0.0
    for l in range(2, 7):
        pl_next = ((2.0 * l - 1.0) * s * pl - (l - 1.0) * pl_prev) / l
        pl_prev, pl = pl, pl_next
        acc += p[P_J2 + l - 2] * (R / rn) ** l * pl
    return -mu / rn * (1.0 - acc)


@njit(cache=True)
def gravity_gradient(r, p):
    """∂a/∂r of the two-body + J2 + J3 acceleration (the partials of seed thesis
    000's `riccatiV2`, extract-000 §4; J4–J6 are left out as there)."""
    mu, R = p[P_MU], p[P_RE]
    x, y, z = r[0], r[1], r[2]
    r2 = x * x + y * y + z * z
    rn = np.sqrt(r2)
    ri = 1.0 / rn
    r5i = ri ** 5
    r7i = r5i * ri * ri
    r9i = r7i * ri * ri
    r11i = r9i * ri * ri
    z2 = z * z
    G = 3.0 * mu * r5i * np.outer(r, r) - mu * ri ** 3 * np.eye(3)
    k2 = 1.5 * p[P_J2] * mu * R * R
    k3 = 2.5 * p[P_J3] * mu * R ** 3
    k3z = 0.5 * p[P_J3] * mu * R ** 3
    xs = (x, y)
    for i in range(2):
        for j in range(2):
            d = 1.0 if i == j else 0.0
            G[i, j] += k2 * ((5.0 * z2 * r7i - r5i) * d + (5.0 * r7i - 35.0 * z2 * r9i) * xs[i] * xs[j])
            G[i, j] += k3 * ((7.0 * z2 * z * r9i - 3.0 * z * r7i) * d
                             + (21.0 * z * r9i - 63.0 * z2 * z * r11i) * xs[i] * xs[j])
        gz2 = k2 * xs[i] * (15.0 * z * r7i - 35.0 * z2 * z * r9i)
        gz3 = k3 * xs[i] * (42.0 * z2 * r9i - 63.0 * z2 * z2 * r11i - 3.0 * r7i)
        G[i, 2] += gz2 + gz3
        G[2, i] += gz2 + gz3
    G[2, 2] += k2 * (30.0 * z2 * r7i - 35.0 * z2 * z2 * r9i - 3.0 * r5i)
    G[2, 2] += k3z * (-75.0 * z * r7i + 350.0 * z2 * z * r9i - 315.0 * z2 * z2 * z * r11i)
    return G


@njit(cache=True)
def density(r, p):
    """Exponential density ρ [kg/m³] at spherical altitude |r| − R_E."""
    h = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) - p[P_RE]
    return p[P_RHO0] * np.exp(-(h - p[P_H0]) / p[P_HS])


@njit(cache=True)
def drag_accel(r, v, p):
    """Cannonball drag −½ (C_d S/m) ρ |v_rel| v_rel, v_rel = v − ω⊕ × r
    (co-rotating atmosphere; seed thesis 000 Eq. 3)."""
    we = p[P_WE]
    vr = np.array((v[0] + we * r[1], v[1] - we * r[0], v[2]))
    vn = np.sqrt(vr @ vr)
    return -0.5 * p[P_CDA_M] * density(r, p) * vn * vr


@njit(cache=True)
def orbit_rhs(x, p, a_t_mps2):
    """ẋ for x = [r; v] with thrust acceleration a_t along T̂ = v/|v| (seed 000
    Eq. 14; positive a_t raises the orbit energy)."""
    r = x[0:3]
    v = x[3:6]
    a = gravity_accel(r, p) + drag_accel(r, v, p)
    a += (a_t_mps2 / np.sqrt(v @ v)) * v
    out = np.empty(6)
    out[0:3] = v
    out[3:6] = a
    return out


@njit(cache=True)
def rk4_step(x, p, a_t_mps2, dt):
    """One classical Runge–Kutta step of ``orbit_rhs`` (thrust held over dt)."""
    k1 = orbit_rhs(x, p, a_t_mps2)
    k2 = orbit_rhs(x + 0.5 * dt * k1, p, a_t_mps2)
    k3 = orbit_rhs(x + 0.5 * dt * k2, p, a_t_mps2)
    k4 = orbit_rhs(x + dt * k3, p, a_t_mps2)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True)
def specific_energy_kernel(r, v, p):
    """E = ½v² + V_zonal [m²/s²] (seed thesis 000 Eq. 4), the one implementation the
    Python wrapper and the compiled long-mission loop share (bit for bit)."""
    return 0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + gravity_potential(r, p)


def specific_energy(r_eci_m, v_eci_mps, spec: ForceModelSpec) -> float:
    """Specific mechanical energy E = ½v² + V_zonal [m²/s²] (seed thesis 000 Eq. 4)."""
    return float(specific_energy_kernel(np.asarray(r_eci_m, dtype=float), np.asarray(v_eci_mps, dtype=float),
                                        spec.packed))
