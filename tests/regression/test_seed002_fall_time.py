"""Seed thesis 002, Table 3.3: time to fall from 150 km to 50 km at fixed angle of attack.

Reference: Bickett 2019 (seed 002), Table 3.3 — 1603, 1723, 2132, 2769, 3321, 3576,
3549, 3344, 3056 s for alpha = 0, 5, ..., 40 deg. Settings from seed extract 002 §7.2
and §8, which reproduce the table: point mass of m = 1 kg; two-body + J2 gravity with
mu = 398600.436 km^3/s^2, J2 = 1.082635666551098e-3, r_e = 6378.137 km; density
1.3 exp(-(r - 6378.137 km)/8.5 km) (seed 002 Eq. 2.1 on spherical altitude); body
drag C_D0 = 0.8 on A = 0.0288 m^2 and wing drag C_D(alpha) on A_w = 0.0648 m^2 along
-v (inertial velocity: no Earth rotation), wing lift C_L(alpha) along the local
vertical, both in the speed-ratio -> infinity specular limit C_L = 4 sin^2 a cos a,
C_D = 4 sin^3 a (extract 002 §2.7); the thesis's Runge-Kutta-Nystrom RK4 at dt = 1 s
(Eqs. 2.60-2.65, extract §2.11) with density, lift vector and wing C_D frozen at
their start-of-step values (extract §2.9); initial elements a = r_e + 150 km,
e = 1e-4, i = 1e-4 deg, Omega = omega = nu = 0; orbit time = step count when r first
falls below r_e + 50 km (or two periods); Table 3.1's step-size study is
checked the same way. Project models used: the seed-002
atmosphere and its numba kernel, the specular plate coefficients, and the zonal
gravity kernel. Tolerance: 1 % (the extractor's reproduction reached <= 4 s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant.environment.atmosphere import rho_exponential_kgpm3, seed002_exponential
from plant.environment.gravity import accel_zonal_kernel
from plant.environment.plates import specular_plate_coefficients

MU_M3PS2 = 398600.436e9          # seed 002 text and code
R_E_M = 6378.137e3               # seed 002 code (density and gravity)
J2 = 1.082635666551098e-3        # seed 002 code (the text's 1e-2 is a typo, extract §2.4)
MASS_KG = 1.0                    # the code's m = 1 kg reproduces the tables (extract §3)
A_BODY_M2, CD0 = 0.0288, 0.8
A_WING_M2 = 0.0648

TABLE_3_3 = {0: 1603, 5: 1723, 10: 2132, 15: 2769, 20: 3321, 25: 3576, 30: 3549, 35: 3344, 40: 3056}


def fall_time_s(alpha_deg: float, dt_s: float = 1.0) -> float:
    atm = seed002_exponential()
    j = np.array([0.0, 0.0, J2])
    c_l, c_d = (float(c) for c in specular_plate_coefficients(math.radians(alpha_deg)))
    cda_over_2m = (A_BODY_M2 * CD0 + A_WING_M2 * c_d) / (2.0 * MASS_KG)
    a = R_E_M + 150e3
    e, inc = 1e-4, math.radians(1e-4)
    p = a * (1 - e * e)
    r0 = p / (1 + e)
    v0 = math.sqrt(MU_M3PS2 / p) * (e + 1.0)
    x = np.array([r0, 0.0, 0.0])
    v = np.array([0.0, v0 * math.cos(inc), v0 * math.sin(inc)])
    t_stop = 2 * 2 * math.pi * math.sqrt(a**3 / MU_M3PS2)
    g = np.empty(3)

    def accel(xs, vs, rho, lift):
        accel_zonal_kernel(xs[0], xs[1], xs[2], MU_M3PS2, R_E_M, j, g)
        return g - cda_over_2m * rho * np.linalg.norm(vs) * vs + lift

    t = 0.0
    r = np.linalg.norm(x)
    while t < t_stop and r > R_E_M + 50e3:
        # frozen over the step: density and the lift vector along the local vertical
        rho = rho_exponential_kgpm3(r - R_E_M, atm.h0_m, atm.rho0_kgpm3, atm.scale_height_m)
        lift = c_l * A_WING_M2 * rho * float(v @ v) / (2.0 * MASS_KG) * (x / r)
        k1 = dt_s * accel(x, v, rho, lift)
        k2 = dt_s * accel(x + v * dt_s / 2, v + k1 / 2, rho, lift)
        k3 = dt_s * accel(x + v * dt_s / 2 + k1 * dt_s / 4, v + k2 / 2, rho, lift)
        k4 = dt_s * accel(x + v * dt_s + k2 * dt_s / 2, v + k3, rho, lift)
        x = x + dt_s * v + dt_s * (k1 + k2 + k3) / 6
        v = v + (k1 + 2 * k2 + 2 * k3 + k4) / 6
        t += dt_s
        r = float(np.linalg.norm(x))
    return t


@pytest.mark.parametrize("alpha_deg", sorted(TABLE_3_3))
def test_fall_time_table_3_3(alpha_deg):
    """Every row of Table 3.3 within 1 % (the brief's tolerance) and within 5 s (seed
    extract 002 §9 item 1); measured: 0, -4, -2, -1, -1, 0, 0, 0, 0 s for 0..40 deg,
    the extractor's reproduction exactly. The whole table runs in about 2 s."""
    t = fall_time_s(alpha_deg)
    assert t == pytest.approx(TABLE_3_3[alpha_deg], rel=0.01)
    assert abs(t - TABLE_3_3[alpha_deg]) <= 5.0


@pytest.mark.parametrize("dt_s,expected_s", [(10.0, 1610.0), (5.0, 1605.0), (0.5, 1603.0)])
def test_fall_time_step_convergence_table_3_1(dt_s, expected_s):
    """Seed 002 Table 3.1 (no lift): orbit time 1610 / 1605 / 1603 s at dt = 10 / 5 /
    0.5 s, reproduced exactly by the same settings (extract 002 §5.2, §7.2)."""
    assert fall_time_s(0.0, dt_s) == pytest.approx(expected_s, abs=0.5)
