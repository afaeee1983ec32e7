"""Generated bad inputs: every numeric key of a scenario, every wrong type, every encoding.

Reference: docs/scenarios.md, "Validation" and "Limits": a value that is not a finite
number of the key's type and range is refused with a ScenarioError whose message names
the key path; a valid value loads and is kept exactly as written; the CLI exits 2 with
a one-paragraph message, no traceback, no process started and nothing written in --out.

The variants come from bench.scenario.variants: bases derived from
scenarios/quickstart.toml that together hold every numeric key of the schema (checked
below), the spacecraft spec's numeric keys reached through `spacecraft.overrides`, and
each sensor emulator's numeric parameters through `sensors.<device>.overrides`.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

import bench.run.runner  # noqa: F401 - imported before Popen is watched (a library probes on import)
from bench import cli
from bench.scenario import REPO_ROOT, ScenarioError, check_parts, validate_scenario
from bench.scenario import variants as v
from plant.spacecraft import SpecError, load_spacecraft
from sensors.params import resolve_params

SCENARIO_DIR = REPO_ROOT / "scenarios"
BASES = v.bases()
# keys refused whatever their value: reserved in the schema, not implemented by the plant
NOT_IMPLEMENTED = {"actuators.thruster.thrust_bias_frac"}
# spec vectors the loader normalises (documented: a direction), so not kept as written
NORMALISED = {"axis", "normal", "direction"}


def outcome(raw: dict):
    """(scenario, None) when the variant loads and its parts build, else (None, error)."""
    try:
        scn = validate_scenario(raw, source="variant", scenario_dir=SCENARIO_DIR)
        check_parts(scn)
        return scn, None
    except (ScenarioError, SpecError) as err:
        return None, err


def _scenario_keys():
    seen, cases = set(), []
    for name, raw in BASES.items():
        for path in v.numeric_leaves(raw):
            if v.dotted(path) not in seen:
                seen.add(v.dotted(path))
                cases.append(pytest.param(name, path, id=v.dotted(path)))
    return cases


def _named(path) -> str:
    """The key path a message must name: a vector item's vector ("attitude.w_body_degps"), else the key."""
    return v.dotted(path[:-1] if isinstance(path[-1], int) else path)


def test_bases_hold_every_numeric_key_of_the_schema():
    """If a numeric key is added to the schema, a base must hold it, or it is never fuzzed."""
    covered = {v.schema_path_of(p) for raw in BASES.values() for p in v.numeric_leaves(raw)}
    assert v.schema_numeric_paths() - covered == NOT_IMPLEMENTED
    for name, raw in BASES.items():
        scn, err = outcome(raw)
        assert err is None, f"base {name} must load: {err}"


@pytest.mark.parametrize("base,path", _scenario_keys())
def test_scenario_key(base, path):
    raw = BASES[base]
    for value in v.BAD_NUMBERS + v.WRONG_TYPES:
        scn, err = outcome(v.with_value(raw, path, value))
        assert err is not None, f"{v.dotted(path)} = {value!r} was accepted"
        assert _named(path) in str(err), f"{v.dotted(path)} = {value!r}: the message does not name it: {err}"
    for value in v.EDGE_NUMBERS:
        scn, err = outcome(v.with_value(raw, path, value))
        if err is None:  # a valid value is kept as written
            assert v.get(scn.to_dict(), path) == value
        else:
            assert _named(path) in str(err), f"{v.dotted(path)} = {value!r}: {err}"


SPEC_RAW = v.spacecraft_raw(BASES["quickstart"])


@pytest.mark.parametrize("path", [pytest.param(p, id=v.dotted(p)) for p in v.numeric_leaves(SPEC_RAW)])
def test_spacecraft_key_through_overrides(path):
    raw = BASES["quickstart"]
    leaf = next(p for p in reversed(path) if isinstance(p, str))
    for value in v.BAD_NUMBERS + v.WRONG_TYPES:
        scn, err = outcome(v.with_spacecraft_value(raw, SPEC_RAW, path, value))
        assert err is not None, f"spacecraft {v.dotted(path)} = {value!r} was accepted"
        assert "spacecraft.overrides" in str(err) and leaf in str(err), str(err)
    for value in v.EDGE_NUMBERS:
        variant = v.with_spacecraft_value(raw, SPEC_RAW, path, value)
        scn, err = outcome(variant)
        if err is None and leaf not in NORMALISED:
            spec = load_spacecraft(REPO_ROOT / raw["spacecraft"]["file"], variant["spacecraft"]["overrides"])
            assert v.get(spec.model_dump(), path) == value
        elif err is not None:
            assert leaf in str(err), str(err)


@pytest.mark.parametrize("device,key", [pytest.param(d, k, id=f"{d}.{k}")
                                        for d, keys in v.sensor_numeric_keys().items() for k in keys])
def test_sensor_parameter_through_overrides(device, key):
    raw = BASES["full"]  # every device enabled
    path = ("sensors", device, "overrides", key)
    for value in v.BAD_NUMBERS + ("4", {"x": 1.0}, True):
        scn, err = outcome(v.with_value(raw, path, value))
        assert err is not None, f"sensors.{device}.overrides.{key} = {value!r} was accepted"
        assert f"sensors.{device}.overrides" in str(err), str(err)
    for value in v.EDGE_NUMBERS + ([1.0],):
        scn, err = outcome(v.with_value(raw, path, value))
        if err is None:
            assert resolve_params(device, raw["sensors"][device].get("params"), {key: value})[key] == value
        else:
            assert f"sensors.{device}.overrides" in str(err), str(err)


# ------------------------------------------------------------------ encodings

QUICK_TEXT = v.QUICKSTART.read_text(encoding="utf-8").replace(
    'description = "', 'description = "déploiement, ', 1)


def _encoded_variants() -> dict[str, bytes]:
    data = QUICK_TEXT.encode("utf-8")
    cut = {f"truncated at {n}": data[:n] for n in range(0, len(data), max(1, len(data) // 40))}
    middle = data.index(b"duration_s = ") + len(b"duration_s = 11")
    return {"latin-1": QUICK_TEXT.encode("latin-1"), "UTF-16 with BOM": QUICK_TEXT.encode("utf-16"),
            "UTF-16-LE without BOM": QUICK_TEXT.encode("utf-16-le"),
            "NUL byte in a value": data[:middle] + b"\x00" + data[middle:],
            "NUL byte at the start": b"\x00" + data, "random bytes": bytes(range(256)) * 4, **cut}


@pytest.mark.parametrize("name", list(_encoded_variants()))
def test_encoding_refused_or_loaded(name, tmp_path, capsys, monkeypatch):
    started = v.refuse_processes(monkeypatch)
    path = tmp_path / "s.toml"
    path.write_bytes(_encoded_variants()[name])
    (tmp_path / "spacecraft").mkdir()
    (tmp_path / "spacecraft" / "3u.toml").write_bytes((REPO_ROOT / "spacecraft" / "3u.toml").read_bytes())
    from bench.scenario import load_scenario
    try:
        load_scenario(path)
        return  # a cut at a place that leaves a complete scenario: nothing to refuse
    except ScenarioError as err:
        text = str(err)
    if "UTF-16" in name or "latin-1" in name:
        assert "UTF-8" in text
    elif "NUL" in name or name == "random bytes":
        assert "not valid TOML" in text or "UTF-8" in text
    code = cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err_text = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err_text and err_text.strip()
    assert not (tmp_path / "out").exists() and started == []


# ------------------------------------------------------------------ through the CLI

def _cli_cases():
    """One NaN and one string per scenario key, one NaN per spacecraft and sensor key."""
    cases = []
    for base, path in ((p.values[0], p.values[1]) for p in _scenario_keys()):
        for value in (math.nan, "4"):
            cases.append(pytest.param(v.with_value(BASES[base], path, value), _named(path),
                                      id=f"{v.dotted(path)}={value!r}"))
    for path in v.numeric_leaves(SPEC_RAW):
        cases.append(pytest.param(v.with_spacecraft_value(BASES["quickstart"], SPEC_RAW, path, math.nan),
                                  f"spacecraft.overrides.{_named(path)}", id=f"spec.{v.dotted(path)}"))
    for device, keys in v.sensor_numeric_keys().items():
        for key in keys:
            cases.append(pytest.param(v.with_value(BASES["full"], ("sensors", device, "overrides", key), math.inf),
                                      f"sensors.{device}.overrides.{key}", id=f"sensors.{device}.{key}"))
    return cases


def _write(tmp_path: Path, raw: dict) -> Path:
    raw = dict(raw, spacecraft=dict(raw["spacecraft"], file=str(REPO_ROOT / raw["spacecraft"]["file"])))
    path = tmp_path / "variant.toml"
    path.write_text(v.to_toml(raw), encoding="utf-8")
    return path


@pytest.mark.parametrize("raw,key", _cli_cases())
def test_cli_refuses_with_exit_2_before_anything_starts(raw, key, tmp_path, capsys, monkeypatch):
    started = v.refuse_processes(monkeypatch)
    out = tmp_path / "out"
    code = cli.main(["run", str(_write(tmp_path, raw)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert key in err, err
    assert "Traceback" not in err and "\n\n" not in err.strip()  # one paragraph
    assert not out.exists() and started == []


SUBPROCESS_CASES = {
    "NaN duration": (lambda tmp: _write(tmp, v.with_value(BASES["quickstart"], ("run", "duration_s"), math.nan)),
                     [], "run.duration_s"),
    "latin-1 file": (lambda tmp: (tmp / "l1.toml").write_bytes(QUICK_TEXT.encode("latin-1")) and tmp / "l1.toml",
                     [], "UTF-8"),
    "--duration inf": (lambda tmp: v.QUICKSTART, ["--duration", "inf"], "--duration"),
    "--out at a file": (lambda tmp: v.QUICKSTART, ["--out", str(v.QUICKSTART)], "is a file"),
    "--transport bogus": (lambda tmp: v.QUICKSTART, ["--transport", "bogus"], "--transport"),
}


@pytest.mark.parametrize("case", list(SUBPROCESS_CASES))
def test_cli_subprocess_exit_2_no_traceback(case, tmp_path):
    make, extra, key = SUBPROCESS_CASES[case]
    scenario = make(tmp_path)
    out = tmp_path / "out"
    args = ["--out", str(out)] if "--out" not in extra else []
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "bench", "run", str(scenario), *args, "--quiet", *extra],
                          capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert key in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
    assert not (tmp_path / "runs").exists()
