"""The report's key-instant pictures show the Sun, velocity, nadir and thrust arrows.

References: the directions are computed here independently of the code under test
(scipy's Rotation for the body-to-inertial turn of the Sun and thrust directions,
nadir = -r/|r|); the pictures are checked against the arrow colours of plant.render
and against where each arrow must appear on screen, from the camera of plant.render
(a free camera looking at the origin from azimuth 135 deg, elevation -25 deg, so a
direction d is drawn towards (d . right, -d . up) in image coordinates). Where no
headless OpenGL back-end works, the picture test is skipped with the reason.
"""

from __future__ import annotations

import math

import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from bench.outputs.pictures import key_instant_marks, render_run_pictures
from plant.render import CAMERA
from plant.spacecraft import load_spacecraft

SPEC = load_spacecraft("spacecraft/3u.toml")
Q_TURNED = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])


def _truth(q_ib, thrust_N, sun_b, r_eci_m, v_eci_mps) -> pd.DataFrame:
    rows = []
    for k, f in enumerate(thrust_N):
        row = {"t_s": 10.0 * k, **{f"q_ib_{a}": float(q_ib[i]) for i, a in enumerate("wxyz")}}
        for name, v in (("sun_body_unit", sun_b), ("r_eci_m", r_eci_m), ("v_eci_mps", v_eci_mps)):
            row.update({f"{name}_{a}": float(v[i]) for i, a in enumerate("xyz")})
        row["thrust_N_0"] = float(f)
        rows.append(row)
    return pd.DataFrame(rows)


def _to_inertial(q_ib, v_body):
    w, x, y, z = q_ib
    return Rotation.from_quat([x, y, z, w]).apply(v_body)   # scipy is scalar-last


def test_marks_are_sun_velocity_nadir_and_thrust_when_firing():
    sun_b = np.array([0.6, 0.0, 0.8])
    r = np.array([7.0e6, -1.0e6, 0.5e6])
    v = np.array([100.0, 7500.0, 200.0])
    q, marks = key_instant_marks(_truth(Q_TURNED, [1.2e-3, 0.0], sun_b, r, v), SPEC)
    assert q.shape == (2, 4)
    on, off = marks
    d_body = SPEC.thrusters[0].force_direction_body()
    for sun_i, v_i, nadir_i, _ in marks:
        np.testing.assert_allclose(sun_i, _to_inertial(Q_TURNED, sun_b), atol=1e-12)
        np.testing.assert_allclose(np.asarray(v_i) / np.linalg.norm(v_i), v / np.linalg.norm(v), atol=1e-12)
        np.testing.assert_allclose(nadir_i, -r / np.linalg.norm(r), atol=1e-12)
    np.testing.assert_allclose(on[3], _to_inertial(Q_TURNED, d_body / np.linalg.norm(d_body)), atol=1e-12)
    assert off[3] is None                        # not firing: no thrust arrow


def _screen_direction(d):
    """Where direction d points in the image (x right, y down) for plant.render's camera."""
    az, el = math.radians(CAMERA["azimuth"]), math.radians(CAMERA["elevation"])
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    s = np.array([np.dot(d, right), -np.dot(d, up)])
    return s / np.linalg.norm(s)


def _colour_mask(img, kind):
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    ratio = g / np.maximum(r, 1e-6)
    return {
        "sun": (r > 0.5) & (b < 0.3 * r) & (ratio > 0.75) & (ratio < 1.1),
        "velocity": (r > 0.4) & (b > 0.4) & (g < 0.35 * np.minimum(r, b)),
        "nadir": (g > 0.4) & (b > 0.4) & (r < 0.35 * np.minimum(g, b)),
        "thrust": (r > 0.5) & (b < 0.25 * r) & (ratio > 0.25) & (ratio < 0.65),
    }[kind]


def test_key_instant_pictures_draw_each_arrow_where_it_points(tmp_path):
    # identity attitude (the 3U's thruster pushes +z: up on screen); the Sun to the right,
    # the velocity to the left and the nadir down, none along another arrow
    s = math.sqrt(0.5)
    sun_i, v_i, r_i = np.array([s, s, 0.0]), np.array([-s, -s, 0.0]), np.array([0.0, 0.0, 7.0e6])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    _truth(q, [1.2e-3, 0.0], sun_i, r_i, v_i * 7500.0).to_parquet(tmp_path / "truth.parquet")
    render_run_pictures(tmp_path, SPEC)
    if (tmp_path / "render_unavailable.txt").exists():
        pytest.skip(f"rendering not available on this machine: {(tmp_path / 'render_unavailable.txt').read_text()}")
    firing, coasting = (matplotlib.image.imread(tmp_path / f"render_00{k}.png")[..., :3] for k in (0, 1))
    h, w = firing.shape[:2]
    centre = np.array([w / 2.0, h / 2.0])
    thrust_i = SPEC.thrusters[0].force_direction_body()
    expected = {"sun": sun_i, "velocity": v_i, "nadir": -r_i / np.linalg.norm(r_i), "thrust": thrust_i}
    for kind, d in expected.items():
        mask = _colour_mask(firing, kind)
        assert mask.sum() > 40, f"{kind} arrow not drawn ({mask.sum()} pixels of its colour)"
        ys, xs = np.nonzero(mask)
        toward = np.array([xs.mean(), ys.mean()]) - centre
        cos = float(np.dot(toward / np.linalg.norm(toward), _screen_direction(d)))
        assert cos > math.cos(math.radians(25.0)), f"{kind} arrow drawn towards {toward}, expected {_screen_direction(d)}"
    assert _colour_mask(coasting, "thrust").sum() < 10      # no thrust, no thrust arrow
    assert _colour_mask(coasting, "sun").sum() > 40         # the others stay
