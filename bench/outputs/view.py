"""`cubesat-bench view RUN`: a run's truth played in MuJoCo's interactive viewer.

This module owns the 3D look at a finished run: the spacecraft of the run's scenario
(its MJCF, `plant.mjcf`) posed at each row of truth.parquet in inertial axes, with the
marks of `plant.render.add_marks` (body axes red/green/blue, Sun direction yellow,
velocity direction magenta), the sim time, mode-free figures (altitude, latitude,
longitude) as text and the ground track (latitude against longitude so far) as an
overlaid figure. It uses `mujoco.viewer.launch_passive` (a window through GLFW: a
display is needed, e.g. Xvfb on a headless machine) and plays the run at `speed` sim
seconds per wall second, or holds one instant (`hold_s`). It also gives the report's
animation its frames (`attitude_frames`).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from plant.spacecraft import SpacecraftSpec, load_spacecraft

PLAY_WALL_S = 30.0       # a whole run plays in this long unless --speed says otherwise
FRAME_WALL_S = 1.0 / 30  # the viewer redraws at up to 30 frames per wall second
TRACK_POINTS = 1000      # ground-track points drawn (MuJoCo's figures hold up to 1000 per line)
Q_COLS = ["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]


class ViewError(Exception):
    """The run cannot be shown; the message names the file or the setting and the fix."""


def run_spacecraft(run_dir: Path) -> SpacecraftSpec:
    """The spacecraft spec the run flew (scenario.json's [spacecraft] and thruster settings)."""
    path = Path(run_dir) / "scenario.json"
    try:
        raw = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ViewError(f"{path}: not readable ({err}) — give a run's output folder (the --out of "
                        f"cubesat-bench run)") from None
    try:
        from bench.run.build import spacecraft_of
        from bench.scenario.loading import validate_scenario
        return spacecraft_of(validate_scenario(raw, source=str(path)))
    except Exception:  # noqa: BLE001 - an older or edited scenario.json: its spacecraft file alone
        sc = raw.get("spacecraft") or {}
        try:
            return load_spacecraft(sc["file"], sc.get("overrides") or None)
        except Exception as err:  # noqa: BLE001 - reported with the file's name
            raise ViewError(f"{path}: spacecraft.file {sc.get('file')!r} cannot be loaded ({err})") from None


def read_truth(run_dir: Path) -> pd.DataFrame:
    path = Path(run_dir) / "truth.parquet"
    try:
        truth = pd.read_parquet(path)
    except Exception as err:  # noqa: BLE001 - missing or cut file: said, never a traceback
        raise ViewError(f"{path}: not readable ({type(err).__name__}) — give a run's output folder "
                        f"(cubesat-bench recover makes a killed run's files readable)") from None
    missing = [c for c in ["t_s", *Q_COLS] if c not in truth.columns]
    if missing:
        raise ViewError(f"{path}: no column {', '.join(missing)} — not a truth table of this bench")
    if truth.empty:
        raise ViewError(f"{path}: no rows (the run ended before its first tick)")
    return truth.reset_index(drop=True)


def _vectors(truth: pd.DataFrame, name: str) -> np.ndarray | None:
    cols = [f"{name}_{a}" for a in "xyz"]
    return truth[cols].to_numpy(dtype=float) if all(c in truth.columns for c in cols) else None


def marks_of(truth: pd.DataFrame) -> tuple[np.ndarray, list]:
    """(q_ib per row, (sun_i, v_i) per row): the Sun direction turned from body axes into
    inertial ones with q_ib, the velocity direction from v_eci (None where not logged)."""
    import mujoco

    q = truth[Q_COLS].to_numpy(dtype=float)
    sun_b, v_i = _vectors(truth, "sun_body_unit"), _vectors(truth, "v_eci_mps")
    marks = []
    for k in range(len(truth)):
        sun_i = None
        if sun_b is not None and np.isfinite(sun_b[k]).all() and np.linalg.norm(sun_b[k]) > 0:
            sun_i = np.empty(3)
            mujoco.mju_rotVecQuat(sun_i, sun_b[k], q[k] / np.linalg.norm(q[k]))
        marks.append((sun_i, None if v_i is None else v_i[k]))
    return q, marks


def attitude_frames(truth: pd.DataFrame, n_frames: int) -> list[int]:
    """Row numbers of `n_frames` instants evenly spaced in sim time (the report's animation)."""
    t = truth["t_s"].to_numpy(dtype=float)
    want = np.linspace(t[0], t[-1], max(1, n_frames))
    return sorted({int(i) for i in np.clip(np.searchsorted(t, want), 0, len(t) - 1)})


def _status_text(row: pd.Series) -> tuple[str, str]:
    from bench.run.progress import format_sim_time
    names, values = ["sim time"], [f"{format_sim_time(float(row['t_s']))} ({float(row['t_s']):.1f} s)"]
    for col, label, scale, unit in (("altitude_m", "altitude", 1e-3, "km"), ("lat_deg", "latitude", 1, "deg"),
                                    ("lon_deg", "longitude", 1, "deg")):
        if col in row.index and math.isfinite(float(row[col])):
            names.append(label)
            values.append(f"{float(row[col]) * scale:.2f} {unit}")
    names.append("arrows")
    values.append("body x y z: red green blue; Sun: yellow; velocity: magenta")
    return "\n".join(names), "\n".join(values)


def _track_figure(truth: pd.DataFrame, upto: int):
    import mujoco
    fig = mujoco.MjvFigure()
    mujoco.mjv_defaultFigure(fig)
    fig.title = "ground track"
    fig.xlabel = "longitude [deg]"
    fig.range[0] = [-180.0, 180.0]
    fig.range[1] = [-90.0, 90.0]
    fig.flg_extend = 0
    fig.xformat, fig.yformat = "%.0f", "%.0f"
    fig.gridsize = [5, 5]
    fig.figurergba = [0.0, 0.0, 0.0, 0.5]
    fig.linergb[0] = [1.0, 1.0, 1.0]
    fig.linergb[1] = [1.0, 0.0, 1.0]
    if "lat_deg" in truth.columns and "lon_deg" in truth.columns and upto >= 0:
        stride = max(1, math.ceil((upto + 1) / TRACK_POINTS))
        lon = ((truth["lon_deg"].to_numpy(dtype=float)[:upto + 1:stride] + 180.0) % 360.0) - 180.0
        lat = truth["lat_deg"].to_numpy(dtype=float)[:upto + 1:stride]
        n = len(lon)
        fig.linepnt[0] = n
        fig.linedata[0][0:2 * n:2] = lon
        fig.linedata[0][1:2 * n:2] = lat
        fig.linepnt[1] = 1
        fig.linedata[1][0:2] = [lon[-1], lat[-1]]
    return fig


def view_run(run_dir: Path, *, speed: float | None = None, hold_s: float | None = None,
             close_after_s: float | None = None) -> int:
    """Show the run; returns when the window is closed (or after `close_after_s` wall
    seconds). `speed`: sim s per wall s (default: the whole run in PLAY_WALL_S); `hold_s`:
    show the instant nearest this sim time and stay there. Raises ViewError."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ViewError(f"{run_dir}: not a folder — give a run's output folder (the --out of cubesat-bench run)")
    truth = read_truth(run_dir)
    spec = run_spacecraft(run_dir)
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ViewError("no display (DISPLAY is not set): run it on a desktop, or under a virtual one "
                        "(e.g. `xvfb-run cubesat-bench view RUN`); the report's animation needs none")
    if os.environ.get("MUJOCO_GL", "glfw").lower() != "glfw":
        raise ViewError(f"MUJOCO_GL={os.environ['MUJOCO_GL']} renders offscreen only: unset it (the viewer "
                        f"opens a window through GLFW)")
    import mujoco
    import mujoco.viewer

    from plant.mjcf import spacecraft_mjcf
    from plant.render import add_marks, pose, set_camera

    model = mujoco.MjModel.from_xml_string(spacecraft_mjcf(spec))
    data = mujoco.MjData(model)
    q, marks = marks_of(truth)
    t = truth["t_s"].to_numpy(dtype=float)
    span = max(float(t[-1] - t[0]), 1e-9)
    rate = speed if speed else span / PLAY_WALL_S
    try:
        handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    except Exception as err:  # noqa: BLE001 - no GL on this display: said, never a traceback
        raise ViewError(f"the viewer could not open a window: {type(err).__name__}: {err}") from None
    set_camera(handle.cam)
    wall0 = time.monotonic()
    shown = -1
    announced = False
    try:
        while handle.is_running():
            wall = time.monotonic() - wall0
            if close_after_s is not None and wall >= close_after_s:
                break
            if hold_s is not None:
                k = int(np.abs(t - hold_s).argmin())
            else:
                k = int(np.searchsorted(t, t[0] + (wall * rate) % (span + rate * 1.0), side="right")) - 1
                k = min(max(k, 0), len(t) - 1)
            if k != shown:
                with handle.lock():
                    pose(model, data, q[k])
                    handle.user_scn.ngeom = 0
                    add_marks(handle.user_scn, q[k], *marks[k])
                handle.set_texts((None, mujoco.mjtGridPos.mjGRID_TOPLEFT, *_status_text(truth.iloc[k])))
                handle.set_figures((mujoco.MjrRect(0, 0, 360, 220), _track_figure(truth, k)))
                shown = k
            handle.sync()
            if not announced and handle.viewport is not None and handle.viewport.width > 0:
                vp = handle.viewport
                print(f"viewer: {vp.width} x {vp.height} px, t = {t[shown]:.1f} s of {t[-1]:.1f} s "
                      f"({'held' if hold_s is not None else f'{rate:.3g} sim s per wall s'})", flush=True)
                announced = True
            time.sleep(FRAME_WALL_S)
    finally:
        handle.close()
        time.sleep(0.2)  # let the viewer's thread take down its window before the process ends
    return 0


def add_parser(sub) -> None:
    v = sub.add_parser("view", help="play a run's truth in MuJoCo's 3D viewer (body axes, Sun, velocity, "
                                    "ground track)")
    v.add_argument("dir", help="a run's output folder")
    v.add_argument("--speed", type=float, help="sim seconds per wall second (default: the whole run in 30 s)")
    v.add_argument("--at", type=float, metavar="T_S", help="hold the instant nearest this sim time")
    v.add_argument("--close-after", type=float, metavar="WALL_S", help="close the window after this many seconds")
    v.set_defaults(func=_view)


def _view(args) -> int:
    if args.speed is not None and not (args.speed > 0 and math.isfinite(args.speed)):
        print(f"--speed {args.speed}: expected sim seconds per wall second > 0", file=sys.stderr)
        return 2
    try:
        return view_run(Path(args.dir), speed=args.speed, hold_s=args.at, close_after_s=args.close_after)
    except ViewError as err:
        print(f"cubesat-bench view: {err}", file=sys.stderr)
        return 2
