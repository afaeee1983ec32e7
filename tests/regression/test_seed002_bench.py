"""Seed thesis 002 through the bench: scenarios/seed002_lift.toml on the orbit fidelity.

Reference: Bickett 2019 (seed 002), Table 3.3 (fall time 150 -> 50 km at fixed angle
of attack: 1603 s at 0 deg, 2132 s at 10 deg, 3576 s at 25 deg) and Table 3.1 (the
step study without lift: 1610 s at dt = 10 s, 1605 s at dt = 5 s), with the settings
seed extract 002 §8 pins down (1 kg, C_D0 A = 0.8 x 0.0288 m^2, a 0.0648 m^2 specular
wing, hyperthermal coefficients, rho = 1.3 exp(-h / 8.5 km) on spherical altitude, J2
about the frame's z, no Earth rotation). Tolerance 1 % (the reproduction issue).

The second reference is analytic: the bench flies the wing as a plate, so its lift
is normal to the velocity where the thesis puts it on the local vertical; an
independent integration of the thesis's equations with lift normal to the velocity
(standard RK4 at 1 s, the same models, written in this file) must agree with the
bench within 5 s — that isolates the convention from the rest of the plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.run.build import build_plant
from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import REPO, aoa_override
from bench.validation.measures import fall_time_s
from plant import forces
from plant.environment.gravity import accel_zonal_kernel
from plant.environment.plates import specular_plate_coefficients

SCENARIO = REPO / "scenarios" / "seed002_lift.toml"
TABLE_3_3 = {0: 1603.0, 10: 2132.0, 25: 3576.0}
TABLE_3_1 = {10.0: 1610.0, 5.0: 1605.0}


def bench_fall_time_s(tmp_path, alpha_deg: float, dt_s: float = 1.0) -> dict:
    hz = 1.0 / dt_s
    rate = min(hz, 1.0)
    scn = load_scenario(SCENARIO, [aoa_override(alpha_deg), f"run.tick_hz={hz:g}",
                                   f"output.truth_rate_hz={rate:g}", f"output.fsw_rate_hz={rate:g}"])
    summary = run_scenario(scn, RunOptions(out_dir=tmp_path / f"a{alpha_deg}_dt{dt_s}", quiet=True, report=False))
    return summary


def lift_normal_to_velocity_fall_time_s(alpha_deg: float, dt_s: float = 1.0) -> float:
    """The thesis's point-mass model (seed extract 002 §2.9) with the wing's lift normal
    to the velocity in the orbit plane, integrated by classical RK4 with the density
    evaluated at each stage; same constants as the plant (mu, J2 of EGM96 are within
    2e-7 and 1e-5 of the thesis's, which changes nothing at 1 s resolution)."""
    mu, r_e, j2 = 398600.436e9, 6378.137e3, 1.082635666551098e-3
    c_l, c_d = (float(c) for c in specular_plate_coefficients(math.radians(alpha_deg)))
    cda_body, a_w = 0.8 * 0.0288, 0.0648
    j = np.array([0.0, 0.0, j2])
    g = np.empty(3)

    def f(x):
        r, v = x[:3], x[3:]
        accel_zonal_kernel(r[0], r[1], r[2], mu, r_e, j, g)
        rn, vn = np.linalg.norm(r), np.linalg.norm(v)
        q = 0.5 * 1.3 * math.exp(-(rn - r_e) / 8.5e3) * vn * vn      # Eq. 2.1 (kg/m^3), 1 kg
        up = np.cross(v, np.cross(r, v))
        up /= np.linalg.norm(up)
        return np.concatenate([v, g - (cda_body + a_w * c_d) * q * v / vn + c_l * a_w * q * up])

    a, e, inc = r_e + 150e3, 1e-4, math.radians(1e-4)
    p = a * (1 - e * e)
    v0 = math.sqrt(mu / p) * (1 + e)
    x = np.array([p / (1 + e), 0.0, 0.0, 0.0, v0 * math.cos(inc), v0 * math.sin(inc)])
    t, t_stop = 0.0, 4 * math.pi * math.sqrt(a**3 / mu)
    while t < t_stop and np.linalg.norm(x[:3]) > r_e + 50e3:
        k1 = f(x); k2 = f(x + dt_s / 2 * k1); k3 = f(x + dt_s / 2 * k2); k4 = f(x + dt_s * k3)
        x = x + dt_s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt_s
    return t


@pytest.mark.parametrize("alpha_deg", sorted(TABLE_3_3))
def test_fall_time_table_3_3_on_the_bench(tmp_path, alpha_deg):
    """Table 3.3 within 1 %; measured 1603 / 2136 / 3608 s (0 / +0.19 / +0.89 %), and
    within 5 s of the lift-normal-to-velocity reference (1603 / 2132 / 3607 s)."""
    s = bench_fall_time_s(tmp_path, alpha_deg)
    assert s["end_reason"] == "reentry"
    t = fall_time_s(s)
    assert t == pytest.approx(TABLE_3_3[alpha_deg], rel=0.01)
    assert abs(t - lift_normal_to_velocity_fall_time_s(alpha_deg)) <= 5.0


@pytest.mark.parametrize("dt_s", sorted(TABLE_3_1))
def test_step_study_table_3_1_on_the_bench(tmp_path, dt_s):
    """Table 3.1 (no lift): 1610 s at dt = 10 s and 1605 s at dt = 5 s, reproduced exactly
    (the orbit time is a whole number of steps)."""
    t = fall_time_s(bench_fall_time_s(tmp_path, 0.0, dt_s))
    assert t == pytest.approx(TABLE_3_1[dt_s], abs=0.5)


def test_lift_sign_and_l_over_d_of_the_pointing_error(tmp_path):
    """The pitch pointing error [0, 0, -alpha] gives upward lift: at alpha = 25 deg the
    wing's force after the first tick is along the plate normal with L/D = cot(25 deg)
    (specular plate, seed extract 002 §2.7), lift outward (away from the Earth).
    Reference: the analytic plate force 1/2 rho v^2 A C_N n, C_N = 4 sin^2(a)."""
    scn = load_scenario(SCENARIO, [aoa_override(25.0)])
    plant = build_plant(scn)
    plant.step()      # the orbit fidelity sets the flown attitude (with its error) each tick
    P = plant.P
    r, v = plant.com_state()
    F, _, _ = plant.applied_wrench()
    g = np.empty(3)   # the plant's own two-body + J2 about GCRF z, removed to leave the plate forces
    accel_zonal_kernel(r[0], r[1], r[2], P[forces.MU], P[forces.R_EQ], P[forces.J0:forces.J0 + 3].copy(), g)
    f_aero = F - P[forces.MASS] * g
    t_hat = v / np.linalg.norm(v)
    n_hat = np.cross(t_hat, np.cross(r, v))
    n_hat /= np.linalg.norm(n_hat)
    drag, lift = -f_aero @ t_hat, f_aero @ n_hat
    rho = 1.3 * math.exp(-(np.linalg.norm(r) - 6378.137e3) / 8.5e3)
    q = 0.5 * rho * float(v @ v)
    # the angle between the flow and the wing (normal body +y) in the attitude held over the
    # tick: 25 deg at the tick start, the velocity has turned by n dt = 0.07 deg since
    a = math.asin(abs(plant.attitude_matrix()[:, 1] @ t_hat))
    assert a == pytest.approx(math.radians(25.0), abs=math.radians(0.1))
    assert lift > 0.0
    assert lift == pytest.approx(q * 0.0648 * 4 * math.sin(a) ** 2 * math.cos(a), rel=1e-3)
    assert drag == pytest.approx(q * (0.8 * 0.0288 + 0.0648 * 4 * math.sin(a) ** 3), rel=1e-3)
