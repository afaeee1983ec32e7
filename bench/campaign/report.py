"""The campaign report and the campaign's expectations.

`build_report(DIR)` writes `DIR/report.html` beside `runs.parquet`, with PNGs under
`DIR/report/`: every metric that varies against every dispersed key (grid and choice
keys per value, other keys in quantile bins; the line is the median, the bands hold
5-95 % and 25-75 % of the runs), a histogram of each metric with its 5th, 50th and
95th percentiles, and a table of the members that did not end well. A vector key is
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


def _bands(ax, x: np.ndarray, y: np.ndarray, discrete: bool) -> None:
    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    if x.size == 0:
        return
    ax.plot(x, y, ".", ms=4, alpha=0.5, color="0.4")
    if discrete:
        centres = np.unique(x)
        groups = [y[x == c] for c in centres]
    else:
        n_bins = max(2, min(10, x.size // 5))
        edges = np.unique(np.quantile(x, np.linspace(0, 1, n_bins + 1)))
        if edges.size < 2:
            return
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
        centres = np.array([x[idx == k].mean() for k in range(edges.size - 1) if np.any(idx == k)])
        groups = [y[idx == k] for k in range(edges.size - 1) if np.any(idx == k)]
    if len(groups) < 2:
        return
    q = np.array([np.percentile(g, [5, 25, 50, 75, 95]) for g in groups])
    ax.fill_between(centres, q[:, 0], q[:, 4], alpha=0.2, color="C0", label="5-95 %")
    ax.fill_between(centres, q[:, 1], q[:, 3], alpha=0.3, color="C0", label="25-75 %")
    ax.plot(centres, q[:, 2], "-o", color="C0", ms=3, label="median")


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


def _save(fig: Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=90)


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
    for key, kind in kinds.items():
        x, label = key_axis(df, key, manifest["nominal"].get(key), kind) if not df.empty else (None, key)
        if x is None or not metrics:
            continue
        discrete = kind in ("grid", "choice") or np.unique(x[np.isfinite(x)]).size <= 6
        imgs = []
        for m in metrics:
            fig = Figure(figsize=(5.2, 3.4))
            ax = fig.add_subplot()
            _bands(ax, x, pd.to_numeric(df[m], errors="coerce").to_numpy(float), discrete)
            ax.set_xlabel(label, fontsize=8)
            ax.set_ylabel(m, fontsize=8)
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
            name = f"vs_{_slug(key)}__{m}.png"
            _save(fig, pics / name)
            imgs.append(name)
        sections.append(f"<h2>Metrics against {html.escape(key)} ({html.escape(kind)})</h2>"
                        + "".join(f'<img src="report/{n}" alt="{html.escape(n)}">' for n in imgs))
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
