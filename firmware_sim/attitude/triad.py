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
def _triad_dcm(b1, r1, b2, r2):
    """C_ib with C_ib b1 = r1 exactly and b2 → r2 in the (r1, r2) plane."""
    def frame(u, v):
        t1 = u / np.sqrt(u @ u)
        c = np.cross(u, v)
        t2 = c / np.sqrt(c @ c)
        t3 = np.cross(t1, t2)
        m = np.empty((3, 3))
        m[:, 0] = t1
        m[:, 1] = t2
        m[:, 2] = t3
        return m
    Mb = frame(b1, b2)
    Mr = frame(r1, r2)
    return Mr @ Mb.T


def triad(b1_body, r1_ref, b2_body, r2_ref):
    """q_ib (body → ECI, [w,x,y,z]) from two direction pairs; pair 1 exact.
    Raises ValueError when either pair is parallel (no unique attitude)."""
    b1, r1, b2, r2 = (np.asarray(v, dtype=float) for v in (b1_body, r1_ref, b2_body, r2_ref))
    for u, v in ((b1, b2), (r1, r2)):
        if np.linalg.norm(np.cross(u, v)) < 1e-9 * np.linalg.norm(u) * np.linalg.norm(v):
            raise ValueError("TRIAD needs two non-parallel directions")
    return dcm_to_quat(_triad_dcm(b1, r1, b2, r2))
