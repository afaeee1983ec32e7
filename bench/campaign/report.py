"""The campaign report and the campaign's expectations.

`build_report(DIR)` writes `DIR/report.html` beside `runs.parquet`, with PNGs under
`DIR/report/`: per dispersed key a summary table of the campaign's chosen metrics
(median, 5th and 95th percentile per value or bin; also as Markdown in
`DIR/report/summary.md`), every metric that varies against every dispersed key (grid
and choice keys per value, other keys in quantile bins; the line is the median, the
bands hold 5-95 % and 25-75 % of the runs), with two grid keys the chosen metrics
against the first with one band per value of the second, a histogram of each metric
with its 5th, 50th and 95th percentiles, and a table of the members that did not end
well. A vector key is
plotted by its distance from the nominal value (the angle for rotations and cones,
the largest relative change of a principal moment for inertia, the norm otherwise).

Expectations (`pointing_error_rms_deg < 1 in 99 % of runs`) count a member that did
not end well, or has no value of the metric, as not meeting them; `write_junit`
writes one test case per expectation, so a flight team's CI shows the result.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from bench.campaign import results
from bench.campaign.spec import Expectation


def _end_ok() -> tuple[str, ...]:
    from bench.run.runner import END_OK as RUN_END_OK
    # a run that stops on reaching its target energy did what it was asked (seed 000 Phase I)
    return (*RUN_END_OK, "target_energy")
_MAX_METRICS = 40
_BASE_COLUMNS = {"index", "run_seed", "cell", "end_reason", "end_detail", "sim_time_s", *results.NONDETERMINISTIC}


# ------------------------------------------------------------------------------ expectations

def evaluate(df: pd.DataFrame, expectations: list[Expectation], n_total: int) -> list[dict]:
    """One verdict per expectation over all `n_total` members (a missing row fails)."""
    verdicts = []
    for e in expectations:
        if df.empty or e.metric not in df.columns:
            known = sorted(c for c in df.columns if c not in _BASE_COLUMNS and "." not in c)
            verdicts.append({"expectation": e.describe(), "passed": False, "met": 0, "runs": n_total,
                             "message": f"no metric {e.metric!r} in the table — metrics: {', '.join(known)}"})
            continue
        ok = df["end_reason"].isin(_end_ok()).to_numpy()
        values = pd.to_numeric(df[e.metric], errors="coerce").to_numpy(float)
        met = int(sum(1 for good, x in zip(ok, values) if good and e.holds(float(x))))
        frac = met / n_total if n_total else 0.0
        passed = frac >= e.fraction - 1e-12
        verdicts.append({"expectation": e.describe(), "passed": passed, "met": met, "runs": n_total,
                         "message": f"{e.metric} {e.op} {e.value:g} held in {met} of {n_total} runs "
                                    f"({100 * frac:.1f} %), required {100 * e.fraction:g} %"})
    return verdicts


def write_junit(path: Path, verdicts: list[dict], suite: str = "campaign") -> None:
    failures = sum(not v["passed"] for v in verdicts)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<testsuites><testsuite name={quoteattr(suite)} tests="{len(verdicts)}" failures="{failures}" '
             f'errors="0" skipped="0">']
    for v in verdicts:
        lines.append(f'  <testcase classname={quoteattr(suite)} name={quoteattr(v["expectation"])}>')
        if not v["passed"]:
            lines.append(f'    <failure message={quoteattr(v["message"])}>{html.escape(v["message"])}</failure>')
        else:
            lines.append(f'    <system-out>{html.escape(v["message"])}</system-out>')
        lines.append("  </testcase>")
    lines.append("</testsuite></testsuites>")
    Path(path).write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------------------ plots

def key_axis(df: pd.DataFrame, key: str, nominal, kind: str) -> tuple[np.ndarray | None, str]:
    """A number per member for a dispersed key (its applied value), and the axis label."""
    col = df.get(f"applied.{key}")
    if col is None:
        return None, key
    values = list(col)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.asarray(values, float), key
    if nominal is None or not all(isinstance(v, (list, tuple, np.ndarray)) for v in values):
        return None, key
    nom = np.asarray(nominal, float)
    out = []
    for v in values:
        a = np.asarray([np.asarray(r, float) for r in v]) if np.ndim(v[0]) else np.asarray(v, float)
        if kind == "inertia":
            l0, l1 = np.linalg.eigvalsh(nom), np.linalg.eigvalsh(a)
            out.append(float(np.max(np.abs(l1 / l0 - 1.0))))
        elif a.shape == (4,):
            out.append(math.degrees(2.0 * math.acos(min(1.0, abs(float(a @ nom) / np.linalg.norm(nom))))))
        elif kind == "cone":
            c = float(a @ nom) / (np.linalg.norm(a) * np.linalg.norm(nom))
            out.append(math.degrees(math.acos(max(-1.0, min(1.0, c)))))
        else:
            out.append(float(np.linalg.norm(a - nom)))
    label = {"inertia": f"{key}: max |dI/I| of the principal moments", "cone": f"{key}: tilt from nominal, deg"}
    if np.asarray(nominal).shape == (4,):
        return np.asarray(out), f"{key}: rotation from nominal, deg"
    return np.asarray(out), label.get(kind, f"{key}: |applied - nominal|")


def _groups(x: np.ndarray, discrete: bool) -> list[tuple[float, float, float, np.ndarray]]:
    """The members by key value: (centre, low, high, mask) per value of a discrete key,
    per quantile bin (up to 10, at least 5 members each when there are enough) otherwise."""
    if x.size == 0:
        return []
    if discrete:
        return [(float(c), float(c), float(c), x == c) for c in np.unique(x)]
    n_bins = max(2, min(10, x.size // 5))
    edges = np.unique(np.quantile(x, np.linspace(0, 1, n_bins + 1)))
    if edges.size < 2:
        return []
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
    return [(float(x[idx == k].mean()), float(edges[k]), float(edges[k + 1]), idx == k)
            for k in range(edges.size - 1) if np.any(idx == k)]


def _bands(ax, x: np.ndarray, y: np.ndarray, discrete: bool, color: str = "C0", label: str = "",
           points: bool = True) -> None:
    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    if x.size == 0:
        return
    if points:
        ax.plot(x, y, ".", ms=4, alpha=0.5, color="0.4")
    groups = _groups(x, discrete)
    if len(groups) < 2:
        return
    centres = np.array([g[0] for g in groups])
    q = np.array([np.percentile(y[g[3]], [5, 25, 50, 75, 95]) for g in groups])
    prefix = f"{label}: " if label else ""
    ax.fill_between(centres, q[:, 0], q[:, 4], alpha=0.15, color=color, label=None if label else "5-95 %")
    if not label:
        ax.fill_between(centres, q[:, 1], q[:, 3], alpha=0.3, color=color, label="25-75 %")
    ax.plot(centres, q[:, 2], "-o", color=color, ms=3, label=f"{prefix}median" + (", 5-95 %" if label else ""))


def _table_metrics(df: pd.DataFrame, camp: dict, metrics: list[str]) -> list[str]:
    """The summary tables' metrics: the campaign's own list and its expectations' metrics,
    else the first four that vary."""
    asked = list(dict.fromkeys(list(camp.get("metrics", [])) + [e["metric"] for e in camp["expect"]]))
    asked = [m for m in asked if m in df.columns]
    return asked or metrics[:4]


def _fmt(v: float) -> str:
    return f"{v:.4g}" if math.isfinite(v) else "n/a"


def summary_table(df: pd.DataFrame, key: str, x: np.ndarray, label: str, discrete: bool,
                  metrics: list[str]) -> list[list[str]]:
    """Rows of one key's summary: the key's value (or bin), members, then per metric
    "p50 (p5 / p95)" over the members of that value or bin."""
    rows = [[label, "members"] + [f"{m}: p50 (p5 / p95)" for m in metrics]]
    good = np.isfinite(x)
    for centre, low, high, mask in _groups(x[good], discrete):
        sel = np.flatnonzero(good)[mask]
        value = _fmt(centre) if discrete else f"{_fmt(low)} to {_fmt(high)}"
        cells = [value, str(sel.size)]
        for m in metrics:
            y = pd.to_numeric(df[m], errors="coerce").to_numpy(float)[sel]
            y = y[np.isfinite(y)]
            cells.append("n/a" if not y.size else
                         "{} ({} / {})".format(*(_fmt(v) for v in np.percentile(y, [50, 5, 95]))))
        rows.append(cells)
    return rows


def _html_table(rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows[1:])
    return f"<table><tr>{head}</tr>{body}</table>"


def _md_table(rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join(lines)


def _metric_columns(df: pd.DataFrame, wanted: list[str]) -> list[str]:
    cols = []
    for c in df.columns:
        if c in _BASE_COLUMNS or "." in c:
            continue
        y = pd.to_numeric(df[c], errors="coerce").to_numpy(float)
        y = y[np.isfinite(y)]
        if y.size and (np.ptp(y) > 0 or c in wanted):
            cols.append(c)
    ordered = [c for c in wanted if c in cols] + [c for c in cols if c not in wanted]
    return ordered[:max(_MAX_METRICS, len(wanted))]


def _plot_axes(df: pd.DataFrame, kinds: dict, nominal: dict):
    """(key, kind, x, label) of every axis the report plots against: each dispersed key
    (`key_axis`), and for a 3-vector dispersed per component (normal, uniform, box) or tilted (cone) also
    each component's change from nominal, `key[i]` (a centre-of-mass error matters along
    the lever, not by its norm)."""
    if df.empty:
        return
    for key, kind in kinds.items():
        x, label = key_axis(df, key, nominal.get(key), kind)
        yield key, kind, x, label
        nom = nominal.get(key)
        col = df.get(f"applied.{key}")
        if (kind in ("normal", "uniform", "box", "cone") and col is not None and isinstance(nom, list) and len(nom) == 3
                and all(isinstance(v, (list, tuple, np.ndarray)) and len(v) == 3 for v in col)):
            values = np.asarray([np.asarray(v, float) for v in col])
            for i in range(3):
                yield f"{key}[{i}]", kind, values[:, i] - float(nom[i]), f"{key}[{i}] - nominal"


def _save(fig: Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def _save_metric_plot(fig: Figure, ax, xlabel: str, metric: str, path: Path) -> None:
    """A metric-against-key plot's labels, grid and legend (when it has bands), saved."""
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(metric, fontsize=8)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    _save(fig, path)


def build_report(out: Path) -> Path:
    out = Path(out)
    manifest = results.read_manifest(out)
    df = results.read_table(out)
    camp = manifest["campaign"]
    kinds = {d["key"]: d["dist"] for d in camp["vary"]}
    wanted = [e["metric"] for e in camp["expect"]]
    pics = out / "report"
    pics.mkdir(exist_ok=True)
    for old in pics.glob("*.png"):
        old.unlink()
    sections = []
    metrics = _metric_columns(df, wanted) if not df.empty else []
    table_metrics = _table_metrics(df, camp, metrics) if not df.empty else []
    markdown = [f"# Campaign {camp['name']}: summary", "",
                f"{len(df)} of {len(manifest['members'])} members finished; campaign seed {camp['seed']}.", ""]
    axes: dict[str, tuple[np.ndarray, str, bool]] = {}
    for key, kind, x, label in _plot_axes(df, kinds, manifest["nominal"]):
        if x is None or not metrics:
            continue
        discrete = kind in ("grid", "choice") or np.unique(x[np.isfinite(x)]).size <= 6
        axes[key] = (x, label, discrete)
        if table_metrics:
            rows = summary_table(df, key, x, label, discrete, table_metrics)
            sections.append(f"<h2>Summary against {html.escape(key)}</h2>{_html_table(rows)}")
            markdown += [f"## Against {key} ({kind})", "", _md_table(rows), ""]
        imgs = []
        for m in metrics:
            fig = Figure(figsize=(5.2, 3.4))
            ax = fig.add_subplot()
            _bands(ax, x, pd.to_numeric(df[m], errors="coerce").to_numpy(float), discrete)
            name = f"vs_{_slug(key)}__{m}.png"
            _save_metric_plot(fig, ax, label, m, pics / name)
            imgs.append(name)
        sections.append(f"<h2>Metrics against {html.escape(key)} ({html.escape(kind)})</h2>"
                        + "".join(f'<img src="report/{n}" alt="{html.escape(n)}">' for n in imgs))
    grids = [k for k, kind in kinds.items() if kind in ("grid", "choice") and k in axes]
    if len(grids) >= 2 and table_metrics:
        # the first grid key along x, one band per value of the second (seed 001's
        # figures: the estimate's error against alpha, one curve per noise level)
        (xa, la, _), (xb, _, _) = axes[grids[0]], axes[grids[1]]
        imgs = []
        for m in table_metrics:
            fig = Figure(figsize=(5.6, 3.6))
            ax = fig.add_subplot()
            y = pd.to_numeric(df[m], errors="coerce").to_numpy(float)
            for n, b in enumerate(np.unique(xb[np.isfinite(xb)])):
                sel = xb == b
                _bands(ax, xa[sel], y[sel], True, color=f"C{n}", label=f"{grids[1].rsplit('.', 1)[-1]} = {b:g}",
                       points=False)
            name = f"grid_{_slug(grids[0])}__{_slug(grids[1])}__{m}.png"
            _save_metric_plot(fig, ax, la, m, pics / name)
            imgs.append(name)
        sections.append(f"<h2>{html.escape(', '.join(table_metrics))} against {html.escape(grids[0])}, one band "
                        f"per {html.escape(grids[1])}</h2>"
                        + "".join(f'<img src="report/{n}" alt="{html.escape(n)}">' for n in imgs))
    (pics / "summary.md").write_text("\n".join(markdown) + "\n")
    hist = []
    for m in metrics:
        y = pd.to_numeric(df[m], errors="coerce").to_numpy(float)
        y = y[np.isfinite(y)]
        if not y.size:
            continue
        p5, p50, p95 = np.percentile(y, [5, 50, 95])
        fig = Figure(figsize=(5.2, 3.2))
        ax = fig.add_subplot()
        # a metric spread over a few ulps (equal up to round-off) gets one bin
        spread = np.ptp(y) > 1e-9 * max(1.0, float(np.abs(y).max()))
        ax.hist(y, bins=min(30, max(5, y.size // 3)) if spread else 1, color="C0", alpha=0.7)
        for p, s in ((p5, "--"), (p50, "-"), (p95, "--")):
            ax.axvline(p, color="k", ls=s, lw=1)
        ax.set_title(f"p5 {p5:.4g}   p50 {p50:.4g}   p95 {p95:.4g}", fontsize=8)
        ax.set_xlabel(m, fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        name = f"hist__{m}.png"
        _save(fig, pics / name)
        hist.append(name)
    if hist:
        sections.append("<h2>Distributions (5th, 50th, 95th percentile)</h2>"
                        + "".join(f'<img src="report/{n}" alt="{html.escape(n)}">' for n in hist))
    n_total = len(manifest["members"])
    bad = df[~df["end_reason"].isin(_end_ok())] if not df.empty else df
    rows = "".join(f"<tr><td>{int(r['index'])}</td><td>{html.escape(str(r['end_reason']))}</td>"
                   f"<td>{html.escape(str(r['end_detail']))}</td></tr>" for _, r in bad.iterrows())
    failures = (f"<h2>Members that did not end well: {len(bad)} of {len(df)}</h2>"
                + (f"<table><tr><th>index</th><th>end reason</th><th>message</th></tr>{rows}</table>"
                   if rows else "<p>none</p>"))
    missing = n_total - len(df)
    verdicts = evaluate(df, [Expectation(**e) for e in camp["expect"]], n_total)
    exp_html = ""
    if verdicts:
        exp_html = "<h2>Expectations</h2><table><tr><th>expectation</th><th>result</th><th></th></tr>" + "".join(
            f"<tr><td>{html.escape(v['expectation'])}</td><td>{'pass' if v['passed'] else 'FAIL'}</td>"
            f"<td>{html.escape(v['message'])}</td></tr>" for v in verdicts) + "</table>"
    head = (f"<h1>Campaign {html.escape(camp['name'])}</h1><p>{html.escape(camp['scenario'])}: {len(df)} of "
            f"{n_total} members finished{f' ({missing} not run yet)' if missing else ''}, campaign seed "
            f"{camp['seed']}, {camp['runs']} run(s) per grid point. Table: <code>runs.parquet</code>.</p>"
            f"<pre>{html.escape(json.dumps(camp['vary'], indent=1))}</pre>")
    style = ("<style>body{font-family:sans-serif;max-width:1400px;margin:auto}img{margin:4px}"
             "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}</style>")
    path = out / "report.html"
    path.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(camp['name'])}"
                    f"</title>{style}</head><body>{head}{exp_html}{failures}{''.join(sections)}</body></html>\n")
    return path


def _slug(key: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in key)
