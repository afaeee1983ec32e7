"""`cubesat-bench env …` prints what the bench's models believe, as JSON, and refuses bad input.

References: the NOAA/BGS WMM2025 test values (shipped in
plant/environment/data/wmm_2025_test_values.txt, Table 6 of the WMM2025 report), the
pymsis library for the density, ERFA's epv00 for the Sun.
"""

import json
import subprocess
import sys

import erfa
import numpy as np
import pymsis
import pytest



def _env(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bench", "env", *args], capture_output=True, text=True, timeout=120)


def _rows():
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / "plant/environment/data/wmm_2025_test_values.txt"
    return [list(map(float, line.split())) for line in path.read_text().splitlines()
            if line.strip() and not line.startswith("#")]


@pytest.mark.parametrize("row", _rows()[:3] + _rows()[-2:])
def test_field_matches_noaa_test_values(row):
    date, h_km, lat, lon, x, y, z, hh, f, inc, dec = row[:11]
    res = _env("field", "--lat", str(lat), "--lon", str(lon), "--height-km", str(h_km), "--date", str(date))
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key, ref in (("X_nT", x), ("Y_nT", y), ("Z_nT", z), ("H_nT", hh), ("F_nT", f)):
        assert out[key] == pytest.approx(ref, abs=0.1), key   # published to 0.1 nT
    assert out["I_deg"] == pytest.approx(inc, abs=0.01)
    assert out["D_deg"] == pytest.approx(dec, abs=0.01)


def test_density_equals_pymsis():
    res = _env("density", "--lat", "51.6", "--lon", "10", "--height-km", "300", "--utc", "2025-06-01T12:00:00Z",
               "--f107", "150", "--f107a", "140", "--ap", "12")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    ref = pymsis.calculate(np.datetime64("2025-06-01T12:00:00"), 10.0, 51.6, 300.0, f107s=[150.0], f107as=[140.0],
                           aps=[[12.0] * 7], version=2.1)
    assert out["rho_kgpm3"] == pytest.approx(float(np.squeeze(ref)[0]), rel=1e-12)


def test_sun_direction_matches_erfa():
    res = _env("sun", "--utc", "2025-03-20T12:00:00Z", "--r-eci-km", "7000", "0", "0")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    jd = 2460754.5 + 0.5
    pvh, _ = erfa.epv00(jd, 69.184 / 86400.0)
    ref = -np.asarray(pvh["p"])
    ang = np.degrees(np.arccos(np.clip(np.dot(out["sun_gcrf_unit"], ref / np.linalg.norm(ref)), -1, 1)))
    assert ang < 0.011   # Almanac low-precision formula, 0.01 deg class
    assert 0.0 <= out["sun_fraction_conical"] <= 1.0


@pytest.mark.parametrize("args, needle", [
    (("field", "--lat", "95", "--lon", "0", "--height-km", "0", "--date", "2026.0"), "--lat"),
    (("field", "--lat", "10", "--lon", "0", "--height-km", "0", "--date", "2031.0"), "--date"),
    (("density", "--lat", "0", "--lon", "0", "--height-km", "300", "--utc", "yesterday"), "--utc"),
    (("sun", "--utc", "2025-01-01T00:00:00Z", "--r-eci-km", "10", "0", "0"), "--r-eci-km"),
])
def test_bad_arguments_get_a_clear_error(args, needle):
    res = _env(*args)
    assert res.returncode == 2
    assert needle in res.stderr
    assert res.stdout == ""
