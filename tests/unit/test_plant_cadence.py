"""The plant's tick-time shortcuts against the full evaluation they replace.

References: ERFA (SOFA iauUtctai / iauTaiutc through plant.environment.time.Epoch) for
the compiled UTC clock, across the 2016-12-31 leap second (IERS Bulletin C 52) where
the UTC day lasts 86401 s; NRLMSIS 2.1 through pymsis, called at every second of an
orbit, for the density cadence (10 s refresh, carried by the local scale height in
between: the error is measured here and quoted in plant/plant.py); the WMM2025 series
evaluated at every tick for the field cadence; the frames cache is measured in
tests/unit/test_env_time_frames.py.
"""

from __future__ import annotations

import math

import numpy as np
import pymsis

from plant import forces
from plant.environment import atmosphere
from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
NO_FIELD = EnvironmentConfig(magnetic_model="none", atmosphere="none")


def test_compiled_utc_clock_matches_erfa_across_a_leap_second():
    epoch = Epoch.from_iso("2016-12-31T23:59:30Z")
    p = Plant(SPEC, NO_FIELD, epoch, R0, V0, fidelity="orbit", tick_us=250_000)
    worst = 0.0
    for _ in range(240):                      # 60 s: 23:59:30 -> 23:59:60 -> 00:00:29
        p.step()
        u1, u2 = epoch.jd_utc_parts(p.t_us)
        got = (p.P[forces.JD_U1] - u1) + (p.P[forces.JD_U2] - u2)
        worst = max(worst, abs(got))
    assert worst * 86400.0 < 1e-9             # s: below a nanosecond everywhere, leap second included
    # and the leap second really is inside: 23:59:60.5 UTC exists, 1 s after 23:59:59.5
    u1, u2 = epoch.jd_utc_parts(30_500_000)
    assert u2 > 0.99999 and u1 == 2457753.5


def test_density_cadence_error_along_an_orbit():
    """MSIS every 10 s, rho0 exp(-(h - h0)/H) in between, against MSIS every second."""
    env = EnvironmentConfig(atmosphere="msis")
    epoch = Epoch.from_iso("2025-03-20T12:00:00Z")
    p = Plant(SPEC, env, epoch, R0, V0, fidelity="orbit")
    rows = []
    for k in range(5300):                     # one orbit, sampled every second
        P = p.P
        r = P[forces.R_ECI:forces.R_ECI + 3]
        h = np.linalg.norm(r) - P[forces.R_ALT]
        rho_used = P[forces.RHO0] * math.exp(-(h - P[forces.H0]) / P[forces.HSCALE])
        lat, lon, alt = p.llh
        rows.append((p.jd_utc, math.degrees(lat), math.degrees(lon), alt, rho_used))
        p.step_many(10)
    a = np.array(rows)
    spec = atmosphere.MsisAtmosphere(150.0, 150.0, 15.0)
    n = len(a)
    raw = pymsis.calculate(atmosphere.datetime64_from_jd_utc(a[:, 0]), a[:, 2], a[:, 1], a[:, 3] / 1e3,
                           np.full(n, spec.f107_sfu), np.full(n, spec.f107a_sfu), np.full((n, 7), spec.ap),
                           version=spec.version)
    rel = np.abs(a[:, 4] / raw[:, 0] - 1.0)
    assert rel.max() < 1e-2, rel.max()        # measured 0.60 % max, 0.10 % median (plant/plant.py)
    assert np.median(rel) < 2e-3, np.median(rel)
    assert rel[::10].max() < 1e-12            # at the refresh ticks it is MSIS itself


def test_field_every_tick_equals_the_series_and_a_cadence_holds_it():
    epoch = Epoch.from_iso("2025-03-20T12:00:00Z")
    every = Plant(SPEC, EnvironmentConfig(atmosphere="none"), epoch, R0, V0, fidelity="orbit")
    held = Plant(SPEC, EnvironmentConfig(atmosphere="none", field_cadence_s=1.0), epoch, R0, V0, fidelity="orbit")
    for k in range(25):
        every.step()
        held.step()
        if k % 10 == 9:                       # t = 1, 2 s ... : both just refreshed
            np.testing.assert_array_equal(every.b_eci_nT, held.b_eci_nT)
    # in between, the held field lags by up to one cadence: ~ |dB/dt| * 1 s (~10 nT/s at LEO)
    d = np.linalg.norm(every.b_eci_nT - held.b_eci_nT)
    assert 0.0 < d < 50.0


def test_batch_evaluator_equals_the_tick_path_at_the_plant_state():
    """Plant.evaluate_states (field, shadow and wrench recomputed per state) against the
    tick path (env_update's field and shadow, the kernel at the plant's state): the same
    numbers, and a state moved by 100 km sees a different field (it is evaluated there)."""
    epoch = Epoch.from_iso("2025-03-20T12:00:00Z")
    p = Plant(SPEC, EnvironmentConfig(), epoch, R0, V0, q_ib=[0.9, 0.1, -0.3, 0.2])
    p.command_dipole([0.1, 0.1, -0.1])
    for _ in range(3):
        p.step()
    t = p.truth()
    F, T, B = p.evaluate_states(t.r_eci_m[None], t.v_eci_mps[None], t.q_ib[None])
    F_ref, T_ref, _ = p.applied_wrench()
    np.testing.assert_allclose(F[0], F_ref, rtol=1e-12)
    np.testing.assert_allclose(T[0], T_ref, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(B[0], t.b_body_nT, rtol=1e-12)
    r2 = t.r_eci_m + np.array([1e5, 0.0, 0.0])
    _, _, B2 = p.evaluate_states(r2[None], t.v_eci_mps[None], t.q_ib[None])
    assert np.linalg.norm(B2[0] - B[0]) > 100.0          # nT: ~3 B dr / r ~ 1000 nT
