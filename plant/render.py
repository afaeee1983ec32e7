"""Offscreen pictures of the spacecraft: its MuJoCo model posed at given states, to PNG.

This module owns rendering for reports and documentation. `render_views` builds the
spacecraft's MJCF (`plant.mjcf`), sets the free joint's attitude (`q_ib`, body ->
inertial, so the pictures are drawn in inertial axes) and optionally the wheel angles,
and renders each state with `mujoco.Renderer` from a fixed camera. MuJoCo picks its
OpenGL back-end once, when it is first imported, from the MUJOCO_GL environment
variable; headless machines need `egl` (libEGL with a Mesa or vendor driver) or
`osmesa` (libOSMesa, software). When this process already runs with one of them the
pictures are made here; otherwise they are made in a child process that tries `egl`
then `osmesa`. If no back-end works, `RenderingUnavailable` says why for each one, so
that a caller can report "rendering not available on this machine". The same scene
marks (`add_marks`: body axes, Sun, velocity, nadir and thrust directions as arrows)
decorate these pictures, `render_animation`'s frames and the interactive viewer
(`bench.outputs.view`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from plant.mjcf import spacecraft_mjcf
from plant.spacecraft import SpacecraftSpec

HEADLESS_BACKENDS = ("egl", "osmesa")
WIDTH, HEIGHT = 640, 480


# arrow colours (RGBA): body axes x, y, z in red, green, blue as usual; Sun yellow; velocity
# magenta; nadir cyan; thrust orange
AXIS_RGBA = ((1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0), (0.0, 0.3, 1.0, 1.0))
SUN_RGBA = (1.0, 0.9, 0.0, 1.0)
VELOCITY_RGBA = (1.0, 0.0, 1.0, 1.0)
NADIR_RGBA = (0.0, 1.0, 1.0, 1.0)
THRUST_RGBA = (1.0, 0.45, 0.0, 1.0)
AXIS_LENGTH_M = 0.35     # from the origin of the body frame: beyond a 3U's half length (0.17 m)
DIRECTION_LENGTH_M = 0.5
ARROW_WIDTH_M = 0.015
# the camera of every picture: inertial frame, looking at the body's origin
CAMERA = {"distance": 1.4, "azimuth": 135.0, "elevation": -25.0}


class RenderingUnavailable(RuntimeError):
    """No OpenGL back-end could render here; the message names each one's failure."""


def _unit_or_none(v):
    if v is None:
        return None
    v = np.asarray(v, float)
    n = float(np.linalg.norm(v))
    return v / n if n > 0 and np.isfinite(n) else None


def add_marks(scene, q_ib, sun_i=None, v_i=None, nadir_i=None, thrust_i=None) -> int:
    """Add arrows to a `mujoco.MjvScene` in inertial axes: the body axes (columns of
    R(q_ib), red/green/blue), the Sun direction (yellow), the velocity direction
    (magenta), the nadir (cyan) and the thrust direction (orange) from the origin; a
    direction that is None or zero is left out. Returns the number of arrows added (as
    many as the scene has room for)."""
    import mujoco

    q = np.asarray(q_ib, float)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, q / np.linalg.norm(q))
    R = R.reshape(3, 3)
    arrows = [(R[:, k] * AXIS_LENGTH_M, AXIS_RGBA[k]) for k in range(3)]
    for v, rgba in ((_unit_or_none(sun_i), SUN_RGBA), (_unit_or_none(v_i), VELOCITY_RGBA),
                    (_unit_or_none(nadir_i), NADIR_RGBA), (_unit_or_none(thrust_i), THRUST_RGBA)):
        if v is not None:
            arrows.append((v * DIRECTION_LENGTH_M, rgba))
    added = 0
    origin = np.zeros(3)
    for tip, rgba in arrows:
        if scene.ngeom >= scene.maxgeom:
            break
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                            np.asarray(rgba, np.float32))
        # MuJoCo 4.0.1 draws an arrow connector over half its from-to distance (measured against
        # a 1 m box: a 1 m connector covered 0.5 m), so the far point is set at twice the tip
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH_M, origin,
                             2.0 * np.asarray(tip, float))
        scene.ngeom += 1
        added += 1
    return added


def set_camera(camera) -> None:
    """The pictures' camera on a `mujoco.MjvCamera` (free, looking at the origin)."""
    import mujoco

    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = 0.0
    camera.distance = CAMERA["distance"]
    camera.azimuth = CAMERA["azimuth"]
    camera.elevation = CAMERA["elevation"]


def pose(model, data, q_ib, wheel_rad=None) -> None:
    """Put the model's free body at the origin with attitude q_ib (and the wheel angles)."""
    import mujoco

    data.qpos[:] = 0.0
    data.qpos[3:7] = np.asarray(q_ib, float) / np.linalg.norm(q_ib)
    if wheel_rad is not None:
        data.qpos[7:7 + len(wheel_rad)] = wheel_rad
    mujoco.mj_forward(model, data)


def _render_here(xml: str, states: list, out_dir: Path, prefix: str, width: int, height: int,
                 marks: list | None = None) -> list[Path]:
    import matplotlib.image
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    set_camera(camera)
    paths = []
    with mujoco.Renderer(model, height, width) as renderer:
        for k, (q_ib, wheel_rad) in enumerate(states):
            pose(model, data, q_ib, wheel_rad)
            renderer.update_scene(data, camera)
            if marks is not None:
                add_marks(renderer.scene, q_ib, *marks[k])
            image = renderer.render()
            path = out_dir / f"{prefix}{k:03d}.png"
            matplotlib.image.imsave(path, image)
            paths.append(path)
    return paths


def render_views(spec: SpacecraftSpec, states: list, out_dir, prefix: str = "render_",
                 width: int = WIDTH, height: int = HEIGHT, marks: list | None = None) -> list[Path]:
    """Render the spacecraft at each state to ``out_dir/<prefix>NNN.png``.

    ``states``: a list of ``q_ib`` ([w, x, y, z]) or of ``(q_ib, wheel_angles_rad)``
    pairs (``wheel_angles_rad`` None or one angle per wheel). ``marks``: None, or per
    state ``(sun_i, v_i)`` or ``(sun_i, v_i, nadir_i, thrust_i)`` (inertial directions,
    each None or a 3-vector) to draw with the body axes (`add_marks`). Returns the PNG paths.
    Raises RenderingUnavailable when no OpenGL back-end works on this machine.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    norm = []
    for s in states:
        if len(s) == 2 and np.ndim(s[0]) == 1:
            q, wheels = s
        else:
            q, wheels = s, None
        norm.append((np.asarray(q, float).tolist(), None if wheels is None else np.asarray(wheels, float).tolist()))
    if marks is not None:
        marks = [tuple(None if v is None else np.asarray(v, float).tolist() for v in m) for m in marks]
    xml = spacecraft_mjcf(spec)
    if os.environ.get("MUJOCO_GL", "").lower() in HEADLESS_BACKENDS:
        try:
            return _render_here(xml, norm, out_dir, prefix, width, height, marks)
        except Exception as err:  # noqa: BLE001 - reported with the back-end's name
            raise RenderingUnavailable(f"MUJOCO_GL={os.environ['MUJOCO_GL']}: {type(err).__name__}: {err}") from err
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        job = Path(tmp) / "job.json"
        job.write_text(json.dumps({"xml": xml, "states": norm, "out_dir": str(out_dir), "prefix": prefix,
                                   "width": width, "height": height, "marks": marks}))
        for backend in HEADLESS_BACKENDS:
            env = dict(os.environ, MUJOCO_GL=backend)
            if backend == "osmesa":
                env["PYOPENGL_PLATFORM"] = "osmesa"
            try:
                proc = subprocess.run([sys.executable, "-m", "plant.render", str(job)], env=env,
                                      capture_output=True, text=True, timeout=120,
                                      cwd=str(Path(__file__).resolve().parents[1]))
            except subprocess.TimeoutExpired:
                failures.append(f"{backend}: timed out")
                continue
            if proc.returncode == 0:
                return [Path(p) for p in json.loads(proc.stdout.strip().splitlines()[-1])]
            last = (proc.stderr.strip().splitlines() or ["exit status %d" % proc.returncode])[-1]
            failures.append(f"{backend}: {last}")
    raise RenderingUnavailable("no headless OpenGL back-end works on this machine (" + "; ".join(failures) + ")")


def render_animation(spec: SpacecraftSpec, states: list, path, marks: list | None = None,
                     width: int = 320, height: int = 240, frame_s: float = 0.1) -> Path:
    """Render the states as the frames of an animated GIF at ``path`` (``frame_s`` wall
    seconds per frame, looping), with the marks of `render_views`. Raises
    RenderingUnavailable when no OpenGL back-end works on this machine."""
    from PIL import Image

    path = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        frames = render_views(spec, states, tmp, prefix="frame_", width=width, height=height, marks=marks)
        images = [Image.open(p).convert("RGB") for p in frames]
        # one palette for all frames: the arrows keep their colours from frame to frame
        palette = images[0].quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        gif = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
        gif[0].save(path, save_all=True, append_images=gif[1:], duration=int(round(frame_s * 1000)), loop=0)
    return path


def _main(job_path: str) -> int:
    job = json.loads(Path(job_path).read_text())
    paths = _render_here(job["xml"], job["states"], Path(job["out_dir"]), job["prefix"], job["width"], job["height"],
                         job.get("marks"))
    print(json.dumps([str(p) for p in paths]))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1]))
