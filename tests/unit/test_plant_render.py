"""Offscreen rendering of the spacecraft (plant.render) on this machine.

Reference: the spacecraft's own MJCF geometry: a grey bus box and blue panels on a
black background, drawn by MuJoCo's renderer. A rendered picture must be non-blank
(many lit pixels, the bus grey and the panel blue both present) and change with the
attitude; where no headless OpenGL back-end works, the test is skipped with the
back-ends' own failure messages as the reason.
"""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest

from plant.render import RenderingUnavailable, render_views
from plant.spacecraft import load_spacecraft


def test_rendered_views_are_non_blank_and_follow_the_attitude(tmp_path):
    spec = load_spacecraft("spacecraft/3u.toml")
    states = [[1.0, 0.0, 0.0, 0.0], ([0.9, 0.1, -0.3, 0.2], [0.5, 1.0, 1.5])]
    try:
        paths = render_views(spec, states, tmp_path, prefix="view_", width=320, height=240)
    except RenderingUnavailable as err:
        pytest.skip(f"rendering not available on this machine: {err}")
    assert [p.name for p in paths] == ["view_000.png", "view_001.png"]
    images = [matplotlib.image.imread(p)[..., :3] for p in paths]
    for img in images:
        assert img.shape == (240, 320, 3)
        lit = img.max(axis=2) > 0.05
        assert 0.01 < lit.mean() < 0.9               # something drawn, not a flat fill
        grey = (np.abs(img[..., 0] - img[..., 2]) < 0.06) & (np.abs(img[..., 0] - img[..., 1]) < 0.02) & (img[..., 0] > 0.15)
        blue = (img[..., 2] > img[..., 0] + 0.1)
        assert grey.sum() > 100 and blue.sum() > 100
    assert np.abs(images[0] - images[1]).mean() > 0.01   # another attitude, another picture
