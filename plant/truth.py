"""The truth of one plant tick, as the sensors and the logs see it.

`TruthSample` is the one record the plant hands out each tick: what the spacecraft
really is and feels at that instant. Sensors (``sensors/``) turn it into device
counts; the bench logs it to ``truth.parquet``. It is a plain frozen record of numpy
arrays so that it can be copied into a ring buffer (sensor latency) and logged
without touching the plant's MuJoCo state. `nonfinite_fields()` names the fields that
went NaN or infinite, which is how a diverged plant says what diverged.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np


@dataclass(frozen=True)
class TruthSample:
    tick: int                     # plant tick counter since the scenario epoch
    t_us: int                     # sim time since the scenario epoch, integer microseconds
    jd_utc: float                 # Julian date (UTC) of this instant (for GPS time, WMM date)
    r_eci_m: np.ndarray           # (3,) position, GCRF
    v_eci_mps: np.ndarray         # (3,) velocity, GCRF
    r_ecef_m: np.ndarray          # (3,) position, ITRF
    v_ecef_mps: np.ndarray        # (3,) velocity relative to the rotating Earth, ITRF
    q_ib: np.ndarray              # (4,) Hamilton [w,x,y,z], body -> inertial (v_i = q v_b q*)
    w_body_radps: np.ndarray      # (3,) body angular rate w.r.t. inertial, body frame
    b_body_nT: np.ndarray         # (3,) truth geomagnetic field in the body frame, nT
    sun_body_unit: np.ndarray     # (3,) unit vector spacecraft -> Sun, body frame
    sun_fraction: float           # 1 = full Sun, 0 = umbra, in between = penumbra
    solar_flux_Wpm2: float        # solar flux at the spacecraft's distance from the Sun
    f_ng_body_mps2: np.ndarray    # (3,) non-gravitational specific force (drag, lift, SRP, thrust), body
    wheel_speed_radps: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (n,) wheel rates rel. to body
    wheel_torque_Nm: np.ndarray = field(default_factory=lambda: np.zeros(0))    # (n,) applied motor torque
    thrust_N: np.ndarray = field(default_factory=lambda: np.zeros(0))           # (k,) actual thrust per thruster
    mass_kg: float = 0.0
    altitude_m: float = 0.0

    def nonfinite_fields(self) -> list[str]:
        """Names of the fields holding a NaN or an infinity, in declaration order."""
        out = []
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.all(np.isfinite(np.asarray(value, dtype=float))):
                out.append(f.name)
        return out
