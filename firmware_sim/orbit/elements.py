"""Classical orbital elements ↔ Cartesian state (Vallado 4th ed., Algorithms
9–10, `rv2coe` / `coe2rv`), osculating, for manoeuvre planning and thrust
determination.  Owns the element set a, e, i, Ω, ω, ν and the argument of
latitude θ = ω + ν (used directly, so it stays defined for near-circular orbits).
Angles in rad, distances in m.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from firmware_sim.orbit.models import MU_EARTH_M3PS2


class Elements(NamedTuple):
    a_m: float
    e: float
    i_rad: float
    raan_rad: float
    argp_rad: float
    nu_rad: float
    u_rad: float          # argument of latitude θ = ω + ν
    h_m2ps: float         # specific angular momentum magnitude
    r_m: float


def rv_to_elements(r_eci_m, v_eci_mps, mu=MU_EARTH_M3PS2) -> Elements:
    """Osculating elements of an ECI state (Vallado 4th ed., Alg. 9)."""
    r = np.asarray(r_eci_m, float)
    v = np.asarray(v_eci_mps, float)
    rn = np.linalg.norm(r)
    hv = np.cross(r, v)
    h = np.linalg.norm(hv)
    nv = np.array((-hv[1], hv[0], 0.0))                 # node vector k × h
    nn = np.linalg.norm(nv)
    ev = ((v @ v - mu / rn) * r - (r @ v) * v) / mu
    e = np.linalg.norm(ev)
    energy = 0.5 * (v @ v) - mu / rn
    a = -mu / (2.0 * energy)
    i = np.arccos(np.clip(hv[2] / h, -1.0, 1.0))
    raan = np.arctan2(nv[1], nv[0]) % (2 * np.pi)
    # argument of latitude from the node line, robust for e → 0
    u = np.arctan2((r @ np.cross(hv / h, nv / nn)), r @ (nv / nn)) % (2 * np.pi)
    nu = np.arctan2(np.cross(ev, r) @ hv / h, ev @ r) % (2 * np.pi) if e > 1e-12 else u
    argp = (u - nu) % (2 * np.pi)
    return Elements(a, e, i, raan, argp, nu, u, h, rn)


def elements_to_rv(a_m, e, i_rad, raan_rad, argp_rad, nu_rad, mu=MU_EARTH_M3PS2):
    """ECI r [m], v [m/s] from classical elements (Vallado 4th ed., Alg. 10)."""
    p = a_m * (1.0 - e * e)
    rpf = p / (1.0 + e * np.cos(nu_rad)) * np.array((np.cos(nu_rad), np.sin(nu_rad), 0.0))
    vpf = np.sqrt(mu / p) * np.array((-np.sin(nu_rad), e + np.cos(nu_rad), 0.0))
    cO, sO, ci, si, cw, sw = (np.cos(raan_rad), np.sin(raan_rad), np.cos(i_rad),
                              np.sin(i_rad), np.cos(argp_rad), np.sin(argp_rad))
    Q = np.array(((cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si),
                  (sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si),
                  (sw * si, cw * si, ci)))
    return Q @ rpf, Q @ vpf
