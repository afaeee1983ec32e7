"""The layer kernels the fast path composes, each against an independent Python form of
the same computation (as MJX tests each stage against MuJoCo's C, mjx/_src/forward_test.py).

- sensors.gps.gps_sample_kernel against sensors.errors.to_counts (Python's round(), half
  to even, and the field's clamp) and plant.environment.time's GPS week arithmetic;
- plant.tick.thrust_tick_kernel against numpy's sum and cross product of each
  thruster's force about the CoM (F = sum T_i d_i, tau = sum (p_i - c) x T_i d_i);
- plant.tick.mass_update_kernel against SpacecraftSpec.mass_properties, bit for bit.
"""

import math

import numpy as np
import pytest

from bench.run.build import build_plant, spacecraft_of
from bench.scenario import REPO_ROOT, load_scenario
from plant import forces, tick
from plant.constants import G0_MPS2
from sensors.errors import to_counts
from sensors.gps import FIX_3D, FIX_NONE, POS_FIELD, VEL_FIELD, gps_sample_kernel, gps_week_tow_ms


def test_gps_counts_equal_python_rounding_and_clamp():
    rng = np.random.default_rng(5)
    pv = np.concatenate([rng.normal(0, 7e6, 3), rng.normal(0, 7e3, 3)])
    cases = [pv, np.array([0.005, -0.015, 0.025, 0.0005, -0.0015, 0.0025]),      # ties: half to even
             np.array([3e7, -3e7, 1.0, 3e6, -3e6, 0.0])]                         # beyond i32: clamped
    for x in cases:
        counts = np.empty(6)
        week, tow, fix = gps_sample_kernel(2461000.25, 37.0, 5_000_000, 1_000_000, True, x, counts)
        assert fix == FIX_3D
        assert [int(c) for c in counts] == to_counts(x[:3], POS_FIELD)[0] + to_counts(x[3:], VEL_FIELD)[0]
        w, t = gps_week_tow_ms(2461000.25, 37.0)
        assert (week, tow) == (w & 0xFFFF, t)


@pytest.mark.parametrize("available, t_us", [(False, 5_000_000), (True, 999_999)])
def test_gps_without_a_fix_reports_zero_counts(available, t_us):
    counts = np.full(6, 7.0)
    _, _, fix = gps_sample_kernel(2461000.25, 37.0, t_us, 1_000_000, available, np.ones(6), counts)
    assert fix == FIX_NONE and not counts.any()


@pytest.fixture(scope="module")
def phase2_plant():
    scn = load_scenario(REPO_ROOT / "scenarios" / "seed000_phase2.toml")
    return build_plant(scn, spacecraft_of(scn))


def test_thrusting_tick_wrench_and_delta_v_against_numpy(phase2_plant):
    p = phase2_plant
    st = p.thrusters
    saved = (st.on.copy(), st.command_N.copy(), st.propellant_kg.copy(), st.thrust_N.copy(),
             st.impulse_Ns.copy(), p.P.copy())
    try:
        st.on[:] = True
        st.command_N[:] = 1e3          # clamped to T_max by the thruster model
        st.refill_noise()
        P = p.P
        P[forces.COM:forces.COM + 3] = [0.001, -0.002, 0.003]   # off the axis: a torque
        m0 = float(P[forces.MASS])
        dv = tick.thrust_tick_kernel(P, st.table, st.on, st.command_N, st.propellant_kg, st.thrust_N,
                                     st.impulse_Ns, st.noise_u, st.noise_row, st.direction_body,
                                     st.position_body_m, p.dt_s, G0_MPS2)
        f = st.thrust_N[:, None] * st.direction_body
        tau = np.cross(st.position_body_m - P[forces.COM:forces.COM + 3], f).sum(axis=0)
        assert st.thrust_N.max() > 0
        np.testing.assert_allclose(P[forces.F_THR:forces.F_THR + 3], f.sum(axis=0), rtol=1e-15, atol=1e-20)
        np.testing.assert_allclose(P[forces.TAU_THR:forces.TAU_THR + 3], tau, rtol=1e-14, atol=1e-22)
        assert dv == pytest.approx(st.thrust_N.sum() / m0 * p.dt_s, rel=1e-15)
    finally:
        st.on[:], st.command_N[:], st.propellant_kg[:], st.thrust_N[:], st.impulse_Ns[:], p.P[:] = saved


def test_mass_kernel_equals_the_spec_mass_bit_for_bit(phase2_plant):
    p = phase2_plant
    v = p.state_views()
    full = p.spec.propellant_kg
    P = p.P.copy()
    for prop in (full, 0.5 * full, 1e-7, 0.0):
        held = np.full(1, math.nan)
        left, changed = tick.mass_update_kernel(P, held, v.dry_mass_kg, v.tank_share, np.array([prop]))
        assert changed and left == prop and held[0] == prop
        assert P[forces.MASS] == p.spec.mass_properties(prop)[0]
    # a change under 1 µg leaves the mass (and the CoM and inertia after it) alone
    m = P[forces.MASS]
    left, changed = tick.mass_update_kernel(P, held, v.dry_mass_kg, v.tank_share, np.array([5e-7]))
    assert not changed and P[forces.MASS] == m and held[0] == 0.0
