"""Earth gravity of the truth plant: point mass, zonal J2..Jn, full spherical harmonics, gravity-gradient torque.

This module owns the gravitational acceleration and potential of the Earth and the
gravity-gradient torque on the spacecraft. Three models, one per fidelity need:
the point mass; the zonal model of seed thesis 000 (J2..J6, axisymmetric, so it may
be evaluated in GCRF under the seeds' assumption that the GCRF z axis is the pole,
and it conserves the specific energy of seed 000 Eq. 4 exactly); and the full
fully-normalised spherical-harmonic field (JGM-3 to degree and order 20, shipped
in ``data/``), which must be evaluated in the Earth-fixed frame (ITRF): tesseral
terms evaluated in an inertial frame would not rotate with the Earth and cause
secular errors. The per-stage kernels (``*_kernel``) are ``numba.njit(cache=True)``
functions of float64 scalars and arrays only, so the plant can call them from a
numba ``cfunc`` inside MuJoCo's passive-force callback; the plain-named functions
are numpy conveniences around them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numba as nb
import numpy as np

from plant.constants import GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M

DATA_DIR = Path(__file__).resolve().parent / "data"
JGM3_FILE = DATA_DIR / "JGM3_deg20.txt"


# --- point mass ---------------------------------------------------------------------------

def accel_pointmass(r_m: np.ndarray, mu: float = GM_EARTH_M3PS2) -> np.ndarray:
    """Two-body acceleration -mu r / |r|^3 [m/s^2]; r (..., 3) in any Earth-centred frame."""
    r = np.asarray(r_m, dtype=float)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    return -mu * r / rn**3


# --- zonal harmonics (seed thesis 000, Eqs. 1-2 and 4) -------------------------------------

@nb.njit(cache=True)
def accel_zonal_kernel(x: float, y: float, z: float, mu: float, r_eq: float,
                       j: np.ndarray, out: np.ndarray) -> None:
    """Point mass + zonal J2..Jn acceleration [m/s^2] into out[0:3].

    Kernel signature: (x, y, z float64 [m], mu float64 [m^3/s^2], r_eq float64 [m],
    j float64[n+1] with j[k] = J_k (j[0], j[1] ignored), out float64[3]) -> None.
    Frame: any frame whose z axis is the Earth's pole (ITRF, or GCRF under the
    seeds' assumption). From U = (mu/r)[1 - sum_n J_n (R/r)^n P_n(s)], s = z/r
    (seed thesis 000 Eq. 4), a = grad U gives per degree
        a_n = mu J_n (R/r)^n / r^2 [P'_{n+1}(s) r_hat - P'_n(s) z_hat]
    (using (n+1) P_n + s P'_n = P'_{n+1}), which reproduces the J2..J6 closed
    forms of seed extract 000 §2.2 (Vallado 4th ed. §8.7). Legendre recursions:
    (n+1) P_{n+1} = (2n+1) s P_n - n P_{n-1};  P'_{n+1} = (n+1) P_n + s P'_n.
    """
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    inv_r = 1.0 / r
    s = z * inv_r
    ux = x * inv_r
    uy = y * inv_r
    uz = s
    mu_r2 = mu / r2
    rho = r_eq * inv_r
    n_max = j.shape[0] - 1
    # a_radial collects the coefficient of r_hat, a_pole that of z_hat
    a_radial = -1.0
    a_pole = 0.0
    p_nm1 = 1.0        # P_0
    p_n = s            # P_1
    dp_n = 1.0         # P'_1
    rho_n = rho        # (R/r)^1
    for n in range(1, n_max + 1):
        # advance to P_{n+1}, P'_{n+1}
        p_np1 = ((2.0 * n + 1.0) * s * p_n - n * p_nm1) / (n + 1.0)
        dp_np1 = (n + 1.0) * p_n + s * dp_n
        if n >= 2:
            jn = j[n]
            a_radial += jn * rho_n * dp_np1
            a_pole -= jn * rho_n * dp_n
        p_nm1 = p_n
        p_n = p_np1
        dp_n = dp_np1
        rho_n *= rho
    out[0] = mu_r2 * a_radial * ux
    out[1] = mu_r2 * a_radial * uy
    out[2] = mu_r2 * (a_radial * uz + a_pole)


@nb.njit(cache=True)
def potential_zonal_kernel(x: float, y: float, z: float, mu: float, r_eq: float,
                           j: np.ndarray) -> float:
    """Gravitational potential U = (mu/r)[1 - sum_n J_n (R/r)^n P_n(z/r)] [m^2/s^2].

    Kernel signature: (x, y, z, mu, r_eq float64, j float64[n+1]) -> float64.
    Sign: U > 0, a = +grad U; seed thesis 000 Eq. 4 writes the energy E = v^2/2 - U.
    """
    r = math.sqrt(x * x + y * y + z * z)
    s = z / r
    rho = r_eq / r
    n_max = j.shape[0] - 1
    total = 1.0
    p_nm1 = 1.0
    p_n = s
    rho_n = rho
    for n in range(1, n_max + 1):
        if n >= 2:
            total -= j[n] * rho_n * p_n
        p_np1 = ((2.0 * n + 1.0) * s * p_n - n * p_nm1) / (n + 1.0)
        p_nm1 = p_n
        p_n = p_np1
        rho_n *= rho
    return mu / r * total


@nb.njit(cache=True)
def _accel_zonal_many(r: np.ndarray, mu: float, r_eq: float, j: np.ndarray, out: np.ndarray) -> None:
    for i in range(r.shape[0]):
        accel_zonal_kernel(r[i, 0], r[i, 1], r[i, 2], mu, r_eq, j, out[i])


@nb.njit(cache=True)
def _potential_zonal_many(r: np.ndarray, mu: float, r_eq: float, j: np.ndarray, out: np.ndarray) -> None:
    for i in range(r.shape[0]):
        out[i] = potential_zonal_kernel(r[i, 0], r[i, 1], r[i, 2], mu, r_eq, j)


@nb.njit(cache=True)
def specific_energy_zonal_kernel(x: np.ndarray, mu: float, r_eq: float, j: np.ndarray) -> float:
    """E = v²/2 − U of a state x = [r, v] (seed thesis 000 Eq. 4), compiled: the run's
    end-on-target-energy check calls it from the Python tick and from express ticks."""
    return 0.5 * (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]) - potential_zonal_kernel(x[0], x[1], x[2], mu, r_eq, j)


def accel_zonal(r_m: np.ndarray, mu: float = GM_EARTH_M3PS2, r_eq: float = R_EQ_EGM96_M,
                j: np.ndarray = J_ZONAL_EGM96) -> np.ndarray:
    """Point mass + zonal acceleration [m/s^2] at r (3,) or (N, 3); see ``accel_zonal_kernel``."""
    r = np.ascontiguousarray(r_m, dtype=float)
    flat = r.reshape(-1, 3)
    out = np.empty_like(flat)
    _accel_zonal_many(flat, mu, r_eq, np.ascontiguousarray(j, dtype=float), out)
    return out.reshape(r.shape)


def potential_zonal(r_m: np.ndarray, mu: float = GM_EARTH_M3PS2, r_eq: float = R_EQ_EGM96_M,
                    j: np.ndarray = J_ZONAL_EGM96) -> np.ndarray | float:
    """Potential U [m^2/s^2] at r (3,) or (N, 3); see ``potential_zonal_kernel``."""
    r = np.ascontiguousarray(r_m, dtype=float)
    flat = r.reshape(-1, 3)
    u = np.empty(flat.shape[0])
    _potential_zonal_many(flat, mu, r_eq, np.ascontiguousarray(j, dtype=float), u)
    return float(u[0]) if r.ndim == 1 else u.reshape(r.shape[:-1])


def specific_energy_zonal(r_m: np.ndarray, v_mps: np.ndarray, mu: float = GM_EARTH_M3PS2,
                          r_eq: float = R_EQ_EGM96_M, j: np.ndarray = J_ZONAL_EGM96):
    """Specific mechanical energy E = v^2/2 - U [m^2/s^2] (seed thesis 000, Eq. 4).

    v is the inertial velocity; conserved under zonal-only gravity.
    """
    v = np.asarray(v_mps, dtype=float)
    return 0.5 * np.sum(v * v, axis=-1) - potential_zonal(r_m, mu, r_eq, j)


# --- full spherical harmonics (Earth-fixed) ------------------------------------------------

def normalisation_factor(n: int, m: int) -> float:
    """N_nm with C_nm = N_nm Cbar_nm (Montenbruck & Gill 2000, eq. 3.14; Kaula 1966)."""
    delta = 1 if m == 0 else 0
    return math.sqrt((2 - delta) * (2 * n + 1) * math.factorial(n - m) / math.factorial(n + m))


@dataclass(frozen=True)
class GravityFieldSH:
    """A spherical-harmonic gravity field (frozen spec).

    ``c_bar``, ``s_bar``: fully normalised coefficients, (n_max+1, n_max+1), [n, m];
    ``c``, ``s``: the same unnormalised (C_nm = N_nm Cbar_nm), what the kernel uses.
    C00 = 1 is included (so the kernel returns the full acceleration, point mass
    included); degree-1 terms are zero (origin at the centre of mass).
    """

    name: str
    mu: float
    r_eq: float
    n_max: int
    c_bar: np.ndarray
    s_bar: np.ndarray
    c: np.ndarray
    s: np.ndarray

    @classmethod
    def from_normalised(cls, name: str, mu: float, r_eq: float,
                        c_bar: np.ndarray, s_bar: np.ndarray) -> "GravityFieldSH":
        n_max = c_bar.shape[0] - 1
        if n_max > 60:
            # the unnormalised Cunningham recursion overflows/underflows beyond ~85
            raise ValueError("GravityFieldSH supports degree <= 60")
        scale = np.zeros_like(c_bar)
        for n in range(n_max + 1):
            for m in range(n + 1):
                scale[n, m] = normalisation_factor(n, m)
        c_bar = np.array(c_bar, dtype=float)
        s_bar = np.array(s_bar, dtype=float)
        c = c_bar * scale
        s = s_bar * scale
        for a in (c_bar, s_bar, c, s):
            a.flags.writeable = False
        return cls(name, float(mu), float(r_eq), int(n_max), c_bar, s_bar, c, s)

    def truncated(self, n_max: int) -> "GravityFieldSH":
        """The same field cut to degree and order ``n_max``."""
        k = n_max + 1
        return GravityFieldSH.from_normalised(f"{self.name} {n_max}x{n_max}", self.mu, self.r_eq,
                                              self.c_bar[:k, :k], self.s_bar[:k, :k])


_FLOAT_RE = re.compile(r"[-+]?\d+\.\d*(?:[eEdD][-+]?\d+)?")


def load_jgm3(n_max: int = 20) -> GravityFieldSH:
    """JGM-3 to degree and order ``n_max`` (<= 20) from the shipped file (data/README.md)."""
    if not 2 <= n_max <= 20:
        raise ValueError("the shipped JGM-3 file holds degrees 2..20")
    c_bar = np.zeros((n_max + 1, n_max + 1))
    s_bar = np.zeros((n_max + 1, n_max + 1))
    c_bar[0, 0] = 1.0
    for line in JGM3_FILE.read_text().splitlines():
        if not line.startswith("RECOEF"):
            continue
        n_txt, m_txt, rest = line[len("RECOEF"):].split(None, 2)
        n, m = int(n_txt), int(m_txt)
        # the fixed columns may run a negative S into C: split on the number pattern
        vals = [float(v.replace("D", "e").replace("d", "e")) for v in _FLOAT_RE.findall(rest)]
        if n > n_max:
            continue
        c_bar[n, m] = vals[0]
        s_bar[n, m] = vals[1] if len(vals) > 1 else 0.0
    return GravityFieldSH.from_normalised(f"JGM-3 {n_max}x{n_max}", GM_EARTH_M3PS2, R_EQ_EGM96_M,
                                          c_bar, s_bar)


@nb.njit(cache=True)
def _vw_recursion(x: float, y: float, z: float, r_eq: float, n_top: int,
                  v: np.ndarray, w: np.ndarray) -> None:
    # Montenbruck & Gill (2000), eqs. 3.29-3.31 (Cunningham 1970):
    # V_nm + i W_nm = (R/r)^(n+1) P_nm(sin phi) e^(i m lambda), no Condon-Shortley phase.
    r2 = x * x + y * y + z * z
    rho = r_eq / r2
    x0 = x * rho
    y0 = y * rho
    z0 = z * rho
    rr = r_eq * rho            # R^2 / r^2
    v[0, 0] = r_eq / math.sqrt(r2)
    w[0, 0] = 0.0
    for m in range(n_top + 1):
        if m > 0:
            # sectorial, eq. 3.30
            f = 2.0 * m - 1.0
            v[m, m] = f * (x0 * v[m - 1, m - 1] - y0 * w[m - 1, m - 1])
            w[m, m] = f * (x0 * w[m - 1, m - 1] + y0 * v[m - 1, m - 1])
        if m + 1 <= n_top:
            # first step off the diagonal (V_{m-1,m} = 0), eq. 3.31
            f = 2.0 * m + 1.0
            v[m + 1, m] = f * z0 * v[m, m]
            w[m + 1, m] = f * z0 * w[m, m]
        for n in range(m + 2, n_top + 1):
            f1 = (2.0 * n - 1.0) / (n - m)
            f2 = (n + m - 1.0) / (n - m)
            v[n, m] = f1 * z0 * v[n - 1, m] - f2 * rr * v[n - 2, m]
            w[n, m] = f1 * z0 * w[n - 1, m] - f2 * rr * w[n - 2, m]


@nb.njit(cache=True)
def accel_sh_kernel(x: float, y: float, z: float, mu: float, r_eq: float,
                    c: np.ndarray, s: np.ndarray, n_max: int, out: np.ndarray) -> None:
    """Full spherical-harmonic acceleration [m/s^2] in ITRF into out[0:3].

    Kernel signature: (x, y, z float64 [m, ITRF], mu float64, r_eq float64,
    c float64[N+1, N+1], s float64[N+1, N+1] UNnormalised (``GravityFieldSH.c/.s``),
    n_max int64 <= N, out float64[3]) -> None. Includes the point-mass term (C00).
    Montenbruck & Gill (2000), eq. 3.33, with the V/W recursion of eqs. 3.29-3.31;
    non-singular at the poles.
    """
    n_top = n_max + 1
    v = np.empty((n_top + 1, n_top + 1))
    w = np.empty((n_top + 1, n_top + 1))
    _vw_recursion(x, y, z, r_eq, n_top, v, w)
    ax = 0.0
    ay = 0.0
    az = 0.0
    # sum from the smallest terms up (high degree first) for accuracy
    for m in range(n_max, -1, -1):
        for n in range(n_max, m - 1, -1):
            cnm = c[n, m]
            snm = s[n, m]
            if m == 0:
                ax -= cnm * v[n + 1, 1]
                ay -= cnm * w[n + 1, 1]
            else:
                fac = (n - m + 1.0) * (n - m + 2.0)
                ax += 0.5 * ((-cnm * v[n + 1, m + 1] - snm * w[n + 1, m + 1])
                             + fac * (cnm * v[n + 1, m - 1] + snm * w[n + 1, m - 1]))
                ay += 0.5 * ((-cnm * w[n + 1, m + 1] + snm * v[n + 1, m + 1])
                             + fac * (-cnm * w[n + 1, m - 1] + snm * v[n + 1, m - 1]))
            az += (n - m + 1.0) * (-cnm * v[n + 1, m] - snm * w[n + 1, m])
    k = mu / (r_eq * r_eq)
    out[0] = k * ax
    out[1] = k * ay
    out[2] = k * az


@nb.njit(cache=True)
def potential_sh_kernel(x: float, y: float, z: float, mu: float, r_eq: float,
                        c: np.ndarray, s: np.ndarray, n_max: int) -> float:
    """Potential U = (mu/R) sum C_nm V_nm + S_nm W_nm [m^2/s^2] (M&G eq. 3.28), ITRF.

    Kernel signature: (x, y, z, mu, r_eq float64, c, s float64[N+1, N+1]
    unnormalised, n_max int64) -> float64.
    """
    v = np.empty((n_max + 1, n_max + 1))
    w = np.empty((n_max + 1, n_max + 1))
    _vw_recursion(x, y, z, r_eq, n_max, v, w)
    u = 0.0
    for m in range(n_max, -1, -1):
        for n in range(n_max, m - 1, -1):
            u += c[n, m] * v[n, m] + s[n, m] * w[n, m]
    return mu / r_eq * u


@nb.njit(cache=True)
def potential_model_kernel(model: int, r: np.ndarray, pole: np.ndarray, era: float, mu: float, r_eq: float,
                           j: np.ndarray, c: np.ndarray, s: np.ndarray, n_sh: int) -> float:
    """Potential U [m^2/s^2] at GCRF r of the Earth model the plant integrates.

    Kernel signature: (model int (0 point mass, 1 zonal, 2 spherical harmonics), r
    float64[3] GCRF, pole float64[9] the GCRF -> pole-frame matrix row-major (CIRS, or
    the identity for zonal terms about GCRF z), era float64 the Earth rotation angle
    (SH only), mu, r_eq float64, j float64[n+1] (zonal), c, s float64[N+1, N+1] and
    n_sh int64 (SH)) -> float64. The frames are those of plant.forces.gravity_eci.
    """
    if model == 0:
        return mu / math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    rp0 = pole[0] * r[0] + pole[1] * r[1] + pole[2] * r[2]
    rp1 = pole[3] * r[0] + pole[4] * r[1] + pole[5] * r[2]
    rp2 = pole[6] * r[0] + pole[7] * r[1] + pole[8] * r[2]
    if model == 1:
        return potential_zonal_kernel(rp0, rp1, rp2, mu, r_eq, j)
    ce = math.cos(era); se = math.sin(era)
    return potential_sh_kernel(ce * rp0 + se * rp1, -se * rp0 + ce * rp1, rp2, mu, r_eq, c, s, n_sh)


@nb.njit(cache=True)
def accel_sh_gcrf_kernel(r_gcrf: np.ndarray, r_itrf_gcrf: np.ndarray, mu: float, r_eq: float,
                         c: np.ndarray, s: np.ndarray, n_max: int, out: np.ndarray) -> None:
    """Spherical-harmonic acceleration for a GCRF position, returned in GCRF.

    Kernel signature: (r_gcrf float64[3], r_itrf_gcrf float64[3,3], mu, r_eq float64,
    c, s float64[N+1,N+1] unnormalised, n_max int64, out float64[3]) -> None.
    Rotates r into ITRF with R (``plant.environment.frames``), evaluates there, and
    rotates the acceleration back with R^T: the field is evaluated Earth-fixed.
    """
    xe = r_itrf_gcrf[0, 0] * r_gcrf[0] + r_itrf_gcrf[0, 1] * r_gcrf[1] + r_itrf_gcrf[0, 2] * r_gcrf[2]
    ye = r_itrf_gcrf[1, 0] * r_gcrf[0] + r_itrf_gcrf[1, 1] * r_gcrf[1] + r_itrf_gcrf[1, 2] * r_gcrf[2]
    ze = r_itrf_gcrf[2, 0] * r_gcrf[0] + r_itrf_gcrf[2, 1] * r_gcrf[1] + r_itrf_gcrf[2, 2] * r_gcrf[2]
    a_e = np.empty(3)
    accel_sh_kernel(xe, ye, ze, mu, r_eq, c, s, n_max, a_e)
    for i in range(3):
        out[i] = r_itrf_gcrf[0, i] * a_e[0] + r_itrf_gcrf[1, i] * a_e[1] + r_itrf_gcrf[2, i] * a_e[2]


@nb.njit(cache=True)
def _accel_sh_many(r: np.ndarray, mu: float, r_eq: float, c: np.ndarray, s: np.ndarray,
                   n_max: int, out: np.ndarray) -> None:
    for i in range(r.shape[0]):
        accel_sh_kernel(r[i, 0], r[i, 1], r[i, 2], mu, r_eq, c, s, n_max, out[i])


def accel_sh(r_itrf_m: np.ndarray, field: GravityFieldSH, n_max: int | None = None) -> np.ndarray:
    """Spherical-harmonic acceleration [m/s^2, ITRF] at ITRF position(s) (3,) or (N, 3)."""
    nm = field.n_max if n_max is None else int(n_max)
    if nm > field.n_max:
        raise ValueError("n_max above the field's degree")
    r = np.ascontiguousarray(r_itrf_m, dtype=float)
    flat = r.reshape(-1, 3)
    out = np.empty_like(flat)
    _accel_sh_many(flat, field.mu, field.r_eq, field.c, field.s, nm, out)
    return out.reshape(r.shape)


def potential_sh(r_itrf_m: np.ndarray, field: GravityFieldSH, n_max: int | None = None):
    """Spherical-harmonic potential U [m^2/s^2] at ITRF position(s) (3,) or (N, 3)."""
    nm = field.n_max if n_max is None else int(n_max)
    r = np.asarray(r_itrf_m, dtype=float)
    flat = r.reshape(-1, 3)
    u = np.array([potential_sh_kernel(p[0], p[1], p[2], field.mu, field.r_eq, field.c, field.s, nm)
                  for p in flat])
    return float(u[0]) if r.ndim == 1 else u.reshape(r.shape[:-1])


def accel_sh_gcrf(r_gcrf_m: np.ndarray, r_itrf_gcrf: np.ndarray, field: GravityFieldSH,
                  n_max: int | None = None) -> np.ndarray:
    """Spherical-harmonic acceleration [m/s^2, GCRF] at a GCRF position, field evaluated in ITRF."""
    r_itrf = np.asarray(r_gcrf_m, dtype=float) @ r_itrf_gcrf.T
    return accel_sh(r_itrf, field, n_max) @ r_itrf_gcrf


# --- gravity-gradient torque ---------------------------------------------------------------

@nb.njit(cache=True)
def gravity_gradient_torque_kernel(r_body: np.ndarray, inertia_body: np.ndarray, mu: float,
                                   out: np.ndarray) -> None:
    """Gravity-gradient torque [N m, body] into out[0:3]: 3 mu / r^3 r_hat x (I r_hat).

    Kernel signature: (r_body float64[3] [m], inertia_body float64[3,3] [kg m^2],
    mu float64, out float64[3]) -> None. ``r_body`` is the spacecraft's position from
    the Earth's centre, in body axes (Markley & Crassidis 2014, eq. 3.155; Wie 2008
    eq. 6.36).
    """
    r = math.sqrt(r_body[0] ** 2 + r_body[1] ** 2 + r_body[2] ** 2)
    ux = r_body[0] / r
    uy = r_body[1] / r
    uz = r_body[2] / r
    ix = inertia_body[0, 0] * ux + inertia_body[0, 1] * uy + inertia_body[0, 2] * uz
    iy = inertia_body[1, 0] * ux + inertia_body[1, 1] * uy + inertia_body[1, 2] * uz
    iz = inertia_body[2, 0] * ux + inertia_body[2, 1] * uy + inertia_body[2, 2] * uz
    k = 3.0 * mu / (r * r * r)
    out[0] = k * (uy * iz - uz * iy)
    out[1] = k * (uz * ix - ux * iz)
    out[2] = k * (ux * iy - uy * ix)


def gravity_gradient_torque(r_body_m: np.ndarray, inertia_body_kgm2: np.ndarray,
                            mu: float = GM_EARTH_M3PS2) -> np.ndarray:
    """Gravity-gradient torque [N m, body]; r_body_m = position from Earth's centre in body axes."""
    out = np.empty(3)
    gravity_gradient_torque_kernel(np.ascontiguousarray(r_body_m, dtype=float),
                                   np.ascontiguousarray(inertia_body_kgm2, dtype=float), mu, out)
    return out
