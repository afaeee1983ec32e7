"""The run report: report.html beside its PNG plots, built from a run's output directory.

This module owns the page a person looks at first after a run: a header table from
``summary.json``, the figures of merit of ``truth.parquet`` and ``fsw.parquet``
(``bench.outputs.figures``, the same function the summary's metrics come from), one
PNG per plot of ``bench.outputs.plots`` and the spacecraft views, in a self-contained
``report.html`` (relative links, inline CSS, no scripts). It reads only the files of
the run, so it can be rebuilt at any time (``build_report(out_dir)``) and works on the
files a crashed run left behind: a plot whose data is missing is skipped with a line
saying why, a plot that fails is noted, and the report is still written.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from bench.outputs.faults import fault_table, fsw_lives
from bench.outputs.figures import compute_figures
from bench.outputs.plots import PLOTS, RunFiles, Skip

# --------------------------------------------------------------------------- html

_CSS = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1000px; color: #222; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.5em 0; }
td, th { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: left; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
img { max-width: 100%; } .note { color: #8a5a00; } .caption { color: #555; font-size: 0.9em; }
"""


def _fmt(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return "—" if value is None else str(value).lower()
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.4g}" if abs(value) < 1e6 else f"{value:.4e}"
    if isinstance(value, (dict, list)):
        return html.escape(json.dumps(value, sort_keys=True))
    return html.escape(str(value))


def _rows(pairs: list[tuple[str, Any]], attr: str = "") -> str:
    out = []
    for key, value in pairs:
        data = ""
        if attr and isinstance(value, (int, float)) and not isinstance(value, bool):
            data = f' data-{attr}="{html.escape(key)}" data-value="{float(value)!r}"'
        cls = ' class="num"' if isinstance(value, (int, float)) and not isinstance(value, bool) else ""
        out.append(f"<tr><th>{html.escape(key)}</th><td{cls}{data}>{_fmt(value)}</td></tr>")
    return "<table>" + "".join(out) + "</table>"


def _summary_pairs(summary: dict[str, Any]) -> list[tuple[str, Any]]:
    keys = ("end_reason", "sim_time_s", "wall_time_s", "realtime_factor", "ticks", "missed_ticks",
            "can_frames", "can_bus_load", "mavlink_messages", "seed", "scenario_hash")
    pairs = [(k, summary[k]) for k in keys if k in summary]
    pairs += [(f"metrics.{k}", v) for k, v in sorted((summary.get("metrics") or {}).items())]
    return pairs


def _scenario_name(summary: dict[str, Any]) -> str:
    scenario = summary.get("scenario")
    if isinstance(scenario, dict):
        run = scenario.get("run") or {}
        return str(run.get("name") or "run")
    return str(scenario or "run")


def _read_parquet(path: Path, notes: list[str]) -> pd.DataFrame | None:
    if not path.is_file():
        notes.append(f"{path.name} is not in the run directory: plots from it are skipped.")
        return None
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # a crashed run can leave a truncated file: report, never crash
        notes.append(f"{path.name} could not be read ({type(exc).__name__}: {exc}).")
        return None


def _arrow_legend() -> str:
    """The colours of the direction arrows the key-instant pictures draw (plant.render)."""
    from plant import render
    swatch = '<span style="display:inline-block;width:14px;height:6px;background:rgb({});margin:0 4px 1px 10px">' \
             '</span>{}'
    items = "".join(swatch.format(",".join(str(round(255 * c)) for c in rgba[:3]), html.escape(name))
                    for name, rgba in (("Sun", render.SUN_RGBA), ("velocity", render.VELOCITY_RGBA),
                                       ("nadir", render.NADIR_RGBA), ("thrust (while firing)", render.THRUST_RGBA)))
    return f'<p class="caption">Arrows from the centre of mass:{items}</p>'


def _animation_html(out_dir: Path) -> str:
    """The attitude animation (attitude.gif, made at the end of the run), or why there is none."""
    gif = out_dir / "attitude.gif"
    if gif.is_file():
        try:
            times = json.loads((out_dir / "attitude_times.json").read_text())
            span = f" {len(times)} frames from t = {times[0]:.0f} s to {times[-1]:.0f} s, evenly spaced in sim time."
        except (OSError, ValueError, IndexError, TypeError):
            span = ""
        return ('<figure data-animation="attitude"><img src="attitude.gif" alt="attitude animation" '
                'style="width:480px"><figcaption class="caption">Attitude over the run in inertial axes '
                '(camera fixed in the inertial frame): body axes x, y, z in red, green, blue; the Sun '
                f'direction yellow; the velocity direction magenta.{html.escape(span)} '
                '<code>cubesat-bench view</code> plays it interactively.</figcaption></figure>')
    why = out_dir / "animation_unavailable.txt"
    reason = why.read_text().strip() if why.is_file() else "it is made at the end of a run with plots on"
    return (f'<p class="note" data-skipped="animation">Attitude animation not shown: '
            f'{html.escape(reason)}.</p>')


_FAULT_COLUMNS = (("index", "#"), ("unit", "unit"), ("type", "type"), ("start_s", "start [s]"),
                  ("end_s", "end [s]"), ("detected_s", "detected [s]"), ("detection_delay_s", "after [s]"),
                  ("recovered_s", "recovered [s]"), ("how", "evidence"))


def _faults_html(run: RunFiles) -> str:
    """The table of faults injected, with the flight software's detection and recovery
    (bench.outputs.faults.fault_table); empty for a run without faults."""
    faults = run.faults()
    if not faults:
        return ""
    try:   # every life of the flight software: a fault may be detected after a restart
        fsw = fsw_lives(run.out_dir) if (run.summary.get("watchdog") or {}).get("restarts") else run.fsw
    except Exception as exc:  # noqa: BLE001 - a crashed run's files: the first life's log
        run.notes.append(f"a restarted flight software's log could not be read ({type(exc).__name__}: {exc}).")
        fsw = run.fsw
    rows = fault_table(faults, fsw, run.summary)
    head = "".join(f"<th>{html.escape(label)}</th>" for _, label in _FAULT_COLUMNS)
    body = "".join(
        "<tr data-fault=\"{}\">".format(r["index"]) + "".join(
            f'<td class="num" data-col="{key}" data-value="{float(r[key])!r}">{_fmt(r[key])}</td>'
            if isinstance(r[key], (int, float)) else f'<td data-col="{key}">{_fmt(r[key])}</td>'
            for key, _ in _FAULT_COLUMNS) + "</tr>" for r in rows)
    return (f"<h2>Faults</h2><table><tr>{head}</tr>{body}</table><p class=\"caption\">Detected: the first FDIR "
            "decision at or after the start (a sensor isolated, a wheel declared failed), or the watchdog's "
            "restart for the flight software's own faults; recovered: nothing isolated and the mode of the "
            "fault's start again, from its end (nan: not within the run).</p>")


def build_report(out_dir: Path) -> Path:
    """Write report.html and its PNGs into ``out_dir`` from the run's files; return the HTML path."""
    out_dir = Path(out_dir)
    notes: list[str] = []
    summary: dict[str, Any] = {}
    summary_path = out_dir / "summary.json"
    if summary_path.is_file():
        try:
            summary = json.loads(summary_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            notes.append(f"summary.json could not be read ({exc}).")
    else:
        notes.append("summary.json is not in the run directory.")
    run = RunFiles(out_dir, summary, _read_parquet(out_dir / "truth.parquet", notes),
               _read_parquet(out_dir / "fsw.parquet", notes), notes)

    try:
        figures = compute_figures(run.truth, run.fsw, (summary.get("metrics") or {}).get("energy_target_m2ps2"))
    except Exception as exc:
        figures = {}
        notes.append(f"figures of merit could not be computed ({type(exc).__name__}: {exc}).")

    sections = []
    for stem, title, plot in PLOTS:
        png = out_dir / f"{stem}.png"
        try:
            fig, caption = plot(run)
            fig.savefig(png, dpi=90)
        except Skip as why:
            png.unlink(missing_ok=True)  # never show a stale plot from an earlier build
            sections.append(f'<h2>{html.escape(title)}</h2><p class="note" data-skipped="{stem}">'
                            f"Plot skipped: {html.escape(str(why))}.</p>")
            continue
        except Exception as exc:
            png.unlink(missing_ok=True)
            sections.append(f'<h2>{html.escape(title)}</h2><p class="note" data-skipped="{stem}">'
                            f"Plot failed: {html.escape(type(exc).__name__)}: {html.escape(str(exc))}.</p>")
            continue
        sections.append(f'<h2>{html.escape(title)}</h2><img src="{png.name}" alt="{html.escape(title)}">'
                        f'<p class="caption">{html.escape(caption)}</p>')

    renders = sorted(out_dir.glob("render_*.png"))
    try:
        render_times = json.loads((out_dir / "render_times.json").read_text())
    except (OSError, ValueError):
        render_times = {}
    if renders:
        views = "".join(
            f'<figure style="display:inline-block;margin:0 8px"><img src="{p.name}" alt="{html.escape(p.stem)}" '
            f'style="width:320px"><figcaption>'
            f'{html.escape(f"t = {render_times[p.name]:.0f} s" if p.name in render_times else p.stem)}'
            f'</figcaption></figure>' for p in renders) + _arrow_legend()
    else:
        why = out_dir / "render_unavailable.txt"
        reason = f" ({why.read_text().strip()})" if why.exists() else ""
        views = f'<p class="note">Rendering not available on this machine{html.escape(reason)}.</p>'
    sections.append(f"<h2>Spacecraft views</h2>{views}{_animation_html(out_dir)}")

    name = _scenario_name(summary)
    note_html = "".join(f'<li class="note">{html.escape(n)}</li>' for n in notes)
    page = (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>CubeSat Bench run: {html.escape(name)}</title><style>{_CSS}</style></head><body>"
        f"<h1>Run {html.escape(name)}</h1>"
        f"<p>{html.escape(str((summary.get('scenario') or {}).get('run', {}).get('description', '')) if isinstance(summary.get('scenario'), dict) else '')}</p>"
        f"<h2>Summary</h2>{_rows(_summary_pairs(summary), 'summary')}"
        f"<h2>Figures of merit</h2>{_rows(sorted(figures.items()), 'figure')}"
        + _faults_html(run)
        + (f"<ul>{note_html}</ul>" if notes else "")
        + "".join(sections)
        + (f"<h2>Versions</h2>{_rows(sorted((summary.get('versions') or {}).items()))}" if summary.get("versions") else "")
        + "</body></html>\n"
    )
    report = out_dir / "report.html"
    report.write_text(page, encoding="utf-8")
    return report
