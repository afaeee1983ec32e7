"""Onboard orbit model, elements, orbit EKF and energy controller.

References: the zonal acceleration must be −∇ of the potential of seed thesis
000 Eq. 4 (central differences of the potential, an independent computation);
the J2/J3 gravity gradient against central differences of the acceleration;
the specific energy of the seed-000 Phase II initial state, −30.19019 km²/s²
(extract-000 §5 [derived]) and its r, v (extract-000 §7); the EKF against seed
thesis 000 §5.3 (GPS RMS 12.34 m / 15.41 cm/s reduced to 1.19 m / 0.39 cm/s,
asserted within ±25 %) with the truth integrated by scipy's DOP853 (rtol 1e-12)
on the same onboard model plus the ±0.2 % thrust error of seed 000 Eq. 33;
χ² bounds for NIS/NEES; Eq. 10 of seed 000 computed by hand for the controller.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.stats import chi2

from firmware_sim.orbit import (EnergyControllerSpec, ForceModelSpec, OrbitEkfSpec,
                                OrbitEkfState, elements_to_rv, energy_thrust, predict,
                                rv_to_elements, specific_energy, target_energy, update_gps)
from firmware_sim.orbit.models import gravity_accel, gravity_gradient, gravity_potential, orbit_rhs

# Seed 000 B5.3 Phase II initial elements
EL0 = (6603.1e3, 0.0022, *np.radians([51.6274, 352.6165, 76.1464, 323.6898]))
R0, V0 = elements_to_rv(*EL0)
MASS = 3.92222
T_MEAN = 0.0925e-3     # mean Phase II thrust (extract-000 §6.2 [derived])


def test_initial_state_and_energy_match_extract():
    """r, v of the B5.3 elements and E_t = −30.19019 km²/s² (extract-000 §5, §7)."""
    assert np.allclose(R0 / 1e3, [5356.261, 1948.983, 3310.326], atol=2e-3)
    assert np.allclose(V0 / 1e3, [-4.476052, 4.317133, 4.680555], atol=2e-6)
    assert specific_energy(R0, V0, ForceModelSpec()) / 1e6 == pytest.approx(-30.19019, abs=2e-5)
    el = rv_to_elements(R0, V0)
    assert np.allclose([el.a_m, el.e, el.i_rad, el.raan_rad, el.argp_rad, el.nu_rad],
                       EL0, rtol=1e-10, atol=1e-10)


def test_zonal_acceleration_is_gradient_of_potential():
    """a = −∇V for J2–J6 (central differences of V, 1 m step) to 1e-8 m/s²."""
    p = ForceModelSpec().packed
    for r in (R0, np.array([1e6, -2e6, 6.5e6]), np.array([-6.7e6, 1e5, -1e6])):
        g = np.array([-(gravity_potential(r + e, p) - gravity_potential(r - e, p)) / 2.0
                      for e in np.eye(3)])
        assert np.allclose(gravity_accel(r, p), g, atol=1e-8)


def test_gravity_gradient_j2_j3_matches_finite_differences():
    """∂a/∂r (two-body + J2 + J3) against central differences to 1e-12 s⁻²."""
    p = ForceModelSpec(zonal_degree=3).packed
    for r in (R0, np.array([1e6, -2e6, 6.5e6])):
        G = np.array([(gravity_accel(r + e, p) - gravity_accel(r - e, p)) / 2.0
                      for e in np.eye(3)]).T
        assert np.allclose(gravity_gradient(r, p), G, atol=1e-12)


def _truth(t_end, thrust_N, force):
    """DOP853 truth at 1 s on the onboard model with thrust T (1 + 0.002 u),
    u ~ U(−1, 1) redrawn each second (seed 000 Eq. 33)."""
    rng = np.random.default_rng(7)
    p = force.packed
    xs = [np.concatenate([R0, V0])]
    for k in range(int(t_end)):
        a_t = thrust_N * (1.0 + 0.002 * rng.uniform(-1, 1)) / MASS
        sol = solve_ivp(lambda t, x: orbit_rhs(x, p, a_t), (0.0, 1.0), xs[-1],
                        method="DOP853", rtol=1e-12, atol=1e-6)
        xs.append(sol.y[:, -1])
    return np.array(xs)


@pytest.fixture(scope="module")
def truth_three_orbits():
    return _truth(3 * 5340, T_MEAN, ForceModelSpec())


def test_orbit_ekf_reproduces_seed000_rms(truth_three_orbits):
    """Seed 000 §5.3: start +[1,1,1]·(11.547 m, 0.14434 m/s) off, P₀ = 0, 1 Hz GPS
    with per-axis σ = e/√3: transient peak 20 → ~60 m, then steady RMS within
    ±25 % of 1.19 m and 0.39 cm/s (thesis: 90.36 % / 97.47 % reduction); NIS
    over the steady window within its 99 % χ² bounds."""
    xt = truth_three_orbits
    spec = OrbitEkfSpec()
    st = OrbitEkfState.initial(0.0, R0 + 11.547, V0 + 0.14434)
    rng = np.random.default_rng(42)
    n = xt.shape[0] - 1
    err = np.empty((n, 6))
    gps_err = np.empty((n, 6))
    nis = np.empty(n)
    for k in range(1, n + 1):
        for _ in range(10):
            predict(spec, st, 0.1, T_MEAN, MASS)
        noise = np.concatenate([rng.normal(0, spec.sigma_r_m, 3), rng.normal(0, spec.sigma_v_mps, 3)])
        y = xt[k] + noise
        nis[k - 1] = update_gps(spec, st, y[:3], y[3:]).nis
        err[k - 1] = st.x - xt[k]
        gps_err[k - 1] = noise
    ep = np.linalg.norm(err[:, :3], axis=1)
    ev = np.linalg.norm(err[:, 3:], axis=1)
    assert 40.0 < ep.max() < 80.0                      # "20 m to nearly 60 m"
    assert np.argmax(ep < 5.0) < 1200                  # "< 5 m" after the transient
    w = slice(2700, None)                              # after half an orbit
    rms_p, rms_v = np.sqrt(np.mean(ep[w] ** 2)), np.sqrt(np.mean(ev[w] ** 2))
    assert rms_p == pytest.approx(1.19, rel=0.25)
    assert rms_v == pytest.approx(0.39e-2, rel=0.25)
    gps_p = np.sqrt(np.mean(np.sum(gps_err[w, :3] ** 2, axis=1)))
    gps_v = np.sqrt(np.mean(np.sum(gps_err[w, 3:] ** 2, axis=1)))
    assert 1 - rms_p / gps_p == pytest.approx(0.9036, abs=0.03)
    assert 1 - rms_v / gps_v == pytest.approx(0.9747, abs=0.01)
    m = nis[w].size
    lo, hi = chi2.ppf([0.005, 0.995], 6 * m) / m
    assert lo < nis[w].mean() < hi


def test_orbit_ekf_nees_monte_carlo_and_convergence():
    """Truth with the filter's own process noise (white acceleration q² per axis,
    exact discrete samples): NEES averaged over 100 runs at 5 epochs within the
    99 % χ²(6·100)/100 bounds; a 1 km / 1 m/s initial error with matching P₀
    converges below 5 m and 5 cm/s within 300 s."""
    spec = OrbitEkfSpec()
    force = spec.force
    q2, dt = spec.q_sqrt_m_s1p5 ** 2, 0.1
    Qd = np.block([[np.eye(3) * q2 * dt ** 3 / 3, np.eye(3) * q2 * dt ** 2 / 2],
                   [np.eye(3) * q2 * dt ** 2 / 2, np.eye(3) * q2 * dt]])
    Ld = np.linalg.cholesky(Qd)
    from firmware_sim.orbit.models import rk4_step
    n_mc, t_end = 100, 300
    check = (60, 120, 180, 240, 300)
    nees = {k: [] for k in check}
    final = []
    for run in range(n_mc):
        rng = np.random.default_rng(1000 + run)
        s0 = np.array([1000.0] * 3 + [1.0] * 3)
        st = OrbitEkfState.initial(0.0, R0, V0, 1000.0, 1.0)
        x = st.x + s0 * rng.normal(size=6)          # truth drawn from P₀
        for k in range(1, t_end + 1):
            for _ in range(10):
                x = rk4_step(x, force.packed, T_MEAN / MASS, dt) + Ld @ rng.normal(size=6)
                predict(spec, st, dt, T_MEAN, MASS)
            y = x + np.concatenate([rng.normal(0, spec.sigma_r_m, 3), rng.normal(0, spec.sigma_v_mps, 3)])
            update_gps(spec, st, y[:3], y[3:])
            if k in nees:
                e = st.x - x
                nees[k].append(e @ np.linalg.solve(st.P, e))
        final.append(st.x - x)
    lo, hi = chi2.ppf([0.005, 0.995], 6 * n_mc) / n_mc
    means = [np.mean(nees[k]) for k in check]
    assert all(lo < m < hi for m in means), means
    final = np.array(final)
    assert np.max(np.linalg.norm(final[:, :3], axis=1)) < 5.0
    assert np.max(np.linalg.norm(final[:, 3:], axis=1)) < 0.05


def test_energy_controller_eq10_by_hand():
    """Seed 000 Eq. 10: T = C·T_max·ΔE/|E_t| with ΔE = E_t − E_est, clamped to
    [0.060, 0.175] mN; hand values for C = 8e5 and the absolute form K = 4.6e-6."""
    force = ForceModelSpec()
    e_t = target_energy(R0, V0, force)
    spec = EnergyControllerSpec(target_energy_m2ps2=e_t, gain=8.0e5)
    # lower the speed by dv: E_est − E_t = v·(−dv) + dv²/2
    v = np.linalg.norm(V0)
    for dv in (1e-3, 2e-3, -1e-3, 0.05):
        v_est = V0 * (1 - dv / v)
        de = e_t - specific_energy(R0, v_est, force)
        assert de == pytest.approx(v * dv - 0.5 * dv * dv, rel=1e-6)
        hand = 8.0e5 * 0.175e-3 * de / abs(e_t)
        cmd = energy_thrust(spec, R0, v_est)
        assert cmd.thrust_unclamped_N == pytest.approx(hand, rel=1e-12)
        assert cmd.thrust_t_N == pytest.approx(min(0.175e-3, max(0.060e-3, hand)), rel=1e-12)
        assert cmd.e_minus_et_m2ps2 == pytest.approx(-de, rel=1e-12)
    # 1 mm/s deficit: ΔE = 7.7 m²/s² → 3.57e-5 N unclamped → T_min
    assert energy_thrust(spec, R0, V0 * (1 - 1e-3 / v)).thrust_t_N == 0.060e-3
    # 50 mm/s deficit → saturates at T_max; surplus → T_min (sign of Eq. 5)
    assert energy_thrust(spec, R0, V0 * (1 - 0.05 / v)).thrust_t_N == 0.175e-3
    assert energy_thrust(spec, R0, V0 * (1 + 0.05 / v)).thrust_t_N == 0.060e-3
    # the literal C = 40 is stuck at T_min for any realistic error (extract-000 §5)
    lit = EnergyControllerSpec(target_energy_m2ps2=e_t, gain=40.0)
    assert energy_thrust(lit, R0, V0 * (1 - 0.05 / v)).thrust_t_N == 0.060e-3
    absf = EnergyControllerSpec(target_energy_m2ps2=e_t, gain=4.6e-6, gain_form="absolute")
    v20 = V0 * (1 - 20.0 / v ** 2)       # ΔE ≈ 20 m²/s² → 9.2e-5 N
    assert energy_thrust(absf, R0, v20).thrust_t_N == pytest.approx(4.6e-6 * 20.0, rel=1e-4)


def test_energy_hold_closed_loop_reproduces_seed000_phase2_statistics():
    """Closed loop over 6 orbits (truth: onboard model by RK4 at 0.1 s with the
    ±0.2 % thrust error; EKF on 1 Hz GPS; Eq. 10 at 10 Hz with C_eff = 8·10⁵,
    q = 2.5e−7 km s⁻¹·⁵, P₀ = 0, the +20 m / +25 cm/s start of seed 000 §5.2.2).
    After the first orbit the actual energy error E_a − E_t has mean and RMS
    within ±25 % of the thesis' −19.86 / 25.98 m²/s² (seed 000 §5.3; extract-000
    §9 reproduction: −17.3 / 22.1); the mean thrust is within 5 % of the
    0.0925 mN implied by the propellant budget (extract-000 §6.2), the thrust
    touches both clamps, and it leaves T_min after the EKF transient
    (extract-000 §9: 863 s; the thesis' "first 45 minutes" is a looser target)."""
    from firmware_sim.orbit.models import rk4_step
    force = ForceModelSpec()
    spec = OrbitEkfSpec(force=force)
    e_t = target_energy(R0, V0, force)
    ctrl = EnergyControllerSpec(target_energy_m2ps2=e_t, gain=8.0e5)
    xa = np.concatenate([R0, V0])
    st = OrbitEkfState.initial(0.0, R0 + 11.547, V0 + 0.14434)
    rng = np.random.default_rng(5)
    n = int(6 * 5340 / 0.1)
    e_err, thrust = np.empty(n), np.empty(n)
    for k in range(n):
        cmd = energy_thrust(ctrl, st.x[:3], st.x[3:])
        t_actual = cmd.thrust_t_N * (1.0 + 0.002 * rng.uniform(-1, 1))     # seed 000 Eq. 33
        xa = rk4_step(xa, force.packed, t_actual / MASS, 0.1)
        predict(spec, st, 0.1, cmd.thrust_t_N, MASS)
        if k % 10 == 9:
            y = xa + np.concatenate([rng.normal(0, spec.sigma_r_m, 3),
                                     rng.normal(0, spec.sigma_v_mps, 3)])
            update_gps(spec, st, y[:3], y[3:])
        e_err[k] = specific_energy(xa[:3], xa[3:], force) - e_t
        thrust[k] = cmd.thrust_t_N
    w = slice(int(5340 / 0.1), None)
    assert e_err[w].mean() == pytest.approx(-19.86, rel=0.25)
    assert np.sqrt(np.mean(e_err[w] ** 2)) == pytest.approx(25.98, rel=0.25)
    assert thrust.mean() == pytest.approx(0.0925e-3, rel=0.05)
    assert thrust.min() == 0.060e-3 and thrust.max() == 0.175e-3
    assert 600.0 < 0.1 * np.argmax(thrust > 0.060e-3) < 2700.0
