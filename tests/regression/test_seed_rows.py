"""Every row of docs/validation.md, failing ones included, rerun against the value the document shows.

Reference: docs/validation.json, the data `make validate` wrote beside the document
(each case's metrics, the commit and the source and scenario hashes it ran on, and the
metrics of its fast slice). A rerun on the same code gives the same numbers (the bench
is deterministic: one seed, one stream per device, compiled kernels that sum in a fixed
order), so each value is asserted to 1e-9 relative, the thesis figure and the row's
verdict beside it in the message. A case whose whole run is short is rerun whole in
`make test`; a long one is rerun on its fast slice (Case.slice_s of sim time) there and
whole under `-m slow`. When the code has changed since the document was written the
failure says so: rerun `make validate` (it reruns just the stale cases).
"""
import json
import math
from pathlib import Path

import pytest

from bench.validation.cases import CASES
from bench.validation.validate import run_case, run_slice, source_hash

REPO = Path(__file__).resolve().parents[2]
DOC_DATA = REPO / "docs" / "validation.json"
RTOL = 1e-9     # a rerun of the same code on the same machine: bit-identical, JSON round trip exact

_DATA = json.loads(DOC_DATA.read_text()) if DOC_DATA.exists() else {"cases": []}
_BY_NAME = {d["case"]: d for d in _DATA["cases"]}
_CASES = [c for c in CASES if c.name in _BY_NAME]


def _stale_note(doc: dict) -> str:
    now = source_hash()
    if doc.get("source_hash") != now:
        return (f" — docs/validation.md is stale for this case (run on {doc.get('commit', '?')[:12]}, source "
                f"{doc.get('source_hash', '?')[:8]}, the checkout's is {now[:8]}): rerun `make validate`")
    return ""


def _compare(got: dict, want: dict, what: str, doc: dict, figures=()) -> None:
    thesis = {f.metric: f for f in figures}
    bad = []
    for key, w in want.items():
        if not isinstance(w, (int, float)) or isinstance(w, bool) or not math.isfinite(w):
            continue
        if key.startswith(("attitude_cost_", "cost_vs_phase2_")):
            continue    # differences of two cases' rows (bench.validation.cases.add_attitude_cost), each checked
        g = got.get(key)
        if g is None or not math.isclose(float(g), float(w), rel_tol=RTOL, abs_tol=1e-12):
            f = thesis.get(key)
            beside = f" (thesis {f.thesis:g}, documented within: {f.within(float(w))})" if f else ""
            bad.append(f"{key}: now {g!r}, documented {w!r}{beside}")
    assert not bad, f"{what}: " + "; ".join(bad) + _stale_note(doc)


def test_every_case_is_documented():
    """The document has a row for every case (a case never run is not silently absent)."""
    missing = [c.name for c in CASES if c.name not in _BY_NAME]
    assert not missing, f"cases not in docs/validation.json: {missing}: run `make validate`"
    failed = [d["case"] for d in _DATA["cases"] if d.get("error")]
    assert not failed, f"cases that failed in the documented run: {failed}"


@pytest.mark.parametrize("case", [c for c in _CASES if c.slice_s is None], ids=lambda c: c.name)
def test_short_case_reproduces_its_documented_row(case, tmp_path):
    doc = _BY_NAME[case.name]
    res = run_case(case, tmp_path, with_slice=False)
    assert not res.error, res.error
    want = {f.metric: doc["metrics"][f.metric] for f in case.figures if f.metric in doc["metrics"]}
    _compare(res.metrics, want, case.name, doc, case.figures)


@pytest.mark.parametrize("case", [c for c in _CASES if c.slice_s is not None], ids=lambda c: c.name)
def test_long_case_slice_reproduces_its_documented_slice(case, tmp_path):
    doc = _BY_NAME[case.name]
    assert doc.get("slice_metrics"), f"{case.name}: no slice in docs/validation.json: rerun `make validate`"
    _compare(run_slice(case, tmp_path), doc["slice_metrics"], f"{case.name} (slice {case.slice_s:g} s)", doc)


@pytest.mark.slow
@pytest.mark.parametrize("case", [c for c in _CASES if c.slice_s is not None], ids=lambda c: c.name)
def test_long_case_reproduces_its_documented_row(case, tmp_path):
    doc = _BY_NAME[case.name]
    res = run_case(case, tmp_path, with_slice=False)
    assert not res.error, res.error
    want = {f.metric: doc["metrics"][f.metric] for f in case.figures if f.metric in doc["metrics"]}
    _compare(res.metrics, want, case.name, doc, case.figures)
