"""The report's fault table and the fault marks on its time plots, on a run directory made by hand.

The run is known by construction: a magnetometer stuck from 10 s to 20 s, isolated by
FDIR at 11 s and readmitted at 25 s; a wheel off from 30 s to the end, declared failed
at 32.5 s, after which the spacecraft stays safe; the flight software killed at 40 s
and restarted by the watchdog at 40.1 s; the ground link lost from 50 s to 60 s. The
table's times are those instants (bench.outputs.faults.fault_table's definitions:
detection = the first FDIR decision at or after the start, or the watchdog restart;
recovery = nothing isolated and the starting mode again, from the fault's end).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from bench.outputs.faults import fault_table, read_faults, write_faults
from bench.outputs.plots import PLOTS, RunFiles
from bench.outputs.report import build_report

NOMINAL, SAFE = 3, 0


def _fault(index, unit, type_, start, end=math.nan):
    return {"index": index, "unit": unit, "type": type_, "t_start_s": start, "t_end_s": end,
            "planned_start_s": start, "planned_end_s": end, "parameters": "{}", "affected": 1}


@pytest.fixture
def known_run(tmp_path):
    t = np.arange(0.0, 100.0, 0.5)
    detections = (t >= 11.0).astype(int) + (t >= 32.5).astype(int)
    isolated = np.where((t >= 11.0) & (t < 25.0), 2, 0)
    mode = np.where(t >= 32.5, SAFE, NOMINAL)
    pd.DataFrame({"t_s": t, "fdir_detections": detections, "fdir_isolated_mask": isolated, "mode": mode,
                  "mode_name": np.where(mode == SAFE, "safe", "nominal")}).to_parquet(tmp_path / "fsw.parquet")
    write_faults(tmp_path, [_fault(0, "mag", "stuck", 10.0, 20.0), _fault(1, "wheel_drive", "off", 30.0),
                            _fault(2, "fsw", "crash", 40.0), _fault(3, "ground_link", "lost", 50.0, 60.0)])
    summary = {"end_reason": "completed", "watchdog": {"period_s": 5.0, "restarts": [
        {"t_s": 40.1, "why": "exited", "resumed_from_t_s": 40.0, "restart_wall_s": 3.0, "pid": 1}]}}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    return tmp_path, summary


def test_detection_and_recovery_of_each_fault(known_run):
    out, summary = known_run
    rows = fault_table(read_faults(out), pd.read_parquet(out / "fsw.parquet"), summary)
    got = {r["unit"]: r for r in rows}
    assert (got["mag"]["detected_s"], got["mag"]["detection_delay_s"], got["mag"]["recovered_s"]) == (11.0, 1.0, 25.0)
    assert got["wheel_drive"]["detected_s"] == 32.5 and math.isnan(got["wheel_drive"]["recovered_s"])
    assert got["fsw"]["detected_s"] == got["fsw"]["recovered_s"] == 40.1
    assert got["fsw"]["detection_delay_s"] == pytest.approx(0.1)
    assert "resumed from t = 40.0 s" in got["fsw"]["how"]
    assert math.isnan(got["ground_link"]["detected_s"]) and got["ground_link"]["recovered_s"] == 60.0


def test_report_tables_the_faults_and_marks_every_time_plot(known_run):
    out, summary = known_run
    page = build_report(out).read_text()
    assert "<h2>Faults</h2>" in page
    assert 'data-fault="0"' in page and 'data-col="detected_s" data-value="11.0"' in page
    run = RunFiles(out, summary, None, pd.read_parquet(out / "fsw.parquet"))
    modes = dict((stem, plot) for stem, _, plot in PLOTS)["modes"]
    fig, caption = modes(run)
    (ax,) = fig.axes
    # one shaded span and one dashed start line per fault, each labelled unit.type
    assert len(ax.patches) == 4 and sum(1 for ln in ax.lines if ln.get_linestyle() == "--") == 4
    assert sorted(a.get_text() for a in ax.texts) == ["fsw.crash", "ground_link.lost", "mag.stuck",
                                                      "wheel_drive.off"]
    assert "4 faults injected" in caption
