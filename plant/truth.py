"""The truth of one plant tick, as the sensors and the logs see it.

`TruthSample` is the one record the plant hands out each tick: what the spacecraft
really is and feels at that instant. Sensors (``sensors/``) turn it into device
counts; the bench logs it to ``truth.parquet``. It is an immutable named record of
numpy arrays and numbers (a `typing.NamedTuple`: fields are read by name, cannot be
reassigned, and the record is built in a fraction of a frozen dataclass's time, which
matters at one record per tick), so that it can be copied into a ring buffer (sensor
latency) and logged without touching the plant's MuJoCo state. The arrays the plant
hands out are fresh each tick (views of one new buffer), never the plant's own state.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False     # the shared default of the optional per-device fields


class TruthSample(NamedTuple):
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
    wheel_speed_radps: np.ndarray = _EMPTY  # (n,) wheel rates rel. to body
    wheel_torque_Nm: np.ndarray = _EMPTY    # (n,) applied motor torque
    thrust_N: np.ndarray = _EMPTY           # (k,) actual thrust per thruster
    mass_kg: float = 0.0
    altitude_m: float = 0.0
