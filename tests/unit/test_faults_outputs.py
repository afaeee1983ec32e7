"""faults.parquet and the marks the report puts on its plots.

References: the columns documented in docs/scenarios.md ([[faults]], faults.parquet);
one shaded span and one start line per fault on a time axis, a fault without an end
running to the axes' right edge.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bench.outputs.faults import mark_faults, read_faults, write_faults  # noqa: E402

ROWS = [
    {"index": 0, "unit": "mag", "type": "stuck", "t_start_s": 3.0, "t_end_s": 8.0, "planned_start_s": 3.0,
     "planned_end_s": 8.0, "parameters": "{}", "affected": 50},
    {"index": 1, "unit": "bus", "type": "loss", "t_start_s": 1.0, "t_end_s": math.nan, "planned_start_s": 1.0,
     "planned_end_s": math.nan, "parameters": '{"rate": 0.5}', "affected": 55},
]


def test_write_and_read_back(tmp_path):
    write_faults(tmp_path, ROWS)
    back = read_faults(tmp_path)
    assert [(r["unit"], r["type"], r["t_start_s"], r["affected"]) for r in back] == [
        ("mag", "stuck", 3.0, 50), ("bus", "loss", 1.0, 55)]
    assert math.isnan(back[1]["t_end_s"])
    assert read_faults(tmp_path / "none") == []
    write_faults(tmp_path, [])
    assert read_faults(tmp_path) == []


def test_mark_faults_shades_each_span():
    fig, ax = plt.subplots()
    ax.plot([0.0, 12.0], [0.0, 1.0])
    right = ax.get_xlim()[1]
    mark_faults(ax, ROWS)
    spans = list(ax.patches)
    assert len(spans) == 2
    xs = sorted((p.get_x(), p.get_x() + p.get_width()) for p in spans)
    assert xs == [(1.0, right), (3.0, 8.0)]
    assert [t.get_text() for t in ax.texts] == ["mag.stuck", "bus.loss"]
    plt.close(fig)
