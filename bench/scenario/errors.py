"""Scenario errors: `Problem` (one key path, what is wrong, what is expected),
`ScenarioError` (every problem of one scenario at once), and the translation of
pydantic's error records into those messages, in the project's wording
(`key.path: problem — expected ...`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from bench.scenario.schema_walk import _child, _keys_at, _suggest

# Unit suffixes used in key names, for the wording of type errors.
_UNIT_WORDS = {
    "_s": "seconds", "_km": "km", "_m": "m", "_deg": "degrees", "_degps": "deg/s",
    "_hz": "Hz", "_N": "newtons", "_kg": "kg", "_mps": "m/s", "_sfu": "solar flux units",
    "_frac": "fraction of 1", "_ticks": "ticks", "_m2ps2": "m^2/s^2", "_Nm": "N m",
}



@dataclass(frozen=True)
class Problem:
    path: str      # dotted key path, list items by index: "fsw.burns.0.duration_s"
    message: str   # what is wrong — what is expected

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class ScenarioError(ValueError):
    """A scenario that cannot run, with every problem found (``.problems``)."""

    def __init__(self, source: str, problems: Sequence[Problem]):
        self.source = source
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        count = f"{len(self.problems)} problem" + ("s" if len(self.problems) != 1 else "")
        super().__init__(f"scenario {source}: {count}\n{lines}")



_VECTOR_KEYS = ("r_eci_m", "v_eci_mps", "w_body_degps", "pointing_error_rsw_deg", "q_ib")


def _describe_input(value: Any) -> str:
    kind = {str: "text", bool: "a boolean", int: "an integer", float: "a number",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    shown = _shown(value)
    return shown if shown.startswith("an integer of about") else f"{kind} {shown}"


def _shown(value: Any) -> str:
    """The value as the user wrote it, cut to a readable length."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"  # str() stops at 4300
    try:
        text = repr(value)
    except ValueError:  # a list holding an integer past Python's 4300-digit conversion limit
        return "(a value too long to show)"
    if isinstance(value, (dict, list)) and len(text) >= 60:
        return "..."
    return text if len(text) <= 80 else text[:77] + "..."


def _unit_of(key: str) -> str:
    for suffix, word in sorted(_UNIT_WORDS.items(), key=lambda kv: -len(kv[0])):
        if key.endswith(suffix):
            return f" in {word}"
    return ""


def _problem(err: Any, set_by: dict[str, str]) -> Problem:
    """Turn one pydantic error into a Problem naming the key path and the fix."""
    from bench.scenario.model import Scenario

    loc = [str(p) for p in err["loc"]]
    kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    key = loc[-1] if loc else ""
    # an item of a vector ("w_body_degps.0") takes the unit of its key
    unit = _unit_of(next((part for part in reversed(loc) if not part.isdigit()), ""))
    if kind == "scenario_rule":
        extra = ctx.get("key")
        if extra:
            # a cross-section rule names its key from the top ("sensors.gps.rate_hz")
            loc = extra.split(".") if "." in extra else loc + [extra]
        message = ctx["message"]
    elif kind == "extra_forbidden":
        node: Any = Scenario
        for part in loc[:-1]:
            node = _child(node, part)[1]
        allowed = _keys_at(node)
        hint = _suggest(key, allowed)
        message = (f"unknown key — did you mean {hint}?" if hint
                   else f"unknown key — allowed here: {', '.join(allowed)}")
        if hint and hint.rsplit("_", 1)[0] == key.rsplit("_", 1)[0] and _unit_of(hint):
            message += f" (the unit is part of the name: {hint} takes its value{_unit_of(hint)})"
    elif kind == "missing":
        message = f"required key is missing — add {key} = ...{unit and ' (' + unit.strip() + ')'}"
        if len(loc) == 1 and key in Scenario.model_fields:
            message = f"required table [{key}] is missing — add it"
    elif kind in ("float_type", "int_type", "bool_type", "string_type", "list_type", "dict_type",
                  "model_type", "int_from_float"):
        expected = {"float_type": f"a number{unit}", "int_type": "an integer", "int_from_float": "an integer",
                    "bool_type": "true or false", "string_type": "a quoted string",
                    "list_type": "a list [..]", "dict_type": "a table", "model_type": "a table"}[kind]
        if key == "utc":
            expected = 'an ISO 8601 date-time string such as "2025-03-20T12:00:00Z"'
        message = f"expected {expected}, got {_describe_input(value)}"
    elif kind == "finite_number":
        message = f"{_shown(value)} is not a finite number — expected a finite number{unit}"
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = float(next(iter(ctx.values())))
        message = f"{_shown(value)} is out of range — expected a value {op} {bound:g}{unit}"
    elif kind == "literal_error":
        message = f"{_shown(value)} is not allowed — expected one of {ctx.get('expected')}"
    elif kind in ("too_short", "too_long"):
        wanted = {"q_ib": "4 numbers [w, x, y, z]"}.get(key, "3 numbers [x, y, z]") if key in _VECTOR_KEYS \
            else (f"at least {ctx.get('min_length')} item(s)" if kind == "too_short"
                  else f"at most {ctx.get('max_length')} item(s)")
        message = f"expected {wanted}, got {ctx.get('actual_length')}"
    elif kind in ("string_too_short", "string_too_long"):
        message = (f"{_shown(value)} is empty — expected a non-empty string" if kind == "string_too_short"
                   else f"{_shown(value)} is too long — expected at most {ctx.get('max_length')} characters")
    elif kind == "string_pattern_mismatch":
        message = (f"{_shown(value)} is not allowed — expected letters, digits, _ . - only, starting with a "
                   "letter, digit or _ (the name becomes a folder: runs/<name>)")
    else:
        message = f"{err['msg']} — got {_describe_input(value)}"
    path = ".".join(loc)
    origin = set_by.get(path)
    if origin is not None:
        message += f" (from --set {origin})"
    return Problem(path, message)
