"""TRIAD: the deterministic two-vector attitude (Black 1964; Markley & Crassidis
2014, §5.2.1).  Owns the fallback attitude solution used when QUEST has fewer
than two usable observations of distinct directions, and the construction of
target attitudes from two direction pairs (pointing modes).  The first pair is
matched exactly, the second only in the plane it spans with the first.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from firmware_sim.mathutil import dcm_to_quat


@njit(cache=True)
def _frame(u, v):
    t1 = u / np.sqrt(u @ u)
    c = np.cross(u, v)
    t2 = c / np.sqrt(c @ c)
    m = np.empty((3, 3))
    m[:, 0] = t1
    m[:, 1] = t2
    m[:, 2] = np.cross(t1, t2)
    return m


@njit(cache=True)
def _parallel(u, v):
    c = np.cross(u, v)
    return np.sqrt(c @ c) < 1e-9 * np.sqrt(u @ u) * np.sqrt(v @ v)


@njit(cache=True)
def triad_kernel(b1, r1, b2, r2):
    """q_ib with C_ib b1 = r1 exactly and b2 → r2 in the (r1, r2) plane; the
    flag is False when either pair is parallel (no unique attitude)."""
    if _parallel(b1, b2) or _parallel(r1, r2):
        return np.array((1.0, 0.0, 0.0, 0.0)), False
    return dcm_to_quat(_frame(r1, r2) @ _frame(b1, b2).T), True


def triad(b1_body, r1_ref, b2_body, r2_ref):
    """q_ib (body → ECI, [w,x,y,z]) from two direction pairs; pair 1 exact.
    Raises ValueError when either pair is parallel (no unique attitude)."""
    q, ok = triad_kernel(*(np.asarray(v, dtype=float) for v in (b1_body, r1_ref, b2_body, r2_ref)))
    if not ok:
        raise ValueError("TRIAD needs two non-parallel directions")
    return q
