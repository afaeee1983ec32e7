"""Passive weathercock stability of the 3U at seed 000's Phase II altitude (~210 km).

Reference: seed thesis 000 relies on it (extract-000 §4.4 and the vehicle table: "passive
weathercock stability in Phase II, centre of pressure behind the CoM"); the physics is
the aerodynamic restoring moment of a body whose centre of pressure lies behind its
centre of mass (Wertz 1978, §17.2: aerodynamic torque -> stable about the wind when the
CoP is aft). The opposite arrangement (panels moved forward of the CoM, the same
spacecraft otherwise) must NOT be stable: that is what makes the first check able to fail.
Start: the seed 000 Phase II state (extract-000 §7, h = 213 km), uncontrolled, long axis
25 deg off the relative wind, the seed-000-calibrated density table.
"""

from __future__ import annotations

import math

import numpy as np

from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant, quat_from_matrix
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
EPOCH = Epoch.from_iso("2025-03-20T12:00:00Z")
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
ENV = EnvironmentConfig(atmosphere="table", magnetic_torque=False, field_cadence_s=60.0)
OMEGA_E = np.array([0.0, 0.0, 7.292115e-5])
T_ORBIT_S = 5300.0


def _wind_angles_deg(spec, n_orbits=2.0, tick_us=500_000):
    """Angle between body +z and the relative wind, every 10 s."""
    v_rel = V0 - np.cross(OMEGA_E, R0)
    z = v_rel / np.linalg.norm(v_rel)
    x = np.cross(R0, V0)
    x -= (x @ z) * z                           # the wind is ~3 deg out of the orbit plane
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    off = math.radians(25.0)
    # 25 deg about the body x axis (orbit normal): the nose pitched towards +y
    zb = math.cos(off) * z + math.sin(off) * y
    yb = np.cross(zb, x)
    q0 = quat_from_matrix(np.column_stack([x, yb, zb]))
    p = Plant(spec, ENV, EPOCH, R0, V0, q_ib=q0, w_body_radps=[0.0, 0.0, 0.0], tick_us=tick_us)
    angles = []
    every = int(10e6 / tick_us)
    for k in range(int(n_orbits * T_ORBIT_S * 1e6 / tick_us)):
        if k % every == 0:
            r, v = p.com_state()
            w = v - np.cross(OMEGA_E, r)
            zb_i = p.attitude_matrix()[:, 2]
            angles.append(math.degrees(math.acos(np.clip(zb_i @ w / np.linalg.norm(w), -1, 1))))
        p.step()
    return np.array(angles)


def test_cop_behind_com_oscillates_about_the_wind_without_tumbling():
    a = _wind_angles_deg(SPEC)
    assert abs(a[0] - 25.0) < 1e-6
    assert a.max() < 45.0                      # bounded: never near broadside (90 deg), no tumble
    # it swings through the wind: well below the start, then back up (an oscillation)
    assert a.min() < 10.0
    minima = np.sum((a[1:-1] < a[:-2]) & (a[1:-1] < a[2:]) & (a[1:-1] < 15.0))
    maxima = np.sum((a[1:-1] > a[:-2]) & (a[1:-1] > a[2:]) & (a[1:-1] > 15.0))
    assert minima >= 3 and maxima >= 2, (minima, maxima)


def test_cop_ahead_of_com_is_not_stable():
    data = SPEC.model_dump()
    for p in data["plates"]:
        p["cp_m"][2] = +0.12                   # panels moved to the front face
        p["hinge_m"][2] = +0.17
    data["bus"]["com_offset_m"] = [0.0, 0.0, -0.02]
    ahead = type(SPEC).model_validate(data)
    a = _wind_angles_deg(ahead, n_orbits=1.0)
    assert a.max() > 90.0
