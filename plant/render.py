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
that a caller can report "rendering not available on this machine".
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


class RenderingUnavailable(RuntimeError):
    """No OpenGL back-end could render here; the message names each one's failure."""


def _render_here(xml: str, states: list, out_dir: Path, prefix: str, width: int, height: int) -> list[Path]:
    import matplotlib.image
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = 0.0
    camera.distance = 1.1
    camera.azimuth = 135.0
    camera.elevation = -25.0
    paths = []
    with mujoco.Renderer(model, height, width) as renderer:
        for k, (q_ib, wheel_rad) in enumerate(states):
            data.qpos[:] = 0.0
            data.qpos[3:7] = np.asarray(q_ib, float) / np.linalg.norm(q_ib)
            if wheel_rad is not None:
                data.qpos[7:7 + len(wheel_rad)] = wheel_rad
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            image = renderer.render()
            path = out_dir / f"{prefix}{k:03d}.png"
            matplotlib.image.imsave(path, image)
            paths.append(path)
    return paths


def render_views(spec: SpacecraftSpec, states: list, out_dir, prefix: str = "render_",
                 width: int = WIDTH, height: int = HEIGHT) -> list[Path]:
    """Render the spacecraft at each state to ``out_dir/<prefix>NNN.png``.

    ``states``: a list of ``q_ib`` ([w, x, y, z]) or of ``(q_ib, wheel_angles_rad)``
    pairs (``wheel_angles_rad`` None or one angle per wheel). Returns the PNG paths.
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
    xml = spacecraft_mjcf(spec)
    if os.environ.get("MUJOCO_GL", "").lower() in HEADLESS_BACKENDS:
        try:
            return _render_here(xml, norm, out_dir, prefix, width, height)
        except Exception as err:  # noqa: BLE001 - reported with the back-end's name
            raise RenderingUnavailable(f"MUJOCO_GL={os.environ['MUJOCO_GL']}: {type(err).__name__}: {err}") from err
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        job = Path(tmp) / "job.json"
        job.write_text(json.dumps({"xml": xml, "states": norm, "out_dir": str(out_dir), "prefix": prefix,
                                   "width": width, "height": height}))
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


def _main(job_path: str) -> int:
    job = json.loads(Path(job_path).read_text())
    paths = _render_here(job["xml"], job["states"], Path(job["out_dir"]), job["prefix"], job["width"], job["height"])
    print(json.dumps([str(p) for p in paths]))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1]))
