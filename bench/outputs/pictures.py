"""The pictures of a run for its report: MuJoCo views at key instants and an attitude animation.

This module owns what is rendered at the end of a run (with plots on), from its
truth.parquet and fsw.parquet: the spacecraft at the start, at the first mode changes
and at the end (render_NNN.png, render_times.json) with its body axes (red, green, blue)
and, as arrows from its centre, the Sun direction (yellow), the velocity direction
(magenta), the nadir (cyan) and, when a thruster fires, the thrust direction (orange);
and attitude.gif, the attitude over the whole run with the body axes, the Sun and
velocity directions (`plant.render`). Where
no headless OpenGL works, render_unavailable.txt and animation_unavailable.txt say why,
and the report shows that line instead. A picture never costs a run: every failure is
written down, none raised.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def render_run_pictures(out: Path, spec) -> None:
    """Both kinds of picture into the run folder `out` for the spacecraft `spec`."""
    _render_key_instants(out, spec)
    _render_attitude_animation(out, spec)


def _render_key_instants(out: Path, spec) -> None:
    """MuJoCo pictures of the spacecraft at the start, at each mode change and at the end,
    with the arrows of `key_instant_marks`."""
    import pandas as pd
    import pyarrow.parquet as pq
    from bench.outputs.view import Q_COLS
    from plant.render import RenderingUnavailable, render_views
    try:
        names = set(pq.read_schema(out / "truth.parquet").names)
        wanted = ["t_s", *Q_COLS] + [f"{v}_{a}" for v in ("sun_body_unit", "v_eci_mps", "r_eci_m") for a in "xyz"]
        wanted += sorted(n for n in names if n.startswith("thrust_N_"))
        truth = pd.read_parquet(out / "truth.parquet", columns=[c for c in wanted if c in names])
    except Exception:  # noqa: BLE001 - no truth, no pictures
        return
    if truth.empty or any(c not in truth.columns for c in Q_COLS):
        return
    times = [float(truth["t_s"].iloc[0])]
    try:
        fsw = pd.read_parquet(out / "fsw.parquet", columns=["t_s", "mode_name"])
        change = fsw["mode_name"].ne(fsw["mode_name"].shift())
        times += [float(t) for t in fsw.loc[change, "t_s"].iloc[1:4]]
    except Exception:  # noqa: BLE001 - a foreign flight software may log nothing
        pass
    times.append(float(truth["t_s"].iloc[-1]))
    idx = sorted({int((truth["t_s"] - t).abs().idxmin()) for t in times})
    try:
        q, marks = key_instant_marks(truth.loc[idx].reset_index(drop=True), spec)
        paths = render_views(spec, list(q), out, prefix="render_", marks=marks)
        (out / "render_times.json").write_text(json.dumps(
            {p.name: float(truth.loc[i, "t_s"]) for p, i in zip(paths, idx)}))
    except RenderingUnavailable as err:
        (out / "render_unavailable.txt").write_text(str(err) + "\n")
    except Exception as err:  # noqa: BLE001 - pictures never cost a run
        (out / "render_unavailable.txt").write_text(repr(err) + "\n")


def key_instant_marks(rows, spec) -> tuple[np.ndarray, list]:
    """(q_ib per row, (sun_i, v_i, nadir_i, thrust_i) per row) for `plant.render.add_marks`,
    all inertial (ECI) directions: the Sun and velocity as in the viewer
    (`bench.outputs.view.marks_of`), the nadir -r_eci/|r_eci|, and the direction of the
    total true thrust force (each thruster's `force_direction_body` scaled by its
    thrust_N_k, turned by q_ib) where it is not zero; None where a column is not logged."""
    from bench.outputs.view import marks_of
    q, base = marks_of(rows)
    r_cols = [f"r_eci_m_{a}" for a in "xyz"]
    r = rows[r_cols].to_numpy(dtype=float) if all(c in rows.columns for c in r_cols) else None
    thrusters = [(k, t.force_direction_body()) for k, t in enumerate(spec.thrusters)
                 if f"thrust_N_{k}" in rows.columns]
    marks = []
    for k, (sun_i, v_i) in enumerate(base):
        nadir_i = None
        if r is not None and np.isfinite(r[k]).all() and np.linalg.norm(r[k]) > 0:
            nadir_i = -r[k] / np.linalg.norm(r[k])
        f_body = sum((float(rows[f"thrust_N_{j}"].iloc[k]) * d for j, d in thrusters), np.zeros(3))
        thrust_i = None
        if np.isfinite(f_body).all() and np.linalg.norm(f_body) > 0:
            thrust_i = _rotate(q[k], f_body / np.linalg.norm(f_body))
        marks.append((sun_i, v_i, nadir_i, thrust_i))
    return q, marks


def _rotate(q_ib, v_body) -> np.ndarray:
    """v_body turned into inertial axes by q_ib (MuJoCo's mju_rotVecQuat, as the viewer's marks)."""
    import mujoco
    out = np.empty(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v_body, float), np.asarray(q_ib, float) / np.linalg.norm(q_ib))
    return out


ANIMATION_FRAMES = 48   # evenly spaced in sim time over the whole run, 0.1 s each: a 5 s loop


def _render_attitude_animation(out: Path, spec) -> None:
    """attitude.gif for the report: the spacecraft with its body axes, the Sun and the
    velocity directions over the run; or animation_unavailable.txt saying why not."""
    import pandas as pd
    from bench.outputs.view import attitude_frames, marks_of
    from plant.render import RenderingUnavailable, render_animation
    (out / "animation_unavailable.txt").unlink(missing_ok=True)
    try:
        truth = pd.read_parquet(out / "truth.parquet")
        if truth.empty or "q_ib_w" not in truth.columns:
            raise ValueError("truth.parquet has no attitude rows")
        rows = truth.iloc[attitude_frames(truth, ANIMATION_FRAMES)].reset_index(drop=True)
        q, marks = marks_of(rows)
        render_animation(spec, list(q), out / "attitude.gif", marks=marks)
        (out / "attitude_times.json").write_text(json.dumps([float(t) for t in rows["t_s"]]))
    except RenderingUnavailable as err:
        (out / "animation_unavailable.txt").write_text(str(err) + "\n")
    except Exception as err:  # noqa: BLE001 - an animation never costs a run
        (out / "animation_unavailable.txt").write_text(repr(err) + "\n")
