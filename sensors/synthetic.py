"""Synthetic truth for exercising the sensors without a plant (tests, benchmarks).

`synthetic_truth` builds a `TruthSample` for a given tick from a fixed, plausible LEO
state (about 420 km, sunlit, a 50 µT field, three spinning wheels); any field can be
replaced by keyword. It is not a dynamics model: consecutive ticks differ only in the
clock fields unless the caller changes the others.
"""

from __future__ import annotations

import numpy as np

from plant.truth import TruthSample

JD_EPOCH_UTC = 2461000.5  # 2025-11-21 00:00 UTC, an arbitrary recent epoch


def synthetic_truth(tick: int, tick_us: int = 100_000, **fields) -> TruthSample:
    t_us = tick * tick_us
    values = dict(
        tick=tick, t_us=t_us, jd_utc=JD_EPOCH_UTC + t_us * 1e-6 / 86400.0,
        r_eci_m=np.array([6.798e6, 0.0, 0.0]), v_eci_mps=np.array([0.0, 4.7e3, 6.0e3]),
        r_ecef_m=np.array([3.1e6, 5.9e6, 1.2e6]), v_ecef_mps=np.array([-5.5e3, 2.3e3, 4.9e3]),
        q_ib=np.array([1.0, 0.0, 0.0, 0.0]), w_body_radps=np.array([0.01, -0.02, 0.03]),
        b_body_nT=np.array([2.1e4, -1.3e4, 3.6e4]), sun_body_unit=np.array([0.48, -0.36, 0.8]),
        sun_fraction=1.0, solar_flux_Wpm2=1361.0, f_ng_body_mps2=np.array([-2.0e-5, 1.0e-6, -3.0e-7]),
        wheel_speed_radps=np.array([120.0, -80.0, 35.0]), wheel_torque_Nm=np.zeros(3),
        thrust_N=np.zeros(0), mass_kg=4.0, altitude_m=4.2e5,
    )
    values.update(fields)
    return TruthSample(**values)
