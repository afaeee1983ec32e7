"""The pictures of a run for its report: MuJoCo views at key instants and an attitude animation.

This module owns what is rendered at the end of a run (with plots on), from its
truth.parquet and fsw.parquet: the spacecraft at the start, at the first mode changes
and at the end (render_NNN.png, render_times.json), and attitude.gif, the attitude over
the whole run with the body axes, the Sun and velocity directions (`plant.render`). Where
no headless OpenGL works, render_unavailable.txt and animation_unavailable.txt say why,
and the report shows that line instead. A picture never costs a run: every failure is
written down, none raised.
"""

from __future__ import annotations

import json
from pathlib import Path


def render_run_pictures(out: Path, spec) -> None:
    """Both kinds of picture into the run folder `out` for the spacecraft `spec`."""
    _render_key_instants(out, spec)
    _render_attitude_animation(out, spec)


def _render_key_instants(out: Path, spec) -> None:
    """MuJoCo pictures of the spacecraft at the start, at each mode change and at the end."""
    import pandas as pd
    from plant.render import RenderingUnavailable, render_views
    try:
        truth = pd.read_parquet(out / "truth.parquet", columns=["t_s", "q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"])
    except Exception:  # noqa: BLE001 - no truth, no pictures
        return
    if truth.empty:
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
    q = truth.loc[idx, ["q_ib_w", "q_ib_x", "q_ib_y", "q_ib_z"]].to_numpy()
    try:
        paths = render_views(spec, list(q), out, prefix="render_")
        (out / "render_times.json").write_text(json.dumps(
            {p.name: float(truth.loc[i, "t_s"]) for p, i in zip(paths, idx)}))
    except RenderingUnavailable as err:
        (out / "render_unavailable.txt").write_text(str(err) + "\n")
    except Exception as err:  # noqa: BLE001 - pictures never cost a run
        (out / "render_unavailable.txt").write_text(repr(err) + "\n")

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
