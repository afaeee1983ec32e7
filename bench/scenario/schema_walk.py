"""The scenario schema as a tree of key paths: what keys exist at a path, "did you mean"
hints for unknown keys, and the list of every documented key path (docs/scenarios.md
must name each one). Used by --set overrides and by the error messages.
"""

from __future__ import annotations

import difflib
import types
import typing
from typing import Annotated, Any, Sequence

from pydantic import BaseModel

_SYNONYMS = {
    "gyro": "imu",
    "gyroscope": "imu",
    "magnetometer": "mag",
    "magnetometers": "mag",
    "sun_sensor": "css",
    "sun_sensors": "css",
    "coarse_sun_sensors": "css",
    "fine_sun_sensor": "fss",
    "gnss": "gps",
    "tachometer": "tach",
    "tachometers": "tach",
    "wheel": "wheels",
    "reaction_wheels": "wheels",
    "thrusters": "thruster",
    "magnetorquer": "magnetorquers",
    "mtq": "magnetorquers",
    "inc_deg": "inclination_deg",
    "i_deg": "inclination_deg",
    "ecc": "e",
    "eccentricity": "e",
    "sma_km": "a_km",
    "nu_deg": "true_anomaly_deg",
    "ta_deg": "true_anomaly_deg",
    "aop_deg": "argp_deg",
    "burn": "burns",
    "q": "q_ib",
    "quaternion": "q_ib",
    "f107": "f107_sfu",
    "f107a": "f107a_sfu",
}


def _unwrap(annotation: Any) -> Any:
    """Strip Annotated/Optional from a field type."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            annotation = args[0] if len(args) == 1 else annotation
            if len(args) != 1:
                return annotation
        else:
            return annotation


_FREE = object()  # marker: a free-form table, any key below is accepted


def _child(node: Any, key: str) -> tuple[bool, Any]:
    """(exists, child node) of one key path step in the schema."""
    if node is _FREE:
        return True, _FREE
    if isinstance(node, type) and issubclass(node, BaseModel):
        field = node.model_fields.get(key)
        if field is None:
            return False, None
        return True, _node_of(field.annotation)
    origin = typing.get_origin(node)
    if origin is list and key.isdigit():
        return True, _node_of(typing.get_args(node)[0])
    if origin is dict:
        return True, _node_of(typing.get_args(node)[1])
    return False, None


def _node_of(annotation: Any) -> Any:
    node = _unwrap(annotation)
    if node is Any or (typing.get_origin(node) is dict and _unwrap(typing.get_args(node)[1]) is Any):
        return _FREE
    return node


def _keys_at(node: Any) -> list[str]:
    if isinstance(node, type) and issubclass(node, BaseModel):
        return list(node.model_fields)
    return []


def _suggest(key: str, allowed: Sequence[str]) -> str:
    """A "did you mean" hint: synonyms, same stem with another unit suffix, then similarity."""
    if key in _SYNONYMS and _SYNONYMS[key] in allowed:
        return _SYNONYMS[key]
    stem = key.rsplit("_", 1)[0] if "_" in key else key
    same_stem = [k for k in allowed if k != key and (k.rsplit("_", 1)[0] == stem or k == stem)]
    if same_stem:
        return same_stem[0]
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    return close[0] if close else ""


def schema_key_paths() -> list[str]:
    """Every documented key path of the schema ("run.duration_s", "fsw.burns.N.kind", ...)."""
    paths: list[str] = []

    def walk(node: Any, prefix: str) -> None:
        for key in _keys_at(node):
            child = _node_of(node.model_fields[key].annotation)
            path = f"{prefix}{key}"
            if typing.get_origin(child) is list and isinstance(
                    _unwrap(typing.get_args(child)[0]), type) and issubclass(
                    _unwrap(typing.get_args(child)[0]), BaseModel):
                paths.append(path)
                walk(_unwrap(typing.get_args(child)[0]), f"{path}.N.")
            elif isinstance(child, type) and issubclass(child, BaseModel):
                walk(child, f"{path}.")
            else:
                paths.append(path)

    from bench.scenario.model import Scenario

    walk(Scenario, "")
    return paths
