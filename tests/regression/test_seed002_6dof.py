"""Seed thesis 002 beyond the thesis: scenarios/seed002_lift_6dof.toml, the wing on a
rigid body in the 6dof fidelity, Sentman's diffuse model, NRLMSIS 2.1, free attitude.

The thesis has no number for this (Bickett 2019 flies a point mass with a specular
plate and an exponential atmosphere), so the references are independent ones:

- the fall time 150 -> 50 km with the attitude held at alpha = 0 (the orbit fidelity
  on the same file) against a point mass integrated here with classical RK4 at 1 s,
  two-body + J2 (EGM96, J2 = 1.0826266836e-3), NRLMSIS 2.1 straight from pymsis at
  each step, and the drag of the 6U at zero incidence from Sentman's closed form for
  flat plates at normal and grazing incidence (Sentman 1961; Moe & Moe 2005, eqs. for
  the diffuse flat plate): C_D A = 2 [A_front (1 + 1/(2 s^2) + (sqrt(pi)/2) v_re/V)
  + A_grazing / (2 s sqrt(pi))];
- the pitch oscillation of the free body at 150 km against the period of a conservative
  oscillator in the wing's restoring moment, from the same closed form (the box is
  symmetric about the centre of mass and adds no moment): with gamma = -sin(alpha)
  the incidence of the wing's +y face, F_y = -rho V^2 A_w [Gamma_+(gamma) u_y
  + erf(s gamma)/(2 s^2) + (sqrt(pi)/2)(v_re/V) gamma], Gamma_+ = gamma erf(s gamma)
  + exp(-s^2 gamma^2)/(s sqrt(pi)) (both faces of the two-sided plate), and
  T = 4 int_0^A dalpha / sqrt(2 (W(A) - W(alpha)) / I_xx), W the moment's work;
- the free fall against the fixed-attitude falls: an undamped oscillation about
  alpha = 0 only adds drag, so the free body comes down sooner than at alpha = 0.
"""

from __future__ import annotations

import math

import erfa
import numpy as np
import pymsis
import pytest
from scipy import integrate

from bench.outputs.metrics import wind_angles_deg
from bench.run.runner import RunOptions, run_scenario
from bench.scenario import load_scenario
from bench.validation.cases import REPO, seed002_held_attitude

SCENARIO = REPO / "scenarios" / "seed002_lift_6dof.toml"
K_B = 1.380649e-23
AMU = 1.66053906660e-27
# pymsis output order N2, O2, O, He, H, Ar, N, anomalous O, NO (pymsis docs)
SPECIES_AMU = np.array([28.0134, 31.9988, 15.9994, 4.002602, 1.00794, 39.948, 14.0067, 15.9994, 30.0061])
# the spacecraft of spacecraft/seed002_wing_6dof.toml, as its header describes it
A_FRONT_M2 = 0.24 * 0.12
A_GRAZING_M2 = 2 * 0.12 * 0.36 + 2 * 0.24 * 0.36 + 4 * 0.0324   # box sides and both faces of both panels
A_WING_M2 = 0.0648
WING_ARM_M = 0.09                  # panels' centre of pressure behind the centre of mass
I_XX_KGM2 = 1.0 / 12.0 * (0.12 ** 2 + 0.36 ** 2)
ACC, T_WALL_K = 0.93, 300.0
F107, AP = 150.0, 15.0
EPOCH_JD = 2460755.0               # 2025-03-20T12:00:00Z (erfa.dtf2d)


def _run(tmp_path, name: str, overrides=()) -> tuple[dict, object]:
    import pandas as pd
    scn = load_scenario(SCENARIO, list(overrides))
    out = tmp_path / name
    summary = run_scenario(scn, RunOptions(out_dir=out, quiet=True, report=False))
    return summary, pd.read_parquet(out / "truth.parquet")


@pytest.fixture(scope="module")
def free_fall(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("seed002_6dof"), "free")


@pytest.fixture(scope="module")
def held_alpha0(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("seed002_6dof_a0"), "a0", seed002_held_attitude(0.0))


def _msis(t_s: float, r_eci_m: np.ndarray) -> tuple[float, float, float]:
    """Density, temperature and mean molecular mass at a GCRF position: longitude from
    the Earth rotation angle (erfa.era00, UT1 = UTC), latitude geocentric (the orbit is
    equatorial), altitude |r| - 6378.137 km as the scenario asks."""
    jd = EPOCH_JD + t_s / 86400.0
    era = erfa.era00(jd, 0.0)
    lon = math.degrees(math.atan2(r_eci_m[1], r_eci_m[0]) - era) % 360.0
    rn = float(np.linalg.norm(r_eci_m))
    lat = math.degrees(math.asin(r_eci_m[2] / rn))
    date = np.datetime64("2025-03-20T12:00:00") + np.timedelta64(int(round(t_s * 1e6)), "us")
    out = pymsis.calculate(np.array([date]), np.array([lon]), np.array([lat]), np.array([(rn - 6378137.0) / 1e3]),
                           np.array([F107]), np.array([F107]), np.full((1, 7), AP), version=2.1)[0]
    n = np.nan_to_num(out[1:10])
    return float(out[0]), float(out[10]), float(n @ SPECIES_AMU * AMU / n.sum())


def _v_re_ratio(v2: float, m_kg: float) -> float:
    """Sentman's re-emission speed over V (Moe & Moe 2005)."""
    return math.sqrt(0.5 * (1.0 + ACC * (4.0 * K_B * T_WALL_K / (m_kg * v2) - 1.0)))


def _speed_ratio(v: float, t_k: float, m_kg: float) -> float:
    return v / math.sqrt(2.0 * K_B * t_k / m_kg)


def point_mass_fall_time_alpha0_s() -> float:
    """Fall time 150 -> 50 km of the 6U at zero incidence as a point mass (module doc)."""
    mu, r_e, j2 = 3.986004415e14, 6378136.3, 1.0826266836e-3
    w_e = np.array([0.0, 0.0, 7.292115e-5])
    # seed 002 Table 3.2 orbit, from its elements (Vallado 4th ed., Algorithm 10)
    a, e, inc = 6528.137e3, 1e-4, math.radians(1e-4)
    p = a * (1 - e * e)
    r = np.array([p / (1 + e), 0.0, 0.0])
    v = math.sqrt(mu / p) * np.array([0.0, (1 + e) * math.cos(inc), (1 + e) * math.sin(inc)])
    x = np.concatenate([r, v])

    def accel(x, rho, cda):
        r, v = x[:3], x[3:]
        rn = np.linalg.norm(r)
        zr2 = (r[2] / rn) ** 2
        k = -1.5 * j2 * mu * r_e ** 2 / rn ** 5
        a_g = -mu * r / rn ** 3 + k * r * np.array([1 - 5 * zr2, 1 - 5 * zr2, 3 - 5 * zr2])
        v_rel = v - np.cross(w_e, r)
        return np.concatenate([v, a_g - 0.5 * rho * cda * np.linalg.norm(v_rel) * v_rel])

    dt, t = 1.0, 0.0
    while t < 20000.0:
        rho, t_k, m_kg = _msis(t, x[:3])
        v_rel = x[3:] - np.cross(w_e, x[:3])
        v2 = float(v_rel @ v_rel)
        s = _speed_ratio(math.sqrt(v2), t_k, m_kg)
        cda = 2.0 * (A_FRONT_M2 * (1.0 + 1.0 / (2 * s * s) + 0.5 * math.sqrt(math.pi) * _v_re_ratio(v2, m_kg))
                     + A_GRAZING_M2 / (2.0 * s * math.sqrt(math.pi)))
        k1 = accel(x, rho, cda)
        k2 = accel(x + 0.5 * dt * k1, rho, cda)
        k3 = accel(x + 0.5 * dt * k2, rho, cda)
        k4 = accel(x + dt * k3, rho, cda)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        if np.linalg.norm(x[:3]) - 6378137.0 < 50e3:
            return t
    return math.nan


def wing_moment_per_rho_v2(alpha: float, s: float, v_re: float) -> float:
    """Pitching moment about body x (N m per unit rho V^2) of the two rear panels at
    angle of attack alpha (module doc): M_x = -r_z F_y with r_z = -WING_ARM_M."""
    g = -math.sin(alpha)
    u_y = -math.sin(alpha)
    gamma_both = g * math.erf(s * g) + math.exp(-(s * g) ** 2) / (s * math.sqrt(math.pi))
    n_both = math.erf(s * g) / (2 * s * s) + 0.5 * math.sqrt(math.pi) * v_re * g
    f_y = -A_WING_M2 * (gamma_both * u_y + n_both)
    return WING_ARM_M * f_y


def test_fall_time_alpha0_against_point_mass_sentman(held_alpha0):
    """Attitude held at alpha = 0 (orbit fidelity of the same file): the bench's fall
    time within 1 % of the independent point-mass integration (module doc; 2727 s
    against 2712 s when written). The
    bench refreshes the density every 10 s and scales it by the local scale height in
    between, and its altitude and longitude come from the full GCRF -> ITRF chain."""
    summary, _ = held_alpha0
    assert summary["end_reason"] == "reentry"
    t_bench = summary["metrics"]["fall_time_s"]
    t_ref = point_mass_fall_time_alpha0_s()
    assert t_bench == pytest.approx(t_ref, rel=0.01)


def test_free_pitch_oscillation_period_at_150_km(free_fall):
    """Free body, first 150 s at ~149 km: it starts at alpha = 25 deg at rest in the
    orbit frame and swings through alpha = 0 (a stable trim, no tumbling). The period
    between zero crossings of alpha matches the conservative oscillator in the closed-
    form wing moment (module doc) within 2 % (37.5 s against 37.7 s when written); the
    turning points stay within 0.5 deg of 25 deg (free-molecular flow damps almost
    nothing over a few swings)."""
    _, truth = free_fall
    alpha = np.radians(wind_angles_deg(truth)[0])
    t = truth["t_s"].to_numpy()
    k = t <= 150.0
    a, tt = alpha[k], t[k]
    z = np.nonzero(np.diff(np.sign(a)))[0]
    # interpolated crossing times, then the mean period from the first to the last
    tz = tt[z] - a[z] * (tt[z + 1] - tt[z]) / (a[z + 1] - a[z])
    period_bench = 2.0 * (tz[-1] - tz[0]) / (len(tz) - 1)
    r0 = truth[["r_eci_m_x", "r_eci_m_y", "r_eci_m_z"]].to_numpy()[0]
    v0 = truth[["v_eci_mps_x", "v_eci_mps_y", "v_eci_mps_z"]].to_numpy()[0]
    v_rel = v0 - np.cross([0.0, 0.0, 7.292115e-5], r0)
    rho, t_k, m_kg = _msis(60.0, r0)
    v2 = float(v_rel @ v_rel)
    s, v_re = _speed_ratio(math.sqrt(v2), t_k, m_kg), _v_re_ratio(v2, m_kg)
    amp = math.radians(25.0)

    # alpha is a pitch of -alpha about body x: I alpha'' = -M_x(alpha), and M_x > 0 for
    # alpha > 0 (the rear panels restore), so the potential is W(x) = int_0^x M_x dalpha
    def work(x):
        return integrate.quad(lambda b: wing_moment_per_rho_v2(b, s, v_re) * rho * v2, 0.0, x)[0]

    w_a = work(amp)
    quarter = integrate.quad(lambda b: 1.0 / math.sqrt(max(2.0 * (w_a - work(b)) / I_XX_KGM2, 1e-300)),
                             0.0, amp, limit=200)[0]
    period_ref = 4.0 * quarter
    assert len(tz) >= 6
    assert period_bench == pytest.approx(period_ref, rel=0.02)
    peaks = [np.max(np.abs(a[z[i]:z[i + 1] + 1])) for i in range(len(z) - 1)]
    assert np.degrees(np.max(np.abs(np.array(peaks) - amp))) < 0.5


def test_free_fall_sooner_than_held_alpha0_and_trims(free_fall, held_alpha0):
    """The free body oscillates about alpha = 0 with a shrinking amplitude (the swing's
    action is kept while the restoring moment grows with rho V^2: below 5 deg by
    86 km) and never tumbles (|alpha| <= 25 deg, the starting value); the extra drag of
    the swing brings it down sooner than the body held at alpha = 0, by less than the
    ratio of the mean drag areas over a swing (~1.4, closed form at 25 deg)."""
    s_free, truth = free_fall
    s_a0, _ = held_alpha0
    assert s_free["end_reason"] == "reentry"
    m = s_free["metrics"]
    assert m["aoa_abs_max_deg"] <= 25.0 + 1e-6
    assert abs(m["aoa_mean_deg"]) < 1.0
    alpha = wind_angles_deg(truth)[0]
    h = truth["altitude_m"].to_numpy()
    assert np.max(np.abs(alpha[h < 86e3])) < 5.0
    t_free, t_a0 = m["fall_time_s"], s_a0["metrics"]["fall_time_s"]
    assert t_a0 / 1.4 < t_free < t_a0
