"""Mutated variants of a scenario, for the input tests and benchmarks/fuzz_scenario.py.

Owns the catalogue of what a scenario may hold that is a number: every numeric key of
the schema (walked from the models), the spacecraft spec's numeric keys (reached
through `spacecraft.overrides`) and the sensor emulators' parameters (through
`sensors.<device>.overrides`); bases derived from scenarios/quickstart.toml in which
every one of them appears; the bad values and wrong types to put there; and a TOML
writer that can spell them (nan, inf), so a variant can be run through the CLI.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
import typing
from typing import Any, Iterator

from pydantic import BaseModel

from bench.scenario.base import REPO_ROOT
from bench.scenario.loading import toml_literal
from bench.scenario.fsw import _GAINS
from bench.scenario.schema_walk import _node_of, _unwrap

QUICKSTART = REPO_ROOT / "scenarios" / "quickstart.toml"
# values no numeric key takes (1e300: far above every bound of a CubeSat run)
BAD_NUMBERS = (math.nan, math.inf, -math.inf, 1e300)
# values some keys take and others refuse
EDGE_NUMBERS = (-1.0, 0.0)
# a string, a list, a table and a boolean where a number belongs
WRONG_TYPES = ("4", [1.0], {"x": 1.0}, True)

Path_ = tuple  # a key path: ("orbit", "altitude_km") or ("attitude", "w_body_degps", 0)


def quickstart_raw() -> dict[str, Any]:
    return tomllib.loads(QUICKSTART.read_text(encoding="utf-8"))


def bases() -> dict[str, dict[str, Any]]:
    """Valid scenario tables derived from the quick-start; together they hold every
    numeric key of the schema (each orbit form, gravity "sh", burns, a target, every
    optional number set)."""
    q = quickstart_raw()
    out = {"quickstart": q}
    orbit_angles = {k: q["orbit"][k] for k in ("raan_deg", "argp_deg", "true_anomaly_deg")}
    a_e = copy.deepcopy(q)
    a_e["orbit"] = {"a_km": 6778.137, "e": 0.001, "inclination_deg": 51.64, **orbit_angles}
    out["a_e"] = a_e
    pa = copy.deepcopy(q)
    pa["orbit"] = {"perigee_altitude_km": 390.0, "apogee_altitude_km": 410.0, "inclination_deg": 51.64,
                   **orbit_angles}
    out["perigee_apogee"] = pa
    cart = copy.deepcopy(q)
    cart["orbit"] = {"r_eci_m": [6778137.0, 0.0, 0.0], "v_eci_mps": [0.0, 4751.0, 5999.0]}
    out["cartesian"] = cart
    full = copy.deepcopy(q)
    full["run"].update(realtime_factor=50.0)
    full["fsw"]["mode_sequence"] = ["detumble", "sun_point", "nominal", "manoeuvre"]
    full["fsw"].update(mavlink_instance=3, mavlink_system_id=42, watchdog_s=5.0)
    full["fsw"]["burns"] = [{"start_s": 100.0, "duration_s": 5.0, "thrust_N": 1.0e-4},
                            {"true_latitude_deg": 90.0, "not_before_s": 10.0, "duration_s": 5.0, "thrust_N": 1.0e-4}]
    full["fsw"]["target"] = {"perigee_altitude_km": 390.0, "apogee_altitude_km": 400.0, "inclination_deg": 51.64,
                             "raan_deg": 0.0, "argp_deg": 0.0, "true_anomaly_deg": 0.0}
    full["fsw"]["gains"] = {"attitude": {"kp": 2.0e-4, "kd": 4.0e-3},
                            "energy": {"c": 8.0e5, "off_when_surplus": 1.0, "direction": 1.0},
                            "ekf": {"q_sqrt": 2.5e-4, "zonal_degree": 6, "burn_q_frac": 0.05}}
    full["sensors"]["fss"] = {"enabled": True, "rate_hz": 10.0}
    for device in ("gps", "mag", "css", "fss", "imu", "tach"):
        full["sensors"][device].update(latency_ticks=1, dropout_frac=0.01)
    full["attitude"]["pointing_error_rsw_deg"] = [0.0, 0.0, 1.0]
    full["actuators"]["thruster"].update(misalignment_deg=0.5, position_m=[0.0, 0.0, -0.17025])
    full["output"].update(truth_rate_hz=2.0, fsw_rate_hz=2.0)
    full["faults"] = [{"unit": "mag", "type": "stuck", "start_s": 10.0, "end_s": 20.0},
                      {"unit": "bus", "type": "loss", "start_s": 5.0, "parameters": {"rate": 0.5}}]
    full["fsw"]["knowledge"] = {
        "mass_kg": 4.0, "inertia_kgm2": [[0.042, 0.0, 0.0], [0.0, 0.043, 0.0], [0.0, 0.0, 0.0066]],
        "com_body_m": [0.0, 0.0, 0.016], "drag_area_m2": 0.01, "drag_cd": 2.2, "thruster_axis_body": [0.0, 0.0, 1.0],
        "thruster_position_body_m": [0.0, 0.0, -0.17025], "thrust_min_N": 6.0e-5, "thrust_max_N": 1.75e-4,
        "isp_s": 500.0, "mag_sigma_nT": 104.0, "css_sigma_rad": 0.0123, "fss_sigma_rad": 0.0035,
        "gps_sigma_r_m": 7.13, "gps_sigma_v_mps": 0.089, "gyro_arw_rad_sqrts": 2.9e-5, "gyro_rrw_rad_s1p5": 1.0e-7,
        "accel_sigma_mps2": 3.1e-5, "accel_bias_sigma_mps2": 9.8e-6, "mag_sys_nT": 103.0, "css_sys_rad": 0.0049}
    out["full"] = full
    sh = copy.deepcopy(q)
    sh["environment"]["gravity"] = "sh"
    del sh["environment"]["zonal_degree"]
    sh["environment"]["sh_degree"] = 8
    out["sh"] = sh
    return out


def numeric_leaves(node: Any, prefix: Path_ = ()) -> Iterator[Path_]:
    """Paths of every int or float (not bool) in a raw table, list items by index."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from numeric_leaves(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from numeric_leaves(value, prefix + (i,))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield prefix


def schema_numeric_paths() -> set[str]:
    """Every numeric key of the scenario schema, dotted, list items as N ("fsw.burns.N.duration_s"),
    the gains of fsw.gains included; free-form override tables are not walked here."""
    from bench.scenario.model import Scenario

    found: set[str] = set()

    def numeric(node: Any) -> bool:
        if typing.get_origin(node) is typing.Literal:
            return all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in typing.get_args(node))
        return node in (int, float)

    def walk(model: type[BaseModel], prefix: str) -> None:
        for key, field in model.model_fields.items():
            node = _node_of(field.annotation)
            path = f"{prefix}{key}"
            if isinstance(node, type) and issubclass(node, BaseModel):
                walk(node, path + ".")
            elif typing.get_origin(node) is list:
                item = _unwrap(typing.get_args(node)[0])
                if isinstance(item, type) and issubclass(item, BaseModel):
                    walk(item, path + ".N.")
                elif numeric(item):
                    found.add(path)
            elif numeric(node):
                found.add(path)

    walk(Scenario, "")
    found |= {f"fsw.gains.{group}.{key}" for group, keys in _GAINS.items() for key in keys}
    return found


def dotted(path: Path_) -> str:
    return ".".join(str(p) for p in path)


def schema_path_of(path: Path_) -> str:
    """The schema key a raw path sets: list indices of tables become N, a vector's item its vector."""
    parts: list[str] = []
    for i, part in enumerate(path):
        if isinstance(part, int):
            if i == len(path) - 1:
                break  # an item of a vector of numbers: the vector's key
            parts.append("N")
        else:
            parts.append(part)
    return ".".join(parts)


def get(raw: Any, path: Path_) -> Any:
    for part in path:
        raw = raw[part]
    return raw


def with_value(raw: dict[str, Any], path: Path_, value: Any) -> dict[str, Any]:
    """A deep copy of ``raw`` with ``value`` at ``path`` (missing tables created)."""
    out = copy.deepcopy(raw)
    node = out
    for part in path[:-1]:
        node = node.setdefault(part, {}) if isinstance(node, dict) else node[part]
    node[path[-1]] = copy.deepcopy(value)
    return out


def spacecraft_raw(raw: dict[str, Any]) -> dict[str, Any]:
    path = REPO_ROOT / raw["spacecraft"]["file"]
    return tomllib.loads(path.read_text(encoding="utf-8"))


def with_spacecraft_value(raw: dict[str, Any], spec_raw: dict[str, Any], path: Path_, value: Any) -> dict[str, Any]:
    """``raw`` whose spacecraft.overrides put ``value`` at ``path`` of the spec: a table
    key alone, or a whole list copied from the file (overrides replace lists whole)."""
    out = copy.deepcopy(raw)
    overrides = out["spacecraft"].setdefault("overrides", {})
    top = path[0]
    if any(isinstance(p, int) for p in path[:-1]) or isinstance(spec_raw[top], list):
        overrides[top] = with_value({top: spec_raw[top]}, path, value)[top]
    else:
        node = overrides
        for part in path[:-1]:
            node = node.setdefault(part, {})
        node[path[-1]] = copy.deepcopy(value)
    return out


def sensor_numeric_keys() -> dict[str, list[str]]:
    """Numeric parameters of each device's parameter sets (sensors.params)."""
    from sensors.params import PARAMETER_SETS

    keys: dict[str, list[str]] = {}
    for device, sets in PARAMETER_SETS.items():
        names = sorted({k for params in sets.values() for k, v in params.items()
                        if isinstance(v, (int, float, tuple)) and not isinstance(v, bool)})
        keys[device] = names
    return keys


# ------------------------------------------------------------------ writing TOML

def to_toml(raw: dict[str, Any]) -> str:
    """A scenario table as TOML: one [table] per top-level key, nested tables inline;
    top-level values that are not tables ([[faults]] as an inline list) come first, as
    TOML puts every key after a [table] header into that table."""
    lines = [f"{json.dumps(key)} = {toml_literal(content, nonfinite=True)}"
             for key, content in raw.items() if not isinstance(content, dict)]
    for table, content in raw.items():
        if not isinstance(content, dict):
            continue
        lines.append(f"[{json.dumps(table)}]")
        lines += [f"{json.dumps(str(k))} = {toml_literal(v, nonfinite=True)}" for k, v in content.items()]
        lines.append("")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ watching a refusal

def refuse_processes(monkeypatch) -> list:
    """Make starting any process or bus relay fail loudly (pytest's ``monkeypatch``);
    returns the list of what was attempted, which a refused run leaves empty."""
    import subprocess

    from protocols import transport

    started: list = []

    def refuse(*args, **kwargs):
        started.append(args)
        raise AssertionError(f"a process was started: {args}")
    monkeypatch.setattr(subprocess, "Popen", refuse)
    monkeypatch.setattr(transport.RemoteServer, "start", refuse)
    return started
