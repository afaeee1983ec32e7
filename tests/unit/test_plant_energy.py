"""The truth's specific energy (the `energy_m2ps2` column and the energy-error figures)
is taken in the gravity model the scenario chose, so that it is constant where the
plant conserves energy. Reference: the conservation of E = v²/2 - U under a
time-independent conservative field (any mechanics text; seed thesis 000 Eq. 4 for
the zonal case), the bound being the RK4 truncation error at a 10 s step."""

from __future__ import annotations

import numpy as np
import pytest

from plant.environment.gravity import potential_sh, load_jgm3, specific_energy_zonal
from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant, specific_energy_at
from plant.spacecraft import load_spacecraft

R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])        # seed 000 Phase II start (extract-000 §7)
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
# RK4 at a 10 s step keeps E to ~0.02 m²/s² over a day on this 213 km orbit (h^4 scaling:
# ~2e-6 at the seed's 1 s); the bound leaves a factor 2.5
DRIFT_BOUND_M2PS2 = 0.05


def _plant(gravity: str, pole: str = "eci", **kw) -> Plant:
    env = EnvironmentConfig(gravity=gravity, pole_frame=pole, atmosphere="none", magnetic_model="none",
                            srp=False, eclipse="none", **kw)
    return Plant(load_spacecraft("spacecraft/3u.toml"), env, EPOCH, R0, V0, tick_us=10_000_000, fidelity="orbit")


def _day(p: Plant):
    e, old = [], []
    for _ in range(288):                      # every 5 min over one day
        r, v = p.com_state()
        e.append(p.specific_energy_m2ps2(r, v))
        old.append(float(specific_energy_zonal(r, v)))
        p.step_many(30)
    return np.array(e), np.array(old)


@pytest.mark.parametrize("gravity, kw, old_span_min", [
    ("zonal", {"zonal_degree": 2}, 100.0),    # J2 only: the J2-J6 column swung by 152 m²/s²
    ("pointmass", {}, 1e4),                   # point mass: by 56 000 m²/s²
])
def test_energy_is_constant_in_the_scenarios_own_gravity(gravity, kw, old_span_min):
    e, old = _day(_plant(gravity, **kw))
    assert np.ptp(e) < DRIFT_BOUND_M2PS2
    assert np.ptp(old) > old_span_min            # what the J2-J6 formula made of the same orbit


def test_zonal_about_the_true_pole_keeps_its_energy():
    # the plant's zonal terms about the CIP (pole_frame = "true", the quick-start's):
    # J2-J6 about GCRF z swings by ~360 m²/s² a day on this orbit, the pole of date's
    # energy moves only with the pole's precession (0.14"/day)
    e, old = _day(_plant("zonal", pole="true"))
    assert np.ptp(e) < DRIFT_BOUND_M2PS2
    assert np.ptp(old) > 100.0


def test_default_j2_to_j6_about_gcrf_z_is_unchanged_bit_for_bit():
    # the seed scenarios' model: the column stays what specific_energy_zonal gave
    p = _plant("zonal", zonal_degree=6)
    for _ in range(5):
        r, v = p.com_state()
        assert p.specific_energy_m2ps2(r, v) == float(specific_energy_zonal(r, v))
        p.step_many(97)


def test_harmonics_energy_is_the_potential_at_the_instant():
    # spherical harmonics rotate with the Earth (E is not conserved; the Jacobi integral
    # is): the value is v²/2 - U(ITRF position now), with gravity.potential_sh as reference
    p = _plant("sh", pole="true", sh_degree=8)
    p.step_many(17)
    r, v = p.com_state()
    field = load_jgm3(8)
    u = potential_sh(p.R_itrf_gcrf @ r, field)
    # the plant's Earth-fixed frame is C on a 60 s grid with the ERA exact (5e-15 rad)
    assert p.specific_energy_m2ps2(r, v) == pytest.approx(0.5 * v @ v - u, abs=1e-6)


@pytest.mark.parametrize("gravity, pole, kw", [
    ("zonal", "eci", {"zonal_degree": 6}), ("zonal", "eci", {"zonal_degree": 2}), ("pointmass", "eci", {}),
    ("zonal", "true", {"zonal_degree": 6}), ("sh", "true", {"sh_degree": 8}), ("sh", "eci", {"sh_degree": 8}),
])
def test_target_energy_uses_the_same_model_and_frames_as_the_plant(gravity, pole, kw):
    p = _plant(gravity, pole=pole, **kw)
    e_plant = p.specific_energy_m2ps2(R0, V0)
    e_at = specific_energy_at(p.env, EPOCH, R0, V0)
    # the plant interpolates C on its 60 s grid: 5e-15 rad, ~1e-8 m²/s² of the potential
    assert e_at == pytest.approx(e_plant, abs=1e-6)
