"""The density refresh inside the compiled tick against the Python refresh it replaces.

Reference: the plant's Python refresh (`Plant._refresh_density`, which goes through
`atmosphere.evaluate`, i.e. pymsis.calculate for NRLMSIS and the 1-D kernels for the
exponential and table models), selected by clearing `forces.ATM_COMPILED` so that
env_update hands the refresh back to Python (NEED_DENSITY). Both must give the same
trajectory bit for bit, in both fidelities, across several refreshes; and a 1-D model
replaced after construction (what the bench does for the hyperthermal limit) is the
one the compiled refresh uses.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plant import forces
from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])      # seed 000 Phase II start (extract-000 §7)
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])


def _plant(env: EnvironmentConfig, fidelity: str, compiled: bool) -> Plant:
    p = Plant(SPEC, env, EPOCH, R0, V0, q_ib=[0.9, 0.1, -0.3, 0.2], w_body_radps=[0.001, -0.002, 0.0005],
              fidelity=fidelity)
    p.command_wheels(np.zeros(3, dtype=np.int8), np.array([1e-5, -2e-5, 5e-6]))
    if not compiled:
        p.P[forces.ATM_COMPILED] = 0.0
    return p


def _state(p: Plant) -> np.ndarray:
    t = p.truth()
    return np.concatenate([t.r_eci_m, t.v_eci_mps, t.q_ib, t.w_body_radps, t.f_ng_body_mps2,
                           p.P[[forces.RHO0, forces.H0, forces.HSCALE, forces.T_ATM, forces.M_MEAN, forces.R_ALT]]])


@pytest.mark.parametrize("atmosphere", ["msis", "exponential", "table"])
@pytest.mark.parametrize("fidelity", ["6dof", "orbit"])
def test_compiled_refresh_equals_the_python_refresh_bit_for_bit(atmosphere, fidelity):
    """350 ticks (35 s: four density refreshes at the 10 s cadence): identical states,
    forces and held atmosphere values."""
    env = EnvironmentConfig(atmosphere=atmosphere)
    fast, ref = _plant(env, fidelity, True), _plant(env, fidelity, False)
    assert fast.P[forces.ATM_COMPILED] > 0
    rho = []
    for _ in range(35):
        for p in (fast, ref):
            p.step_many(10)
        np.testing.assert_array_equal(_state(fast), _state(ref))
        rho.append(fast.P[forces.RHO0])
    assert len(set(rho)) == 4 and min(rho) > 0.0


def test_replaced_1d_model_reaches_the_compiled_refresh():
    """Assigning a modified 1-D spec (the hyperthermal limit: T = 0 K) reloads the block:
    after the next refresh T_ATM is 0 in both paths and the states agree."""
    env = EnvironmentConfig(atmosphere="table")
    fast, ref = _plant(env, "orbit", True), _plant(env, "orbit", False)
    for p in (fast, ref):
        p._atm = dataclasses.replace(p._atm, temp_K=0.0)
    ref.P[forces.ATM_COMPILED] = 0.0
    for p in (fast, ref):
        p.step_many(101)
    assert fast.P[forces.T_ATM] == 0.0 == ref.P[forces.T_ATM]
    np.testing.assert_array_equal(_state(fast), _state(ref))
