"""The later RK4 stages' plate erf/exp by Taylor expansion, against exact evaluation.

References: scipy.special.erf and numpy.exp (independent implementations) for the
expansion itself with its stated remainder bounds (0.19 d^4 for erf, 0.5 d^4 for
exp(-x^2): the maxima of |f''''|/24 of the two functions); and the same plant with
the expansion switched off (`EnvironmentConfig(plate_stage_expansion=False)`: erf and
exp evaluated exactly at every stage) for its effect on the trajectory and forces,
which must stay many orders of magnitude below the force model's own uncertainty
(percents: density, accommodation).
"""

from __future__ import annotations

import numpy as np
from scipy.special import erf

from plant.environment import plates as pl
from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])      # seed 000 Phase II start (extract-000 §7)
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])


def test_erf_exp_taylor_within_its_remainder_bounds():
    """20000 (x0, d) pairs, x0 in [-6, 8], |d| <= TAYLOR_D_MAX: |erf error| <= 0.19 d^4
    and |exp(-x^2) error| <= 0.5 d^4 (+ 2 ulp of rounding), so <= 5e-9 at the limit."""
    rng = np.random.default_rng(np.random.SeedSequence(7201))
    x0 = rng.uniform(-6.0, 8.0, 20000)
    d = rng.uniform(-pl.TAYLOR_D_MAX, pl.TAYLOR_D_MAX, 20000)
    worst_erf = worst_exp = 0.0
    for a, b in zip(x0, d):
        e_f, e_e = pl.erf_exp_taylor(a + b, a, erf(a), np.exp(-a * a))
        err_f = abs(e_f - erf(a + b))
        err_e = abs(e_e - np.exp(-(a + b) ** 2))
        assert err_f <= 0.19 * b**4 + 4.5e-16
        assert err_e <= 0.5 * b**4 + 4.5e-16
        worst_erf, worst_exp = max(worst_erf, err_f), max(worst_exp, err_e)
    assert worst_erf < 5e-9 and worst_exp < 5e-9


def _pair(fidelity: str, w_body):
    out = []
    for expand in (True, False):
        p = Plant(SPEC, EnvironmentConfig(plate_stage_expansion=expand), EPOCH, R0, V0,
                  q_ib=[0.9, 0.1, -0.3, 0.2], w_body_radps=w_body, fidelity=fidelity)
        p.command_wheels(np.zeros(3, dtype=np.int8), np.array([1e-5, -2e-5, 5e-6]))
        out.append(p)
    return out


def test_expansion_error_on_a_tumbling_6dof_plant():
    """6dof, 3U with 8 plates tumbling at ~3 deg/s (d up to ~4e-3 per tick), 600 ticks
    with truth at every tick: the surface force agrees with the exact-stage plant to
    1e-10 of itself (measured: 8e-13), the attitude to 1e-11 rad (7e-13) and the
    position to 1e-9 m (0); and the expansion is really used (the two differ)."""
    fast, exact = _pair("6dof", [0.03, -0.04, 0.02])
    worst_f = worst_q = worst_r = 0.0
    for _ in range(600):
        fast.step()
        exact.step()
        a, b = fast.truth(), exact.truth()
        worst_f = max(worst_f, np.linalg.norm(a.f_ng_body_mps2 - b.f_ng_body_mps2) / np.linalg.norm(b.f_ng_body_mps2))
        worst_q = max(worst_q, np.linalg.norm(a.q_ib - b.q_ib) * 2.0)
        worst_r = max(worst_r, np.linalg.norm(a.r_eci_m - b.r_eci_m))
    assert 0.0 < worst_f < 1e-10
    assert worst_q < 1e-11 and worst_r < 1e-9


def test_expansion_error_in_the_orbit_fidelity():
    """Orbit fidelity, 2000 ticks through step_many: position within 1e-9 m and velocity
    within 1e-12 m/s of the exact-stage plant (measured: equal; the held attitude turns
    the wind by only the orbital rate), with the first stage's expansion points kept."""
    from plant import forces
    fast, exact = _pair("orbit", [0.0, 0.0, 0.0])
    fast.step_many(2000)
    exact.step_many(2000)
    assert np.linalg.norm(fast.x[:3] - exact.x[:3]) < 1e-9
    assert np.linalg.norm(fast.x[3:] - exact.x[3:]) < 1e-12
    ref = int(fast.P[forces.PLATE_REF])
    x0 = fast.P[ref:ref + 3 * len(fast.plates):3]
    assert np.isfinite(x0).sum() >= len(fast.plates) // 2     # kept for every plate not skipped
