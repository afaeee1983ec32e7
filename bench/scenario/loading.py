"""Loading a scenario: reading the file (UTF-8 TOML), applying --set overrides to the
raw table, and validating it into a frozen `Scenario`, every problem reported at once
as a `ScenarioError`.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
import typing
from pathlib import Path
from typing import Any, Sequence

from pydantic import ValidationError

from bench.scenario.base import REPO_ROOT
from bench.scenario.errors import Problem, ScenarioError, _problem
from bench.scenario.model import Scenario
from bench.scenario.schema_walk import _child, _keys_at, _suggest

def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario file; raise ScenarioError listing every problem.

    ``overrides`` are the CLI's repeatable ``--set path.to.key=value``: the value is read
    as a TOML literal (``10``, ``1.5e-4``, ``true``, ``[1, 0, 0]``, ``"text"``), or taken
    as a plain string when it is not one, and applied to the raw table before validation;
    an empty value (``orbit.altitude_km=``) removes the key.
    """
    path = Path(path)
    source = str(path)
    raw = _read_toml(path, source)
    raw.setdefault("run", {})
    if isinstance(raw["run"], dict):
        # the file's name, made a valid run name (a folder name: no leading dot)
        default = re.sub(r"[^A-Za-z0-9_.\-]", "_", path.stem).lstrip(".-")[:80] or "scenario"
        raw["run"].setdefault("name", default)
    scenario = validate_scenario(raw, overrides, source=source, scenario_dir=path.resolve().parent)
    scenario._source = path.resolve()
    return scenario


def _read_toml(path: Path, source: str) -> dict[str, Any]:
    """The file's TOML table; every way of failing is a ScenarioError saying what to fix."""
    def fail(message: str) -> ScenarioError:
        return ScenarioError(source, [Problem("", message)])

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise fail(f"file not found: {path}") from None
    except IsADirectoryError:
        raise fail(f"{path} is a folder — give the scenario's .toml file") from None
    except (OSError, ValueError) as exc:  # permissions, a NUL in the name, ...
        raise fail(f"cannot read {path}: {getattr(exc, 'strerror', None) or exc}") from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise fail("the file is UTF-16 text — save it as UTF-8 (TOML files are UTF-8)")
    try:
        text = data.decode("utf-8-sig")  # a UTF-8 byte-order mark is harmless: accepted
    except UnicodeDecodeError as exc:
        raise fail(f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start} — save the file as "
                   "UTF-8 (TOML files are UTF-8; latin-1 letters such as é must be re-encoded)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise fail(f"not valid TOML: {exc} — see https://toml.io for the syntax") from None
    except (ValueError, RecursionError) as exc:  # a 5000-digit integer, arrays nested 1000 deep
        raise fail(f"not a usable TOML file: {exc}") from None


def validate_scenario(raw: dict[str, Any], overrides: Sequence[str] = (), *, source: str = "<dict>",
                      scenario_dir: Path | None = None) -> Scenario:
    """Validate a raw scenario table (as tomllib returns it) after applying ``overrides``."""
    try:
        raw = _deep_copy(raw)
    except RecursionError:
        raise ScenarioError(source, [Problem("", "tables nested too deeply to be a scenario")]) from None
    problems: list[Problem] = []
    set_by: dict[str, str] = {}
    for item in overrides:
        problem = _apply_override(raw, item)
        if problem is not None:
            problems.append(problem)
        else:
            set_by[item.split("=", 1)[0].strip()] = item
    if problems:
        raise ScenarioError(source, problems)
    context = {"scenario_dir": scenario_dir or Path.cwd(), "repo_root": REPO_ROOT}
    try:
        return Scenario.model_validate(raw, context=context)
    except ValidationError as exc:
        raise ScenarioError(source, [_problem(err, set_by) for err in exc.errors()]) from None
    except OSError as exc:  # a referenced file found but not readable
        raise ScenarioError(source, [Problem("spacecraft.file", f"cannot read {exc.filename}: {exc.strerror}")]) \
            from None
    except RecursionError:
        raise ScenarioError(source, [Problem("", "tables nested too deeply to be a scenario")]) from None


def _deep_copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v) for v in value]
    return value


def toml_literal(value: Any, *, nonfinite: bool = False) -> str:
    """A Python value as the TOML literal that `--set key=LITERAL` (and a scenario file)
    reads back to the same value: bool, int, float (by repr, so it round-trips), str,
    list, table, date/time, path. ``nonfinite``: write nan and ±inf (TOML has them; the
    loader refuses them, which is what generated bad variants want), else refuse them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            if not nonfinite:
                raise ValueError(f"{value!r} has no TOML literal in a scenario (values are finite)")
            return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)   # a TOML basic string
    if isinstance(value, Path):
        return json.dumps(str(value), ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_literal(v, nonfinite=nonfinite) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_literal(v, nonfinite=nonfinite)}"
                               for k, v in value.items()) + "}"
    if hasattr(value, "isoformat"):
        return value.isoformat()
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as a scenario value")


def _parse_literal(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, ValueError, RecursionError):
        return text


def _apply_override(raw: dict[str, Any], item: str) -> Problem | None:
    if "=" not in item:
        return Problem(item, f"--set {item!r} has no value — write --set path.to.key=value")
    key_path, text = (s.strip() for s in item.split("=", 1))
    keys = key_path.split(".")
    if not all(keys):
        return Problem(key_path, f"--set {item!r}: empty key in the path — write e.g. orbit.altitude_km=400")
    node: Any = Scenario
    for depth, key in enumerate(keys):
        exists, child = _child(node, key)
        if not exists:
            here = ".".join(keys[:depth])
            allowed = _keys_at(node)
            hint = _suggest(key, allowed)
            where = f"in [{here}]" if here else "at the top level"
            fix = (f"did you mean {'.'.join(keys[:depth] + [hint])}?" if hint
                   else f"keys {where}: {', '.join(allowed)}" if allowed else "this value has no sub-keys")
            return Problem(key_path, f"--set {item!r}: no key {key!r} {where} — {fix}")
        node = child
    target: Any = raw
    node = Scenario
    for depth, key in enumerate(keys[:-1]):
        node = _child(node, key)[1]
        if isinstance(target, list):
            index = int(key)
            if index >= len(target):
                return Problem(key_path, f"--set {item!r}: {'.'.join(keys[:depth])} has {len(target)} "
                                         f"item(s), no item {index}")
            target = target[index]
            continue
        if not isinstance(target, dict):
            return Problem(key_path, f"--set {item!r}: {'.'.join(keys[:depth])} is not a table")
        nxt = target.get(key)
        if nxt is None:
            if typing.get_origin(node) is list:
                here = ".".join(keys[:depth + 1])
                return Problem(key_path, f"--set {item!r}: the file has no {here} list — add its items "
                                         f"([[{here}]] tables) in the file, then --set can change them")
            nxt = target[key] = {}
        target = nxt
    last = keys[-1]
    if isinstance(target, list):
        index = int(last)
        if index >= len(target):
            return Problem(key_path, f"--set {item!r}: the list has {len(target)} item(s), no item {index}")
        target[index] = _parse_literal(text)
    elif isinstance(target, dict):
        if text == "":  # "--set orbit.altitude_km=" removes the key (e.g. to switch orbit form)
            target.pop(last, None)
        else:
            target[last] = _parse_literal(text)
    else:
        return Problem(key_path, f"--set {item!r}: {'.'.join(keys[:-1])} is not a table")
    return None
