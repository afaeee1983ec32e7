"""The validation document's rules: row kinds, tolerances that can fail, undefined rows, staleness, numbers from runs.

Reference: the issue's review of docs/validation.md. A perfect 0 % estimate must fail
the spin-up rows (their thesis values are 0.004–0.57 %); a row 1533 % off must not be
"yes"; the θ = 180° full-burn rows have no value; the headline counts only reproduced
rows; a result is reused only on the same source and scenario hashes; the notes carry
no number that did not come from a run.
"""
import math
import re

import pytest

from bench.validation import doc as vdoc
from bench.validation import validate as vval
from bench.validation.cases import (BEYOND_KIND, CALIBRATED, CASES, CROSS_CHECK, REPRODUCED, SENSITIVITY, CaseResult,
                                    Figure)

BY_NAME = {c.name: c for c in CASES}


def _fig(case_name, metric="thrust_error_final_pct"):
    return next(f for f in BY_NAME[case_name].figures if f.metric == metric)


def test_a_perfect_zero_fails_every_spinup_row():
    rows = [c for c in CASES if c.name.startswith("seed001_spinup_") and "om" not in c.name]
    assert len(rows) == 22
    for c in rows:
        f = c.figures[0]
        assert f.within(0.0) is False, c.name
        assert f.within(f.thesis) is True, c.name


def test_a_row_1533_percent_off_is_not_within():
    f = _fig("seed001_spinup_elec_o05")
    assert f.thesis == pytest.approx(-0.0111088)
    assert f.within(f.thesis * (1 - 15.3371)) is False     # the old document's −0.1815 %, marked "yes"
    assert f.within(f.thesis * 1.4) is True


def test_the_undefined_rows_print_no_number_and_are_not_within():
    for name in ("seed001_elec_u180_a00_ideal", "seed001_elec_u180_a15_noisy"):
        f = _fig(name, "thrust_error_peak_pct")
        assert f.undefined and "denominator" in f.undefined
        assert f.within(1.0) is False
        assert f.tolerance_text() == "—"


def test_apogee_rows_state_both_definitions():
    labels = {f.metric: f for f in BY_NAME["seed000_phase2"].figures}
    assert {"apogee_change_km", "apogee_change_elements_km"} <= set(labels)
    # the osculating figure quoted by the old notes (−5.1 km) is outside the thesis's −3 km
    assert labels["apogee_change_elements_km"].within(-5.1) is False


def test_every_thesis_row_says_what_it_is_and_why_its_tolerance():
    for c in CASES:
        for f in c.figures:
            if f.kind in (REPRODUCED, CALIBRATED, CROSS_CHECK):
                assert f.tol_reason or f.undefined, (c.name, f.label)
            if f.kind == CALIBRATED:
                assert f.calibration, (c.name, f.label)
    # the seed 000 calibrations are named where the issue found them
    kinds = {f.metric: f.kind for f in BY_NAME["seed000_phase2"].figures}
    assert kinds["energy_error_mean_steady_m2ps2"] == CALIBRATED
    assert kinds["ekf_pos_rms_steady_m"] == CALIBRATED
    assert kinds["nodal_rate_degpd"] == REPRODUCED
    # Phase I flown: the deorbit's physics is the open loop's (cross-checks); its end, declared
    # by the flight software and checked against the truth, is the bench's own (beyond the thesis)
    p1 = {f.metric: f.kind for f in BY_NAME["seed000_phase1"].figures}
    assert {p1[k] for k in ("duration_days", "delta_v_mps", "propellant_used_kg")} == {CROSS_CHECK}
    assert p1["end_energy_error_truth_sigmas"] == BEYOND_KIND


def test_a_calibrated_row_must_name_its_calibration():
    with pytest.raises(ValueError, match="calibration"):
        Figure("x", "m", 1.0, tol_rel=0.1, kind=CALIBRATED, tol_reason="r")
    with pytest.raises(ValueError, match="tol_reason"):
        Figure("x", "m", 1.0, tol_rel=0.1)
    with pytest.raises(ValueError, match="kind"):
        Figure("x", "m", 1.0, tol_rel=0.1, kind="fitted", tol_reason="r")


def _result(case, value, **kw):
    return CaseResult(case, {case.figures[0].metric: value}, **kw)


def test_headline_counts_only_reproduced_rows():
    rep = BY_NAME["seed002_t33_a00"]          # reproduced, thesis 1603 s
    cal = BY_NAME["seed000_phase1_open_loop"]  # calibrated rows
    results = [_result(rep, 1603.0), _result(cal, 25.21)]
    text = " ".join(vdoc.headline(results))
    assert "within their tolerance: 1 of 1" in text
    assert "3 calibrated rows" in text
    results = [_result(rep, 2000.0), _result(cal, 25.21)]
    assert "within their tolerance: 0 of 1" in " ".join(vdoc.headline(results))


def test_notes_take_their_numbers_from_the_runs():
    case = BY_NAME["seed002_t33_a00"]
    r = CaseResult(case, {"fall_time_s": 1603.0}, wall_time_s=1.25)
    by_name = {case.name: r}
    assert vdoc.fill_numbers("{seed002_t33_a00/fall_time_s:.0f} s", by_name) == "1603 s"
    assert vdoc.fill_numbers("{seed002_t33_a00/fall_time_s*0.001:.2f} ks", by_name) == "1.60 ks"
    assert vdoc.fill_numbers("{seed002_t33_a00/wall_time_s:.1f}", by_name) == "1.2"
    assert "not run" in vdoc.fill_numbers("{seed002_t33_a05/fall_time_s}", by_name)


def test_notes_quote_no_typed_bench_number():
    """Every bench number in the notes is a {case/metric} reference. What is left are
    citations (thesis, extract, data sheets, geometry, settings); this pins that no
    note carries a bench value as a literal, by the phrases the old notes used."""
    text = " ".join([*sum(vdoc.SEED_NOTES.values(), []), *sum(vdoc.BEYOND_NOTES.values(), [])])
    for typed in ("−12.9", "16.7", "2.09 m", "0.98 m", "0.95 m", "5.1 km", "13 minutes", "54.6", "56.8",
                  "−39.5", "−0.06 %", "−0.13 %", "within 6 %"):
        assert typed not in text, typed
    assert len(re.findall(r"\{[A-Za-z0-9_.]+/[A-Za-z0-9_]+", text)) >= 20
    for ref in re.findall(r"\{([A-Za-z0-9_.]+)/", text):
        assert ref in BY_NAME, f"a note refers to case {ref!r}, which does not exist"


def test_stale_reason_reruns_what_changed(monkeypatch):
    case = BY_NAME["seed002_t33_a00"]
    scn_hash = vval.case_scenario_hash(case)
    fresh = CaseResult(case, {"fall_time_s": 1603.0}, source_hash="S", scenario_hash=scn_hash, commit="c",
                       case_hash=vval.case_hash(case))
    assert vval.stale_reason(fresh, case, "S") == ""
    assert vval.stale_reason(fresh, case, "T") == "code changed"
    assert vval.stale_reason(None, case, "S") == "not run"
    other = CaseResult(case, {}, source_hash="S", scenario_hash="x" * 64, case_hash=vval.case_hash(case))
    assert vval.stale_reason(other, case, "S") == "scenario changed"
    moved = CaseResult(case, {}, source_hash="S", scenario_hash=scn_hash, case_hash="y" * 64)
    assert vval.stale_reason(moved, case, "S") == "case changed"
    failed = CaseResult(case, {}, source_hash="S", scenario_hash=scn_hash, error="boom")
    assert vval.stale_reason(failed, case, "S") == "failed before"


def test_validate_reuses_fresh_and_reruns_stale(monkeypatch, tmp_path):
    ran = []
    case = BY_NAME["seed002_t33_a00"]

    def fake_run(c, out_root, with_slice=True):
        ran.append(c.name)
        return CaseResult(c, {"fall_time_s": 1603.0}, "reentry", 1603.0, 0.1, commit="abc",
                          source_hash=vval.source_hash(), scenario_hash=vval.case_scenario_hash(c),
                          case_hash=vval.case_hash(c))

    monkeypatch.setattr(vval, "run_case", fake_run)
    vval.validate(tmp_path, None, only="seed002_t33_a00", quiet=True)
    assert ran == ["seed002_t33_a00"]
    prev = vval._load_previous(tmp_path)
    assert vval.stale_reason(prev[case.name], case, vval.source_hash()) == ""
    # a second validate of everything reruns the never-run cases but not the fresh one
    monkeypatch.setattr(vval, "CASES", (case, BY_NAME["seed002_t33_a05"]))
    ran.clear()
    vval.validate(tmp_path, None, quiet=True)
    assert ran == ["seed002_t33_a05"]


def test_source_hash_follows_the_files(tmp_path, monkeypatch):
    (tmp_path / "plant").mkdir()
    (tmp_path / "plant" / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(vval, "SOURCE_PATHS", ("plant",))
    h1 = vval.source_hash(tmp_path)
    (tmp_path / "plant" / "a.py").write_text("x = 2\n")
    assert vval.source_hash(tmp_path) != h1
    (tmp_path / "plant" / "a.py").write_text("x = 1\n")
    assert vval.source_hash(tmp_path) == h1


def test_sensitivity_rows_have_no_thesis_value():
    for c in CASES:
        for f in c.figures:
            if f.kind == SENSITIVITY:
                assert math.isnan(f.thesis) and f.within(1.0) is None
