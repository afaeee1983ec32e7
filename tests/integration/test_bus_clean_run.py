"""A clean hil run of the quick-start breaks no contract and refuses no input.

Reference: the checks of protocols/lockstep.py (both ends) and the input guard of
firmware_sim.core must not fire on the bench's own traffic: 0 contract violations
at the plant's end (summary.json "lockstep") and at the flight software's (its exit
line in fsw_stderr.log), 0 refused frames and 0 guarded faults in every fsw.parquet
row, every tick acknowledged.
"""
import ast
import json

import pyarrow.parquet as pq
import pytest

from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario

pytestmark = [pytest.mark.bus, pytest.mark.timeout(180)]


def test_clean_hil_run_has_no_violation_and_no_refusal(tmp_path):
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml", ["output.plots=false"])
    run_scenario(scn, RunOptions(out_dir=tmp_path, mode="hil", duration_s=20.0, quiet=True, report=False))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["end_reason"] == "completed"
    plant = summary["lockstep"]
    assert plant["contract_violations"] == 0 and plant["acked"] == plant["ticks"] == 200
    exit_line = (tmp_path / "fsw_stderr.log").read_text().splitlines()[-1]
    fsw_lockstep = ast.literal_eval(exit_line.split("lockstep ", 1)[1].split(", mavlink", 1)[0])
    assert fsw_lockstep["contract_violations"] == 0 and fsw_lockstep["ticks"] == 200
    fsw = pq.read_table(tmp_path / "fsw.parquet", columns=["frames_rejected", "fsw_faults"]).to_pydict()
    assert len(fsw["frames_rejected"]) >= 20        # the rows the log keeps (one in N)
    assert set(fsw["frames_rejected"]) == {0} and set(fsw["fsw_faults"]) == {0}
