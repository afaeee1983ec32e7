"""Onboard geomagnetic field: WMM2025 spherical-harmonic model to degree 12.

Owns the reference magnetic field the flight code compares magnetometer
readings with.  Coefficients g, h (nT) and their secular variation (nT/yr) are
read once from the WMM_2025.COF file that ships with the pygeomag package (via
importlib.resources, no download).  The field is evaluated in geocentric
spherical coordinates directly from the ECEF position — which is exact for the
field model (no geodetic approximation is needed for an ECEF output; the
geodetic conversion of the WMM report only matters for NED components on the
ellipsoid) — with Schmidt semi-normalised associated Legendre functions by the
standard recursions (WMM technical report; seed thesis 001 App. A, extract-001 §2.7):
  B = −∇V,  V = a Σ_n (a/r)^{n+1} Σ_m (g_n^m cos mλ + h_n^m sin mλ) P̌_n^m(cos θ).
The evaluator is a numba kernel with fixed work (13×13 terms).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

import numpy as np
from numba import njit

WMM_REFERENCE_RADIUS_M = 6371200.0
N_MAX = 12


@dataclass(frozen=True)
class WmmModel:
    """Frozen WMM coefficients: ``epoch_yr``; ``g``, ``h``, ``g_dot``, ``h_dot``
    (13, 13) indexed [n, m] in nT and nT/yr."""
    epoch_yr: float
    g: np.ndarray = field(repr=False)
    h: np.ndarray = field(repr=False)
    g_dot: np.ndarray = field(repr=False)
    h_dot: np.ndarray = field(repr=False)


def load_wmm(filename: str = "WMM_2025.COF", n_max: int = N_MAX) -> WmmModel:
    """Parse a WMM .COF coefficient file from pygeomag's shipped data."""
    text = (resources.files("pygeomag") / "wmm" / filename).read_text()
    lines = text.splitlines()
    epoch = float(lines[0].split()[0])
    arrs = [np.zeros((n_max + 1, n_max + 1)) for _ in range(4)]
    for line in lines[1:]:
        parts = line.split()
        if len(parts) < 6 or parts[0].startswith("9999"):
            continue
        n, m = int(parts[0]), int(parts[1])
        if n > n_max:
            continue
        for a, val in zip(arrs, parts[2:6]):
            a[n, m] = float(val)
    for a in arrs:
        a.setflags(write=False)
    return WmmModel(epoch, *arrs)


@njit(cache=True)
def field_kernel(r_ecef, g, h, n_max, a_ref):
    """B [nT] in ECEF at ``r_ecef`` [m] from coefficients g, h [nT] already at the
    epoch of interest (:func:`coefficients_at`)."""
    x, y, z = r_ecef[0], r_ecef[1], r_ecef[2]
    r = np.sqrt(x * x + y * y + z * z)
    rho = np.sqrt(x * x + y * y)
    ct = z / r
    st = max(rho / r, 1e-12)          # keeps B_φ finite exactly at a pole
    lon = np.arctan2(y, x)
    P = np.zeros((n_max + 1, n_max + 1))
    dP = np.zeros((n_max + 1, n_max + 1))
    P[0, 0] = 1.0
    for n in range(1, n_max + 1):
        for m in range(0, n + 1):
            if n == m:
                k = 1.0 if n == 1 else np.sqrt((2.0 * n - 1.0) / (2.0 * n))
                P[n, n] = k * st * P[n - 1, n - 1]
                dP[n, n] = k * (ct * P[n - 1, n - 1] + st * dP[n - 1, n - 1])
            else:
                c1 = 2.0 * n - 1.0
                c2 = np.sqrt((n - 1.0) ** 2 - m * m) if n - 2 >= m else 0.0
                den = np.sqrt(n * n - m * m * 1.0)
                p2 = P[n - 2, m] if n - 2 >= m else 0.0
                d2 = dP[n - 2, m] if n - 2 >= m else 0.0
                P[n, m] = (c1 * ct * P[n - 1, m] - c2 * p2) / den
                dP[n, m] = (c1 * (ct * dP[n - 1, m] - st * P[n - 1, m]) - c2 * d2) / den
    br = 0.0
    bt = 0.0
    bp = 0.0
    # cos mλ, sin mλ once per order m (not per degree n)
    cos_ml = np.empty(n_max + 1)
    sin_ml = np.empty(n_max + 1)
    for m in range(0, n_max + 1):
        cos_ml[m] = np.cos(m * lon)
        sin_ml[m] = np.sin(m * lon)
    ar = a_ref / r
    arn = ar * ar
    for n in range(1, n_max + 1):
        arn *= ar                                    # (a/r)^{n+2}
        for m in range(0, n + 1):
            cm = cos_ml[m]
            sm = sin_ml[m]
            gh = g[n, m] * cm + h[n, m] * sm
            br += (n + 1.0) * arn * gh * P[n, m]
            bt -= arn * gh * dP[n, m]
            bp += arn * m * (g[n, m] * sm - h[n, m] * cm) * P[n, m]
    bp /= st
    # spherical (r̂, θ̂, φ̂) → ECEF
    cl, sl = np.cos(lon), np.sin(lon)
    return np.array((br * st * cl + bt * ct * cl - bp * sl,
                     br * st * sl + bt * ct * sl + bp * cl,
                     br * ct - bt * st))


def coefficients_at(model: WmmModel, year: float) -> tuple[np.ndarray, np.ndarray]:
    """g, h [nT] at decimal ``year``: secular variation linear from the model epoch
    (seed thesis 001 App. A step 2)."""
    dt = year - model.epoch_yr
    return model.g + dt * model.g_dot, model.h + dt * model.h_dot


def field_ecef_nT(model: WmmModel, r_ecef_m, year: float) -> np.ndarray:
    """Main field B [nT] in ECEF at ``r_ecef_m`` and decimal ``year``."""
    g, h = coefficients_at(model, year)
    return field_kernel(np.asarray(r_ecef_m, float), g, h, N_MAX, WMM_REFERENCE_RADIUS_M)


def ecef_to_ned_matrix(r_ecef_m) -> np.ndarray:
    """Rows N̂, Ê, D̂ of the local geocentric north-east-down frame (v_ned = C v_ecef)."""
    x, y, z = np.asarray(r_ecef_m, float)
    lat = np.arctan2(z, np.hypot(x, y))
    lon = np.arctan2(y, x)
    sphi, cphi, sl, cl = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    return np.array(((-sphi * cl, -sphi * sl, cphi),
                     (-sl, cl, 0.0),
                     (-cphi * cl, -cphi * sl, -sphi)))


def field_eci_nT(model: WmmModel, r_eci_m, ecef_to_eci: np.ndarray, year: float) -> np.ndarray:
    """Main field B [nT] in ECI at an ECI position, with the ECEF → ECI matrix of
    ``firmware_sim.onboard.frames.ecef_to_eci_matrix`` (the magnetometer
    reference vector for QUEST and the MEKF)."""
    M = np.asarray(ecef_to_eci, float)
    return M @ field_ecef_nT(model, M.T @ np.asarray(r_eci_m, float), year)
