"""The 3D views of a run: the marks in offscreen pictures, and `cubesat-bench view` under Xvfb.

Reference for where each arrow must be: a pinhole camera model written here from the
definition of MuJoCo's free camera (looking at `lookat` from `distance` along azimuth /
elevation, vertical field of view 45 deg, the model default), independent of MuJoCo's
renderer. Each arrow starts at the body origin; its tip is the body axis (columns of
R(q_ib)) times AXIS_LENGTH_M, or the Sun / velocity direction times DIRECTION_LENGTH_M,
in inertial axes (q_ib maps body to inertial vectors, DESIGN.md "Conventions"). A
picture passes when the pixel of each arrow's colour farthest from the projected origin
lies within TIP_PX of the projected tip. The truth table is written here: its rows name
the attitude and directions, so the expectation does not come from the code under test.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.scenario import REPO_ROOT, load_scenario
from plant.render import (AXIS_LENGTH_M, CAMERA, DIRECTION_LENGTH_M, RenderingUnavailable, render_animation,
                          render_views)
from plant.spacecraft import load_spacecraft

pytestmark = pytest.mark.timeout(240)

TIP_PX = 12          # an arrow's cone ends in a point; 12 px allows the rasterised edge and the shading
FOVY_DEG = 45.0      # MuJoCo's default <visual><global fovy>; plant.mjcf does not change it
XVFB = "/usr/bin/Xvfb"

# colour masks of the arrows (plant.render: x red, y green, z blue, Sun yellow, velocity magenta)
MASKS = {
    "x": lambda im: (im[..., 0] > 0.6) & (im[..., 1] < 0.25) & (im[..., 2] < 0.25),
    "y": lambda im: (im[..., 1] > 0.6) & (im[..., 0] < 0.25) & (im[..., 2] < 0.25),
    # (0, 0.3, 1) by its hue, so that its shaded tip counts; the panels (0.1, 0.2, 0.6) have red in them
    "z": lambda im: ((im[..., 0] < 0.03) & (im[..., 2] > 0.25) & (im[..., 1] > 0.15 * im[..., 2])
                     & (im[..., 1] < 0.45 * im[..., 2])),
    "sun": lambda im: (im[..., 0] > 0.6) & (im[..., 1] > 0.55) & (im[..., 2] < 0.2),
    "velocity": lambda im: (im[..., 0] > 0.6) & (im[..., 2] > 0.6) & (im[..., 1] < 0.25),
}

# 90 deg about z: body x -> inertial +y, body y -> inertial -x, body z -> inertial z
Q_90Z = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
SUN_BODY = [1.0, 0.0, 0.0]          # along body x, i.e. inertial +y at Q_90Z: checked as "sun" there
V_ECI_UNIT = [-1.0, 0.0, 0.0]


def project(point_i, width: int, height: int) -> np.ndarray:
    """Pixel (column, row) of an inertial point for the pictures' camera."""
    az, el = np.radians(CAMERA["azimuth"]), np.radians(CAMERA["elevation"])
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    eye = -CAMERA["distance"] * forward
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = np.asarray(point_i, float) - eye
    t = np.tan(np.radians(FOVY_DEG) / 2)
    x = d @ right / (d @ forward * t * width / height)
    y = d @ up / (d @ forward * t)
    return np.array([(x + 1) / 2 * width, (1 - y) / 2 * height])


def expected_tips(q_ib, sun_i, v_i) -> dict:
    w, x, y, z = q_ib
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    tips = {a: R[:, k] * AXIS_LENGTH_M for k, a in enumerate("xyz")}
    tips["sun"] = np.asarray(sun_i, float) / np.linalg.norm(sun_i) * DIRECTION_LENGTH_M
    tips["velocity"] = np.asarray(v_i, float) / np.linalg.norm(v_i) * DIRECTION_LENGTH_M
    return tips


def check_tips(image: np.ndarray, tips: dict, skip=()) -> dict:
    """Distance in px between each arrow's farthest pixel and its projected tip."""
    h, w = image.shape[:2]
    origin = project([0, 0, 0], w, h)
    errors = {}
    for name, tip in tips.items():
        if name in skip:
            continue
        rows, cols = np.nonzero(MASKS[name](image))
        assert rows.size > 50, f"no {name} arrow in the picture"
        pts = np.stack([cols, rows], axis=1).astype(float)
        far = pts[np.argmax(np.linalg.norm(pts - origin, axis=1))]
        errors[name] = float(np.linalg.norm(far - project(tip, w, h)))
    return errors


# ------------------------------------------------------------------ offscreen (plant.render)

def test_marks_in_offscreen_pictures_point_where_the_attitude_says(tmp_path):
    spec = load_spacecraft("spacecraft/3u.toml")
    sun_i, v_i = [0.0, -1.0, 0.0], V_ECI_UNIT
    states = [[1.0, 0.0, 0.0, 0.0], Q_90Z]
    try:
        paths = render_views(spec, states, tmp_path, prefix="m_", width=640, height=480,
                             marks=[(sun_i, v_i), (sun_i, v_i)])
    except RenderingUnavailable as err:
        pytest.skip(f"rendering not available on this machine: {err}")
    import matplotlib.image
    identity = matplotlib.image.imread(paths[0])[..., :3]
    errors = check_tips(identity, expected_tips(states[0], sun_i, v_i))
    assert max(errors.values()) < TIP_PX, errors
    # turned 90 deg about z the red arrow points where the green one did (inertial +y);
    # the green one then lies along -x, behind the velocity arrow, so it is not checked
    turned = matplotlib.image.imread(paths[1])[..., :3]
    errors = check_tips(turned, expected_tips(Q_90Z, sun_i, v_i), skip=("y",))
    assert max(errors.values()) < TIP_PX, errors


def test_animation_has_one_frame_per_state(tmp_path):
    from PIL import Image
    spec = load_spacecraft("spacecraft/3u.toml")
    angles = np.linspace(0.0, np.pi, 6)
    states = [[np.cos(a / 2), np.sin(a / 2), 0.0, 0.0] for a in angles]   # about x: the 3U tips over
    try:
        gif = render_animation(spec, states, tmp_path / "a.gif", marks=[(None, None)] * 6, width=160, height=120)
    except RenderingUnavailable as err:
        pytest.skip(f"rendering not available on this machine: {err}")
    with Image.open(gif) as im:
        assert im.n_frames == 6 and im.size == (160, 120)
        im.seek(0)
        first = np.asarray(im.convert("RGB"), float)
        im.seek(5)
        last = np.asarray(im.convert("RGB"), float)
    assert np.abs(first - last).mean() > 1.0   # upside down between them


# ------------------------------------------------------------------ the viewer under Xvfb

def _run_dir(tmp_path: Path) -> Path:
    """A run folder holding what `view` reads: the quickstart's scenario.json and a truth
    table whose rows hold the attitude Q_90Z, the Sun along body x, velocity along -x."""
    out = tmp_path / "run"
    out.mkdir()
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml")
    (out / "scenario.json").write_text(json.dumps(scn.to_dict(), default=str))
    rows = []
    for k in range(3):
        row = {"t_s": 10.0 * k, "tick": 100 * k, "altitude_m": 400e3, "lat_deg": 10.0 * k, "lon_deg": 20.0 * k}
        row.update(dict(zip(["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"], Q_90Z)))
        row.update({f"sun_body_unit_{a}": v for a, v in zip("xyz", SUN_BODY)})
        row.update({f"v_eci_mps_{a}": 7.6e3 * v for a, v in zip("xyz", V_ECI_UNIT)})
        rows.append(row)
    pd.DataFrame(rows).to_parquet(out / "truth.parquet")
    return out


@pytest.fixture
def xvfb_display():
    if not os.path.exists(XVFB):
        pytest.skip(f"{XVFB} is not installed here: the viewer needs a display")
    display = next((n for n in range(91, 100) if not os.path.exists(f"/tmp/.X{n}-lock")), None)
    if display is None:
        pytest.skip("no free X display number in :91-:99")
    proc = subprocess.Popen([XVFB, f":{display}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while not os.path.exists(f"/tmp/.X11-unix/X{display}") and time.monotonic() < deadline:
            if proc.poll() is not None:
                pytest.skip(f"Xvfb :{display} exited with {proc.returncode}")
            time.sleep(0.1)
        yield f":{display}"
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def test_view_under_xvfb_shows_the_marks_where_expected(tmp_path, xvfb_display):
    from PIL import ImageGrab
    run = _run_dir(tmp_path)
    env = dict(os.environ, DISPLAY=xvfb_display)
    env.pop("MUJOCO_GL", None)
    cmd = [sys.executable, "-m", "bench", "view", str(run), "--at", "10", "--close-after", "90"]
    proc = subprocess.Popen(cmd, cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()   # "viewer: W x H px, ...", once the window shows the held instant
        if not line.startswith("viewer:"):
            proc.kill()
            err = proc.communicate(timeout=10)[1]
            pytest.skip(f"the viewer did not open on Xvfb: {(err.strip().splitlines() or ['no output'])[-1]}")
        w, h = (int(v) for v in line.split()[1:4:2])
        tips = expected_tips(Q_90Z, [0.0, 1.0, 0.0], V_ECI_UNIT)   # Q_90Z turns the Sun's body x into inertial +y
        errors, shot = None, None
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            time.sleep(0.5)
            grab = np.asarray(ImageGrab.grab(xdisplay=xvfb_display).convert("RGB"), float) / 255.0
            shot = grab[:h, :w]     # no window manager on Xvfb: the window sits at the top left
            if all(MASKS[n](shot).sum() > 50 for n in ("x", "z", "sun", "velocity")):
                # the Sun (body x) covers the red arrow from its base; green lies behind velocity
                errors = check_tips(shot, tips, skip=("y", "x"))
                break
        from PIL import Image
        Image.fromarray((shot * 255).astype(np.uint8)).save(tmp_path / "viewer.png")   # kept for a failure
        assert errors is not None, "the marks never appeared in the viewer's window"
        assert max(errors.values()) < TIP_PX, errors
        # the status text is drawn at the top left: white pixels there
        text = shot[:40, :120]
        assert (text.min(axis=2) > 0.8).sum() > 20
        # the ground-track figure at the bottom left shows the points so far (lines in white)
        figure = shot[h - 220:, :360]
        assert (figure.min(axis=2) > 0.8).sum() > 50
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        proc.stdout.close()
        proc.stderr.close()


def test_view_refuses_what_it_cannot_show(tmp_path, capsys):
    """A missing folder, a folder without truth, and no display: a line naming the fix, exit 2."""
    from bench import cli
    env_display = os.environ.pop("DISPLAY", None)
    try:
        assert cli.main(["view", str(tmp_path / "nothing")]) == 2
        (tmp_path / "empty").mkdir()
        assert cli.main(["view", str(tmp_path / "empty")]) == 2
        run = _run_dir(tmp_path)
        if sys.platform.startswith("linux") and not os.environ.get("WAYLAND_DISPLAY"):
            assert cli.main(["view", str(run)]) == 2
    finally:
        if env_display is not None:
            os.environ["DISPLAY"] = env_display
    err = capsys.readouterr().err.splitlines()
    assert "not a folder" in err[0] and "the --out of cubesat-bench run" in err[0]
    assert "truth.parquet: not readable" in err[1]
    assert len(err) < 3 or "no display" in err[2] and "xvfb-run" in err[2]
    assert "Traceback" not in "\n".join(err)
