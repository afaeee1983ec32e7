"""Thrust-determination estimators on synthetic burns with known thrust.

Truth orbits are integrated here with scipy's DOP853 (rtol 1e-12) in Cartesian
ECI with J2 only and the constants of seed 001's STK verification (μ =
398600 km³/s², R = 6378.14 km, J2 = 0.00108263; extract-001 §2.3), thrust along
the instantaneous orbit normal ĥ ("true attitude", α = 0) on a 5.0 kg
spacecraft (the mass extract-001 §9 infers).  References: seed thesis 001
§6.1.1 (electric θ_c = 90° burn: peak Eq. 3.4 error 55.66 % at 705 s) and
extract-001 §9 (chemical: +0.318 % from Eq. 3.4 with J2 only; electric from
the STK state: 54 % at 697 s); Eq. 3.9 by hand; the GUM first-order variance
formula computed by hand for the propagated σ; Gauss's equations for the
planner.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from firmware_sim.orbit.elements import elements_to_rv, rv_to_elements
from firmware_sim.orbit.models import ForceModelSpec, gravity_accel
from firmware_sim.thrust import (BurnPlan, accel_thrust, along_track_thrust, burn_active,
                                 burn_direction_eci, next_burn_start, raan_thrust, raan_thrust_coast_referenced,
                                 spinup_thrust)

MU, RE, J2 = 398600e9, 6378.14e3, 0.00108263
FORCE_J2 = ForceModelSpec(mu_m3ps2=MU, r_earth_m=RE, j_zonal=(J2, 0, 0, 0, 0),
                          zonal_degree=2, drag=False)
MASS = 5.0
# STK state of seed 001 App. B (extract-001 §6.5)
STK = (6782.41e3, 0.00549993, *np.radians([44.9801, 44.6187, 99.2799]))


def _propagate(x0, thrust_N, t_end, direction="h", force=FORCE_J2):
    p = force.packed

    def rhs(t, x):
        r, v = x[:3], x[3:]
        if direction == "h":
            u = np.cross(r, v)
        else:
            u = v
        return np.concatenate([v, gravity_accel(r, p) + thrust_N / MASS * u / np.linalg.norm(u)])

    sol = solve_ivp(rhs, (0.0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-6,
                    t_eval=np.arange(0.0, t_end + 0.5, 1.0))
    return sol.t, sol.y.T


def _start(theta_i_deg):
    a, e, i, raan, argp = STK
    r0, v0 = elements_to_rv(a, e, i, raan, argp, np.radians(theta_i_deg) - argp, MU)
    return np.concatenate([r0, v0])


def test_raan_eq34_chemical_and_coast_referenced():
    """Chemical 0.25 N, 5 s centred on θ = 90°: Eq. 3.4 (osculating r, h, i)
    gives +0.32 % (extract-001 §9: +0.318 %); the coast-referenced estimator
    removes the J2 and dω/dt residuals and is within 0.01 % (the thesis' full
    model: < 0.14 %)."""
    n = np.sqrt(MU / STK[0] ** 3)
    x0 = _start(90.0 - np.degrees(2.5 * n))
    t, xs = _propagate(x0, 0.25, 5.0)
    _, xc = _propagate(x0, 0.0, 5.0)
    el0 = rv_to_elements(x0[:3], x0[3:], MU)
    el_f = rv_to_elements(xs[-1, :3], xs[-1, 3:], MU)
    est = raan_thrust(el0, el_f, MASS, truth_N=0.25, mu=MU, j2=J2, r_earth_m=RE)
    assert est.error_pct == pytest.approx(0.318, abs=0.02)
    coast = [rv_to_elements(x[:3], x[3:], MU) for x in xc]
    est2 = raan_thrust_coast_referenced(t, coast, el_f, MASS, truth_N=0.25)
    assert abs(est2.error_pct) < 0.01


def test_raan_eq34_electric_peak_matches_thesis():
    """Electric 0.25 mN, 1500 s from the STK state (θ_i = 44.0°): the Eq. 3.4
    error peaks at 54 % near 700 s (thesis: 55.66 % at 705 s; extract-001 §9:
    54 % at 697 s); the coast-referenced estimate at the end is within 0.1 %."""
    x0 = _start(43.998)
    t, xs = _propagate(x0, 0.25e-3, 1500.0)
    _, xc = _propagate(x0, 0.0, 1500.0)
    el0 = rv_to_elements(x0[:3], x0[3:], MU)
    errs = np.array([raan_thrust(el0, rv_to_elements(x[:3], x[3:], MU), MASS, truth_N=0.25e-3,
                                 mu=MU, j2=J2, r_earth_m=RE).error_pct for x in xs[1:]])
    assert errs.max() == pytest.approx(55.66, abs=3.0)
    assert t[1:][errs.argmax()] == pytest.approx(705.0, abs=30.0)
    coast = [rv_to_elements(x[:3], x[3:], MU) for x in xc]
    est = raan_thrust_coast_referenced(t, coast, rv_to_elements(xs[-1, :3], xs[-1, 3:], MU),
                                       MASS, sigma_raan_rad=1e-6, truth_N=0.25e-3)
    assert abs(est.error_pct) < 0.1
    # σ from the RAAN noise: √2 σ_Ω m / ∫ r sinθ/(h sin i) dt (hand form of GUM eq. 10)
    g = [e.r_m * np.sin(e.u_rad) / (e.h_m2ps * np.sin(e.i_rad)) for e in coast]
    assert est.sigma_N == pytest.approx(np.sqrt(2) * 1e-6 * MASS / np.trapezoid(g, t), rel=1e-4)


def test_along_track_energy_estimator_with_drag():
    """0.25 mN along T̂ for 1500 s with J2–J6 and exponential drag in the truth:
    F = m(ΔE − W_drag)/∫|v|dt recovers the thrust within 0.05 % when the onboard
    drag model matches, and is biased by the drag work when it is ignored."""
    force = ForceModelSpec(mass_kg=MASS)
    x0 = np.concatenate(elements_to_rv(6603.1e3, 0.0022,
                                       *np.radians([51.6274, 352.6165, 76.1464, 323.6898])))
    p = force.packed
    from firmware_sim.orbit.models import orbit_rhs
    sol = solve_ivp(lambda t, x: orbit_rhs(x, p, 0.25e-3 / MASS), (0, 1500.0), x0,
                    method="DOP853", rtol=1e-12, atol=1e-6, t_eval=np.arange(0, 1501.0))
    r, v = sol.y[:3].T, sol.y[3:].T
    est = along_track_thrust(sol.t, r, v, MASS, force=force, sigma_r_m=7.13,
                             sigma_v_mps=0.0889, truth_N=0.25e-3)
    assert abs(est.error_pct) < 0.05
    # GPS-level noise at both ends: σ ≈ m·√2·|v|·σ_v/∫|v|dt dominates (hand value)
    vbar = np.trapezoid(np.linalg.norm(v, axis=1), sol.t)
    hand = MASS * np.sqrt(2 * (np.linalg.norm(v[0]) * 0.0889) ** 2
                          + 2 * (9.17 * 7.13) ** 2) / vbar
    assert est.sigma_N == pytest.approx(hand, rel=0.1)
    biased = along_track_thrust(sol.t, r, v, MASS, force=ForceModelSpec(drag=False),
                                truth_N=0.25e-3)
    assert biased.error_pct < -50.0      # drag at 213 km is comparable to 0.25 mN


def test_spinup_eq39_by_hand_and_simulated():
    """Eq. 3.9 with I₂ = 0.119866 kg m² (seed 001 Eq. 6.3), ℓ = 5 cm, 0.25 N for
    5 s: Δω = ℓFΔt/I₂ = 0.521414 rad/s, estimate exact; σ_F/F by hand =
    √((√2σ_ω/Δω)² + (σ_I/I)² + (σ_ℓ/ℓ)²); and from a rigid-body integration
    with the gyroscopic term (diagonal J, rotation about a principal axis)."""
    I2, lever, F, dt = 0.119866404516407, 0.05, 0.25, 5.0
    dw = lever * F * dt / I2
    assert dw == pytest.approx(0.521414, abs=1e-6)
    est = spinup_thrust(0.01, 0.01 + dw, 100.0, 105.0, I2, lever, sigma_w_radps=1e-4,
                        sigma_inertia_kgm2=1e-3, sigma_lever_m=1e-4, truth_N=F)
    assert est.thrust_N == pytest.approx(F, rel=1e-12)
    hand = F * np.sqrt((np.sqrt(2) * 1e-4 / dw) ** 2 + (1e-3 / I2) ** 2 + (1e-4 / lever) ** 2)
    assert est.sigma_N == pytest.approx(hand, rel=1e-6)
    Jd = np.array([0.0917, I2, 0.0474])
    sol = solve_ivp(lambda t, w: (np.array([0, lever * F, 0]) - np.cross(w, Jd * w)) / Jd,
                    (0, dt), [0.0, 0.0, 0.0], rtol=1e-12, atol=1e-14)
    est = spinup_thrust(0.0, sol.y[1, -1], 0.0, dt, I2, lever, truth_N=F)
    assert abs(est.error_pct) < 1e-6


def test_accelerometer_estimator_recovers_thrust_within_sigma():
    """200 samples of (F/m + drag) along −x_b with 1e-5 m/s² white noise: the
    estimate is within 3σ, σ = m √(σ_a²/n + σ_b²) by hand."""
    rng = np.random.default_rng(3)
    F, m = 0.25e-3, MASS
    a_drag = np.array([2e-6, 0.0, 0.0])       # drag pushes +x_b, thrust along −x_b
    a = np.tile(np.array([-F / m, 0.0, 0.0]) + a_drag, (200, 1)) + 1e-5 * rng.normal(size=(200, 3))
    est = accel_thrust(a, [-1.0, 0.0, 0.0], m, a_drag_body_mps2=a_drag, sigma_a_mps2=1e-5,
                       sigma_bias_mps2=1e-7, truth_N=F)
    hand = m * np.sqrt(1e-10 / 200 + 1e-14)
    assert est.sigma_N == pytest.approx(hand, rel=1e-6)
    assert abs(est.error_N) < 3 * est.sigma_N


def test_burn_planner_centres_burn_on_theta_c():
    """Circular two-body orbit: the planned burn's midpoint falls on θ_c within
    0.01° (θ̇ = h/r², seed 001 Eq. 2.6 with zero perturbation)."""
    a = 6787.072e3
    n = np.sqrt(3.986004415e14 / a ** 3)
    r0, v0 = elements_to_rv(a, 0.0, np.radians(45), np.radians(45), 0.0, np.radians(10.0))
    plan = BurnPlan(0.25e-3, 1500.0, np.radians(90.0), "+h")
    t0 = next_burn_start(plan, 0.0, r0, v0)
    theta_mid = np.radians(10.0) + n * (t0 + 750.0)
    assert np.degrees(theta_mid) == pytest.approx(90.0, abs=0.01)
    assert burn_active(plan, t0 + 1.0, t0) and not burn_active(plan, t0 + 1500.0, t0)
    h = np.cross(r0, v0)
    assert np.allclose(burn_direction_eci(plan, r0, v0), h / np.linalg.norm(h))
    retro = BurnPlan(0.175e-3, 60.0, 0.0, "-T")
    assert np.allclose(burn_direction_eci(retro, r0, v0), -v0 / np.linalg.norm(v0))


def test_along_track_energy_form_equals_semimajor_axis_form():
    """Two-body truth (zonal degree 1), 0.25 mN along T̂ for 1000 s: the energy
    estimator equals Gauss's da/dt = 2a²v f_T/μ integrated, i.e.
    F = m μ (1/a_i − 1/a_f) / (2∫|v|dt) (Vallado 4th ed. eq. 9-24 in NTW form),
    to 1e-9 relative, and recovers the thrust within 1e-5 relative."""
    force = ForceModelSpec(zonal_degree=1, drag=False)
    x0 = np.concatenate(elements_to_rv(6787.072e3, 0.005, np.radians(45), np.radians(45),
                                       np.radians(90), 0.3))
    t, xs = _propagate(x0, 0.25e-3, 1000.0, direction="T", force=force)
    est = along_track_thrust(t, xs[:, :3], xs[:, 3:], MASS, force=force, truth_N=0.25e-3)
    mu = force.mu_m3ps2
    a_i = rv_to_elements(xs[0, :3], xs[0, 3:], mu).a_m
    a_f = rv_to_elements(xs[-1, :3], xs[-1, 3:], mu).a_m
    s_int = np.trapezoid(np.linalg.norm(xs[:, 3:], axis=1), t)
    f_sma = MASS * mu * (1 / a_i - 1 / a_f) / (2 * s_int)
    assert est.thrust_N == pytest.approx(f_sma, rel=1e-9)
    assert abs(est.error_pct) < 1e-3


# seed 001 Eqs. 6.2-6.3: the APEX centre of mass and inertia tensor (kg m^2)
J_APEX = np.array([[91605.676439855, -149.406238607, -2429.061164790],
                   [-149.406238607, 119866.404516407, -205.245669216],
                   [-2429.061164790, -205.245669216, 47488.115812043]]) * 1e-6
CM_APEX = np.array([2.184103747, -1.537653632, 16.558218406]) * 1e-3


def _spin_up(offset_m, thrust_N, burn_s, hold):
    """Euler's equations of the rigid body with body-fixed wheels (Markley & Crassidis
    2014 eqs. 3.147 and 3.153): J ω̇ = τ + u − ω × (J ω + h_w), ḣ_w = −u, with the
    thruster's torque τ = (r − r_cm) × F x̂ and the wheels' u (0 when `hold` is False).
    Returns the momentum about the torque axis at start and end, and the axis."""
    from firmware_sim.manoeuvre import spinup_hold_torque, torque_axis
    axis, lever = torque_axis((-0.1, 0.0, offset_m), CM_APEX, (1.0, 0.0, 0.0))
    tau = np.cross(np.array([-0.1, 0.0, offset_m]) - CM_APEX, [thrust_N, 0.0, 0.0])
    Jinv = np.linalg.inv(J_APEX)

    def rhs(t, x):
        w, hw = x[:3], x[3:]
        u = spinup_hold_torque(w, hw, J_APEX, axis, 4.0e-3) if hold else np.zeros(3)
        return np.concatenate([Jinv @ (tau + u - np.cross(w, J_APEX @ w + hw)), -u])

    x0 = np.array([1.129e-3, 0.0, 0.0, 0.0, 0.0, 0.0])   # orbit rate about h = body x
    sol = solve_ivp(rhs, (0.0, burn_s), x0, method="DOP853", rtol=1e-10, atol=1e-13)
    h_axis = [float(axis @ (J_APEX @ x[:3] + x[3:])) for x in (sol.y[:, 0], sol.y[:, -1])]
    return h_axis, axis, lever


def test_spinup_hold_torque_keeps_eq39_exact_over_a_long_burn():
    """The spin-up hold law (firmware_sim.manoeuvre.spinup_hold_torque) has no torque
    about the axis â and keeps the rate on it, so Euler's equation gives
    d(â·H)/dt = â·τ = ℓF and Eq. 3.9 recovers the electric mode's 0.25 mN over 1500 s
    within 0.05 % (analytic: the momentum theorem), with the thesis's full inertia tensor
    and centre of mass at offset 0 (the table's hardest row). Without the wheels the
    free body's momentum about â leaks into the other axes through ω × J ω (the torque
    has a 9 % component about the minimum-inertia axis), and the same estimate is off by
    more than 1 %."""
    from firmware_sim.manoeuvre import spinup_hold_torque
    rng = np.random.default_rng(np.random.SeedSequence(1))
    a = np.array([0.0, -0.9957, -0.0925])
    a /= np.linalg.norm(a)
    for _ in range(20):
        u = spinup_hold_torque(rng.normal(size=3), rng.normal(size=3), J_APEX, a, 4e-3)
        assert abs(a @ u) < 1e-15
    F, dt = 0.25e-3, 1500.0
    (h0, h1), axis, lever = _spin_up(0.0, F, dt, hold=True)
    assert lever == pytest.approx(np.hypot(CM_APEX[1], CM_APEX[2]), rel=1e-12)
    inertia = float(axis @ J_APEX @ axis)
    est = spinup_thrust(h0 / inertia, h1 / inertia, 0.0, dt, inertia, lever, truth_N=F)
    assert abs(est.error_pct) < 0.05
    (g0, g1), _, _ = _spin_up(0.0, F, dt, hold=False)
    free = spinup_thrust(g0 / inertia, g1 / inertia, 0.0, dt, inertia, lever, truth_N=F)
    assert abs(free.error_pct) > 1.0
