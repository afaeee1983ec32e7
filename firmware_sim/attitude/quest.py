"""QUEST attitude determination from weighted unit-vector pairs (Shuster & Oh 1981).

Owns the single-epoch attitude solution of the flight code: given unit vectors
measured in the body frame ``b_body`` (n, 3), the same directions in ECI
``r_ref`` (n, 3) and weights ``a_i ∝ 1/σ_i²``, it returns the quaternion ``q_ib``
(body → ECI, Hamilton scalar first) that minimises Wahba's loss, the loss value
and the QUEST covariance of the body-frame attitude error.  The largest
eigenvalue of Davenport's K matrix is found by Newton–Raphson on the
characteristic equation starting from Σa_i; the near-180° singularity of the
Gibbs-vector solution is avoided by the method of sequential rotations.  The
numerical core is a numba kernel with a fixed iteration bound, so the work per
call is bounded and the result bit-reproducible.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from firmware_sim.mathutil import quat_mul

# Newton–Raphson on ψ(λ) converges quadratically from λ0 = Σa_i; five steps
# already reach machine precision for any physical noise level (Shuster & Oh
# 1981).  The bound keeps the work per call fixed.
_NEWTON_MAX_ITER = 20
# If the scalar part of the solution falls below this, the Gibbs vector is
# ill-conditioned and the reference frame is rotated by 180° (the method of
# sequential rotations, Shuster & Oh 1981).
_SEQ_ROT_THRESHOLD = 0.3


class QuestResult(NamedTuple):
    """QUEST output. ``q_ib``: body → ECI quaternion [w,x,y,z]; ``loss``: Wahba's
    loss ½Σa_i|b_i − A r_i|² = Σa_i − λ_max; ``cov_rad2``: 3×3 covariance of the
    body-frame attitude error δθ (q_true = q ⊗ δq(δθ)), in rad² when the weights
    are 1/σ_i² in 1/rad²; ``lambda_max``: largest eigenvalue of K."""
    q_ib: np.ndarray
    loss: float
    cov_rad2: np.ndarray
    lambda_max: float


@njit(cache=True)
def _quest_in_frame(b, r, a):
    """QUEST quaternion (Shuster scalar-last [q1:3, q4], A r = b) for one
    reference frame, and λ_max (Shuster & Oh 1981; seed thesis 001 Eqs. 4.14–4.25)."""
    B = np.zeros((3, 3))
    z = np.zeros(3)
    lam0 = 0.0
    for i in range(b.shape[0]):
        B += a[i] * np.outer(b[i], r[i])              # attitude profile matrix
        z += a[i] * np.cross(b[i], r[i])
        lam0 += a[i]
    S = B + B.T
    sigma = np.trace(B)
    # adj S and the invariants of the characteristic equation (seed thesis 001 Eq. 4.25)
    adjS = np.empty((3, 3))
    adjS[0, 0] = S[1, 1] * S[2, 2] - S[1, 2] * S[2, 1]
    adjS[0, 1] = S[0, 2] * S[2, 1] - S[0, 1] * S[2, 2]
    adjS[0, 2] = S[0, 1] * S[1, 2] - S[0, 2] * S[1, 1]
    adjS[1, 0] = S[1, 2] * S[2, 0] - S[1, 0] * S[2, 2]
    adjS[1, 1] = S[0, 0] * S[2, 2] - S[0, 2] * S[2, 0]
    adjS[1, 2] = S[0, 2] * S[1, 0] - S[0, 0] * S[1, 2]
    adjS[2, 0] = S[1, 0] * S[2, 1] - S[1, 1] * S[2, 0]
    adjS[2, 1] = S[0, 1] * S[2, 0] - S[0, 0] * S[2, 1]
    adjS[2, 2] = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    kappa = np.trace(adjS)
    delta = np.linalg.det(S)
    Sz = S @ z
    a_c = sigma * sigma - kappa
    b_c = sigma * sigma + z @ z
    c_c = delta + z @ Sz
    d_c = z @ (S @ Sz)
    # ψ(λ) = (λ² − a)(λ² − b) − c(λ − σ) − d  (seed thesis 001 Eq. 4.25)
    lam = lam0
    for _ in range(_NEWTON_MAX_ITER):
        l2 = lam * lam
        psi = (l2 - a_c) * (l2 - b_c) - c_c * (lam - sigma) - d_c
        dpsi = 2.0 * lam * (2.0 * l2 - a_c - b_c) - c_c
        step = psi / dpsi
        lam -= step
        if abs(step) <= 1e-15 * lam0:
            break
    # q = α [adj(ρI − S) z ; det(ρI − S)], ρ = λ + σ (seed thesis 001 Eqs. 4.14–4.25)
    rho = lam + sigma
    M = rho * np.eye(3) - S
    adjM = np.empty((3, 3))
    adjM[0, 0] = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    adjM[0, 1] = M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2]
    adjM[0, 2] = M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]
    adjM[1, 0] = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    adjM[1, 1] = M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]
    adjM[1, 2] = M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]
    adjM[2, 0] = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    adjM[2, 1] = M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1]
    adjM[2, 2] = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    x = adjM @ z
    gamma = M[0, 0] * adjM[0, 0] + M[0, 1] * adjM[1, 0] + M[0, 2] * adjM[2, 0]
    q = np.array((x[0], x[1], x[2], gamma))
    n = np.sqrt(q @ q)
    # |[adj(M) z, det M]| scales as λ³; a much smaller value means both parts
    # are round-off (rotation within round-off of 180°), so the direction is
    # meaningless and flagged with q = 0.
    if n > 1e-10 * lam0 * lam0 * lam0:
        q = q / n
    else:
        q = np.zeros(4)
    return q, lam, lam0


@njit(cache=True)
def _quest_kernel(b, r, a):
    """Sequential-rotation wrapper: returns Hamilton q_ib [w,x,y,z] and λ_max."""
    q, lam, lam0 = _quest_in_frame(b, r, a)
    if abs(q[3]) < _SEQ_ROT_THRESHOLD:
        # Rotate the reference frame by 180° about each axis k in turn and keep
        # the solution whose scalar part is largest: a rotation close to 180°
        # about any axis becomes a well-conditioned one in at least one of the
        # three rotated frames (trying all three also covers the exactly
        # degenerate case where the first solution vanishes).
        best = -1.0
        for k in range(3):
            r2 = r.copy()
            for j in range(3):
                if j != k:
                    r2[:, j] = -r[:, j]
            q2, lam2, lam02 = _quest_in_frame(b, r2, a)
            if abs(q2[3]) > best:
                best = abs(q2[3])
                # b = A' r' = A' R_k r, so A = A' R_k and C_ib = Aᵀ = R_k A'ᵀ:
                # in Hamilton form q_ib = [0, e_k] ⊗ q'_ib.
                e_k = np.zeros(4)
                e_k[k + 1] = 1.0
                qh = quat_mul(e_k, np.array((q2[3], q2[0], q2[1], q2[2])))
                q = np.array((qh[1], qh[2], qh[3], qh[0]))
                lam = lam2
    # Shuster's scalar-last q with A(q) r = b equals the Hamilton q_ib whose
    # rotation matrix is Aᵀ (body → inertial); only the ordering changes.
    out = np.array((q[3], q[0], q[1], q[2]))
    if out[0] < 0.0:
        out = -out
    return out, lam, lam0


@njit(cache=True)
def _quest_cov(b, a):
    """QUEST covariance P_θθ = (Σ a_i (I − b_i b_iᵀ))⁻¹ in the body frame
    (Shuster & Oh 1981, the QUEST covariance, with a_i = 1/σ_i²)."""
    F = np.zeros((3, 3))
    for i in range(b.shape[0]):
        F += a[i] * (np.eye(3) - np.outer(b[i], b[i]))
    return np.linalg.inv(F)


def quest_covariance(b_body, weights) -> np.ndarray:
    """The QUEST covariance (rad²) of unit vectors ``b_body`` (n, 3) weighted a_i = 1/σ_i²."""
    return _quest_cov(np.ascontiguousarray(b_body, dtype=float).reshape(-1, 3),
                      np.ascontiguousarray(weights, dtype=float).reshape(-1))


def quest(b_body, r_ref, weights) -> QuestResult:
    """QUEST solution of Wahba's problem.

    ``b_body`` (n, 3) unit vectors measured in the body frame, ``r_ref`` (n, 3)
    the same directions in ECI, ``weights`` (n,) positive, a_i = 1/σ_i² [1/rad²]
    for ``cov_rad2`` in rad².  Needs n ≥ 2 non-parallel pairs for a unique
    attitude.  Returns a :class:`QuestResult`.
    """
    b = np.ascontiguousarray(b_body, dtype=float).reshape(-1, 3)
    r = np.ascontiguousarray(r_ref, dtype=float).reshape(-1, 3)
    a = np.ascontiguousarray(weights, dtype=float).reshape(-1)
    if b.shape[0] < 2 or r.shape != b.shape or a.shape[0] != b.shape[0]:
        raise ValueError("QUEST needs n >= 2 matching (b_body, r_ref, weight) triples")
    q, lam, lam0 = _quest_kernel(b, r, a)
    return QuestResult(q, float(lam0 - lam), _quest_cov(b, a), float(lam))


def weights_from_sigma(sigma_rad):
    """QUEST weights a_i = 1/σ_i² from per-axis angular noise σ_i [rad]."""
    s = np.asarray(sigma_rad, dtype=float)
    return 1.0 / (s * s)
