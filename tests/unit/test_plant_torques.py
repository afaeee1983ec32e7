"""Environment torques as the plant applies them, against their analytic laws.

References: the magnetic torque on a dipole, N = m x B (Wertz 1978, Spacecraft
Attitude Determination and Control, eq. 17-54 / Markley & Crassidis 2014 eq. 3.159),
with the dipole clamped per axis to the spec's maximum (spacecraft/3u.toml:
0.2 A m^2, seed 000 §4.4); the truth field itself against the project's full-chain
WMM2025 evaluation (erfa's c2i06a + ERA at the instant, no cache); the gravity-gradient
torque N = 3 mu / r^3 r_hat x (I r_hat), r_hat in body (Wertz 1978 eq. 17-43; Hughes,
Spacecraft Attitude Dynamics, eq. 8.1-8), with I from SpacecraftSpec.mass_properties.
The torque is read back from the plant's own force kernel (Plant.applied_wrench) at
the plant's state, and from MuJoCo's applied generalised force for the GG case.
"""

from __future__ import annotations

import numpy as np
import pytest

from plant.constants import GM_EARTH_M3PS2
from plant.environment import frames, geomagnetic
from plant.environment.time import Epoch, decimal_year
from plant.plant import EnvironmentConfig, Plant
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
Q0 = [0.9, 0.1, -0.3, 0.2]
ONLY_MAG = EnvironmentConfig(gravity="pointmass", atmosphere="none", srp=False, eclipse="none",
                             gravity_gradient=False, magnetic_torque=True)
ONLY_GG = EnvironmentConfig(gravity="pointmass", atmosphere="none", srp=False, eclipse="none",
                            gravity_gradient=True, magnetic_torque=False)


def test_magnetorquer_torque_is_m_cross_b_with_the_dipole_clamped():
    p = Plant(SPEC, ONLY_MAG, EPOCH, R0, V0, q_ib=Q0, w_body_radps=[0.001, 0.002, -0.001])
    cmd = np.array([0.5, -0.1, -0.35])                # x and z beyond the 0.2 A m^2 rods
    p.command_dipole(cmd)
    for _ in range(5):
        p.step()
    t = p.truth()
    m_applied = np.clip(cmd, -0.2, 0.2)
    _, tau, _ = p.applied_wrench()
    b_body_T = t.b_body_nT * 1e-9
    np.testing.assert_allclose(tau, np.cross(m_applied, b_body_T), rtol=1e-12, atol=1e-20)
    assert np.linalg.norm(tau) > 1e-6                 # ~0.2 A m^2 x 30 uT: a real torque
    # the truth field: the full (uncached) frame chain and the WMM2025 series
    r_gcrf, _ = p.com_state()
    R_fi, _ = frames.gcrf_to_itrf(*EPOCH.jd_utc_parts(t.t_us))
    mag = geomagnetic.load_model("WMM2025")
    b_eci = R_fi.T @ geomagnetic.field_ecef_nT(mag, R_fi @ r_gcrf, decimal_year(EPOCH.jd_utc(t.t_us)))
    b_body_ref = p.attitude_matrix().T @ b_eci
    np.testing.assert_allclose(t.b_body_nT, b_body_ref, atol=1e-3)   # nT


def test_magnetic_torque_changes_the_body_rate_as_integrated():
    """Over 10 s the momentum change equals the integral of m x B in inertial axes
    (Euler's law dH/dt = N; trapezoid rule over the 0.1 s ticks for the integral)."""
    p = Plant(SPEC, ONLY_MAG, EPOCH, R0, V0, q_ib=Q0, w_body_radps=[0.0, 0.0, 0.0])
    p.command_dipole([0.2, -0.2, 0.2])
    _, _, inertia = SPEC.mass_properties(p.propellant_kg())
    rotor = np.array([w.rotor_inertia_kgm2 for w in SPEC.wheels])

    def h_inertial():
        return p.attitude_matrix() @ (inertia @ p.body_rate() + rotor * p.wheel_speeds())
    p.step()                                   # the dipole reaches the block at the first tick
    h0 = h_inertial()
    h_sum = np.zeros(3)
    tau_i = p.attitude_matrix() @ p.applied_wrench()[1]
    for _ in range(100):
        p.step()
        tau_next = p.attitude_matrix() @ p.applied_wrench()[1]
        h_sum += 0.5 * (tau_i + tau_next) * p.dt_s          # trapezoid rule, O(dt^2)
        tau_i = tau_next
    # the field is tick-held: along the orbit it changes by ~3 |B| v dt / r = 3e-4 of
    # itself per tick, which the end-point torques of the trapezoid see a tick early
    np.testing.assert_allclose(h_inertial() - h0, h_sum, rtol=3e-3, atol=1e-12)


def test_gravity_gradient_torque_on_an_asymmetric_body_is_analytic():
    p = Plant(SPEC, ONLY_GG, EPOCH, R0, V0, q_ib=Q0, w_body_radps=[0.0, 0.0, 0.0])
    p.step()
    _, _, inertia = SPEC.mass_properties(p.propellant_kg())
    ev = np.linalg.eigvalsh(inertia)
    assert ev[1] - ev[0] > 1e-4 and ev[2] - ev[1] > 1e-4   # three distinct moments
    r, _ = p.com_state()
    R = p.attitude_matrix()
    u = R.T @ r / np.linalg.norm(r)
    expected = 3.0 * GM_EARTH_M3PS2 / np.linalg.norm(r) ** 3 * np.cross(u, inertia @ u)
    _, tau, _ = p.applied_wrench()
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-22)
    assert np.linalg.norm(expected) > 1e-9
    # MuJoCo receives it: qfrc_passive's rotational part is the torque about the body
    # origin = tau_com + com x F, F the gravity left after the floating origin's uniform
    # acceleration (it was anchored at the tick start, 0.1 s ago): a 0.2 % part here
    import mujoco
    mujoco.mj_forward(p.model, p.data)
    np.testing.assert_allclose(p.data.qfrc_passive[3:6], expected, rtol=5e-3)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_gravity_gradient_vanishes_along_a_principal_axis(axis):
    """r_hat along a principal axis: I r_hat is parallel to r_hat, the torque is zero."""
    _, _, inertia = SPEC.mass_properties()
    evals, evecs = np.linalg.eigh(inertia)
    rhat_body = evecs[:, axis]
    # body -> inertial: the principal axis onto r_hat (any completion of the triad)
    rhat_i = R0 / np.linalg.norm(R0)
    a = np.cross(rhat_body, rhat_i)
    s, c = np.linalg.norm(a), rhat_body @ rhat_i
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]) / (s if s > 0 else 1.0)
    ang = np.arctan2(s, c)
    R = np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K
    from plant.plant import quat_from_matrix
    p = Plant(SPEC, ONLY_GG, EPOCH, R0, V0, q_ib=quat_from_matrix(R))
    _, tau, _ = p.applied_wrench()
    k = 3.0 * GM_EARTH_M3PS2 / np.linalg.norm(R0) ** 3 * (evals[2] - evals[0])
    assert np.linalg.norm(tau) < 1e-9 * k
