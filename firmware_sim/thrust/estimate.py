"""The common result of every thrust estimator and its first-order uncertainty.

Owns ``ThrustEstimate`` (estimate, 1σ from the propagated input errors, and the
error against a known truth) and the linear error propagation σ_F² = Σ (∂F/∂x_i σ_i)²
by central differences, used by all estimators so each states its uncertainty
the same way (GUM, JCGM 100:2008, eq. 10 for uncorrelated inputs).
"""
from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import numpy as np


class ThrustEstimate(NamedTuple):
    """``thrust_N`` estimate; ``sigma_N`` 1σ from the input errors; ``error_N`` and
    ``error_pct`` = (est − truth)/truth·100 (seed thesis 001 Eq. 6.1) when a truth
    was given, else None."""
    thrust_N: float
    sigma_N: float
    error_N: Optional[float]
    error_pct: Optional[float]


def propagate_sigma(fun: Callable[[np.ndarray], float], x, sigma) -> float:
    """1σ of fun(x) for independent input errors ``sigma`` (first order)."""
    x = np.asarray(x, float)
    sigma = np.asarray(sigma, float)
    var = 0.0
    for i in range(x.size):
        if sigma[i] == 0.0:
            continue
        h = sigma[i] * 1e-3
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        d = (fun(xp) - fun(xm)) / (2.0 * h)
        var += (d * sigma[i]) ** 2
    return float(np.sqrt(var))


def make_estimate(fun, x, sigma, truth_N=None) -> ThrustEstimate:
    """Evaluate an estimator at its inputs and attach σ and the truth error."""
    f = float(fun(np.asarray(x, float)))
    s = propagate_sigma(fun, x, sigma)
    if truth_N is None:
        return ThrustEstimate(f, s, None, None)
    return ThrustEstimate(f, s, f - truth_N, (f - truth_N) / truth_N * 100.0)
