"""The sensors' compiled kernels reproduce the per-sample Python models they replaced,
signal for signal: `tests/data/sensor_frames_reference.npz` was recorded from that code
(commit "Sensor frame reference: ..."), over the cases of `tests.sensor_reference_cases`
(several seeds, faults armed and removed, latency, dropouts, outages, saturation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.sensor_reference_cases import CASES, SEEDS, encode, run_case

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "sensor_frames_reference.npz"


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_frames_identical_to_reference(reference, case, seed):
    rows, names = encode(run_case(case, seed))
    ref_rows = reference[f"{case}/{seed}/rows"]
    ref_names = list(reference[f"{case}/{seed}/names"])
    assert names == ref_names
    assert rows.shape == ref_rows.shape
    diff = np.flatnonzero((rows != ref_rows).any(axis=1))
    assert diff.size == 0, f"first differing signal row {diff[0]}: {rows[diff[0]]} != {ref_rows[diff[0]]}"
