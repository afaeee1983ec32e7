"""The flight software's phase-end arithmetic (firmware_sim.orbit.energy, Modes.end_check's inputs).

References: the 1σ of the estimated energy by linear propagation, √(gᵀ P g) with
g = ∂E/∂x = [μ r/|r|³, v], checked against the spread of the energy of 20 000 states
drawn from the same Gaussian (a Monte Carlo the code did not see, through the onboard
J2–J6 energy of seed thesis 000 Eq. 4); and the direction of "reached": down to the
target for a deorbit (the thruster against the velocity), up to it for a raise.
"""

import numpy as np
import pytest

from firmware_sim.orbit.energy import energy_sigma_m2ps2, target_reached
from firmware_sim.orbit.models import ForceModelSpec, specific_energy


def test_energy_sigma_is_the_spread_of_the_energy_of_the_estimates_distribution():
    rng = np.random.default_rng(7)
    x = np.array([6603.1e3, 120.0e3, -40.0e3, -90.0, 4800.0, 6050.0])
    # an EKF-like covariance with the position-velocity correlation of an orbit filter
    a = rng.normal(size=(6, 6)) * np.array([2.0, 2.0, 2.0, 4e-3, 4e-3, 4e-3])
    P = a @ a.T + np.diag([1.0, 1.0, 1.0, 1e-5, 1e-5, 1e-5])
    draws = rng.multivariate_normal(x, P, size=20_000)
    force = ForceModelSpec()
    e = np.array([specific_energy(d[:3], d[3:], force) for d in draws])
    assert energy_sigma_m2ps2(x, P) == pytest.approx(float(np.std(e)), rel=0.03)


def test_energy_sigma_keeps_the_position_velocity_correlation():
    x = np.array([6778e3, 0.0, 0.0, 0.0, 7668.0, 0.0])
    g = np.concatenate([3.986004415e14 * x[:3] / np.linalg.norm(x[:3]) ** 3, x[3:]])
    P = np.diag([4.0, 4.0, 4.0, 1e-5, 1e-5, 1e-5])
    P[0, 4] = P[4, 0] = -0.9 * np.sqrt(4.0 * 1e-5)     # radial error against along-track speed
    assert energy_sigma_m2ps2(x, P) == pytest.approx(float(np.sqrt(g @ P @ g)), rel=1e-12)
    assert energy_sigma_m2ps2(x, P) < energy_sigma_m2ps2(x, np.diag(np.diag(P)))


@pytest.mark.parametrize("e_est, direction, reached", [
    (-3.0199e7 - 1.0, -1.0, True), (-3.0199e7 + 1.0, -1.0, False),   # deorbit: down to the target
    (-3.0199e7 + 1.0, 1.0, True), (-3.0199e7 - 1.0, 1.0, False),     # raise: up to it
    (-3.0199e7, -1.0, True), (-3.0199e7, 1.0, True),                 # on it: reached either way
])
def test_reached_depends_on_the_direction_of_the_law(e_est, direction, reached):
    assert target_reached(e_est, -3.0199e7, direction) is reached
