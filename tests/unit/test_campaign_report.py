"""Expectations over a campaign table, their JUnit XML, and the report's axis of a vector key.

References: counts made by hand on a four-member table; the rotation angle of a
quaternion 2 acos(|w|); the JUnit XML schema's testsuite/testcase/failure elements.
"""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd

from bench.campaign.report import evaluate, key_axis, write_junit
from bench.campaign.spec import parse_expectation


def _table():
    return pd.DataFrame({
        "index": [0, 1, 2, 3],
        "end_reason": ["completed", "completed", "raised", "completed"],
        "pointing_error_rms_deg": [0.2, 0.9, math.nan, 1.5],
    })


def test_a_raised_or_missing_member_counts_against_an_expectation():
    df = _table()
    e = parse_expectation("pointing_error_rms_deg < 1 in 50 %")
    v = evaluate(df, [e], n_total=4)[0]
    assert v["passed"] and v["met"] == 2                  # members 0 and 1; 2 raised, 3 is above
    assert not evaluate(df, [parse_expectation("pointing_error_rms_deg < 1 in 51 %")], 4)[0]["passed"]
    # a fifth member that never ran: 2 of 5 = 40 %
    assert not evaluate(df, [e], n_total=5)[0]["passed"]
    missing = evaluate(df, [parse_expectation("no_such_metric < 1")], 4)[0]
    assert not missing["passed"] and "no metric 'no_such_metric'" in missing["message"]


def test_junit_xml_has_one_case_per_expectation(tmp_path):
    df = _table()
    verdicts = evaluate(df, [parse_expectation("pointing_error_rms_deg < 2 in 75 %"),
                             parse_expectation("pointing_error_rms_deg < 0.5")], 4)
    write_junit(tmp_path / "x.xml", verdicts, suite="campaign demo")
    suite = ET.parse(tmp_path / "x.xml").getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures")) == ("2", "1")
    cases = suite.findall("testcase")
    assert cases[0].find("failure") is None
    assert "held in 1 of 4 runs (25.0 %)" in cases[1].find("failure").get("message")


def test_report_axis_of_a_quaternion_key_is_the_rotation_angle():
    half = math.radians(5.0) / 2
    df = pd.DataFrame({"applied.attitude.q_ib": [[1.0, 0.0, 0.0, 0.0], [math.cos(half), 0.0, math.sin(half), 0.0]]})
    x, label = key_axis(df, "attitude.q_ib", [1.0, 0.0, 0.0, 0.0], "rotation")
    np.testing.assert_allclose(x, [0.0, 5.0], atol=1e-6)
    assert "deg" in label


def test_summary_table_gives_percentiles_per_grid_value():
    # reference: numpy's linear-interpolation percentiles of each value's members, by hand:
    # alpha 0 -> [1, 2, 3, 4, 5]: p50 3, p5 1.2, p95 4.8; alpha 15 -> [10, 20]: p50 15, p5 10.5, p95 19.5
    from bench.campaign.report import summary_table
    df = pd.DataFrame({"err": [1.0, 2.0, 3.0, 4.0, 5.0, 10.0, 20.0]})
    x = np.array([0.0] * 5 + [15.0] * 2)
    rows = summary_table(df, "alpha", x, "alpha", True, ["err"])
    assert rows[0] == ["alpha", "members", "err: p50 (p5 / p95)"]
    assert rows[1] == ["0", "5", "3 (1.2 / 4.8)"]
    assert rows[2] == ["15", "2", "15 (10.5 / 19.5)"]
