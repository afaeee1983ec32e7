"""The campaign as asked for: its file or command-line options, checked against the scenario
before any run starts, and the plan of every member (seed, drawn values, overrides).

A campaign is a scenario, a number of runs, a campaign seed, dispersions and optional
expectations. `prepare` loads the scenario, resolves every dispersed key against it
(the scenario schema, the spacecraft spec it names, the sensor parameter sets, the
flight-software gains the bench reads), draws every member's values and loads every
member's scenario through `bench.scenario.load_scenario` and the spacecraft and
sensor builders, so that an unknown key, a sigma below zero, a grid over text or a
value the loader refuses stops the campaign with the key named before the first run.

Member i's seeds come from the campaign seed and i only: run.seed from
`SeedSequence(seed, spawn_key=(i,))` (the i-th child of `SeedSequence(seed).spawn`),
each dispersion's draws from `SeedSequence(seed, spawn_key=(i, 1, crc32(key)))`, so
the worker that runs a member never matters and adding a dispersion never changes
another one's draws.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import re
import tomllib
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from bench.run.build import GAIN_FIELDS
from bench.scenario import toml_literal as scenario_toml_literal
from bench.campaign.dispersions import (
    Dispersion,
    DispersionError,
    check_nominal,
    draw,
    grid_values,
    parse_table,
    parse_text,
)

LOG_LEVELS = ("none", "summary", "full")
DEFAULT_RECYCLE_AFTER = 50

# fsw.gains keys the bench passes to the flight software, and the configuration field
# each one becomes (bench.run.build.GAIN_FIELDS): a gain not in it is refused
FSW_GAINS = {key: field for key, (field, _) in GAIN_FIELDS.items()}

_EXPECT_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|>=|<|>|==)\s*([-+0-9.eE]+|nan|inf)\s*"
                        r"(?:in\s+([0-9.]+)\s*%\s*(?:of\s+runs)?)?\s*$")


class CampaignError(ValueError):
    """A campaign that cannot start; the message names the key (or option) and the fix."""


@dataclass(frozen=True)
class Expectation:
    metric: str
    op: str
    value: float
    fraction: float = 1.0  # of all runs (a failed run or a NaN metric does not meet it)

    def describe(self) -> str:
        return f"{self.metric} {self.op} {self.value:g} in {self.fraction * 100:g} % of runs"

    def holds(self, x: float) -> bool:
        if x is None or not math.isfinite(x):
            return False
        return {"<": x < self.value, "<=": x <= self.value, ">": x > self.value, ">=": x >= self.value,
                "==": x == self.value}[self.op]


def parse_expectation(item: str | dict) -> Expectation:
    if isinstance(item, dict):
        unknown = set(item) - {"metric", "op", "value", "fraction"}
        if unknown or not {"metric", "op", "value"} <= set(item):
            raise CampaignError(f"[[expect]] {item!r}: give metric, op, value and optionally fraction (0..1)")
        if item["op"] not in ("<", "<=", ">", ">=", "=="):
            raise CampaignError(f"[[expect]] {item['metric']}: op {item['op']!r} is not one of < <= > >= ==")
        frac = item.get("fraction", 1.0)
        exp = Expectation(str(item["metric"]), item["op"], float(item["value"]), float(frac))
    else:
        m = _EXPECT_RE.match(item)
        if not m:
            raise CampaignError(f"--expect {item!r}: write METRIC OP VALUE [in P %], e.g. "
                                "'pointing_error_rms_deg < 1 in 99 %'")
        exp = Expectation(m[1], m[2], float(m[3]), float(m[4]) / 100.0 if m[4] else 1.0)
    if not 0.0 < exp.fraction <= 1.0:
        raise CampaignError(f"expectation on {exp.metric}: the fraction of runs must be in (0, 100] %")
    return exp


@dataclass
class CampaignSpec:
    """What the user asked for (file and command line merged); `to_dict` is the manifest's copy."""

    scenario: Path
    out_dir: Path
    runs: int = 1                 # per grid point
    seed: int = 0
    dispersions: list[Dispersion] = field(default_factory=list)
    sets: list[str] = field(default_factory=list)  # fixed --set overrides of every member
    mode: str | None = None
    duration_s: float | None = None
    logs: str = "summary"
    workers: int | None = None
    scheduler: str | None = None
    recycle_after: int = DEFAULT_RECYCLE_AFTER
    expectations: list[Expectation] = field(default_factory=list)
    name: str = "campaign"
    # metrics the report's summary tables show first (with the expectations' metrics)
    metrics: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"name": self.name, "scenario": str(self.scenario), "runs": self.runs, "seed": self.seed,
                "vary": [d.to_dict() for d in self.dispersions], "set": list(self.sets), "mode": self.mode,
                "duration_s": self.duration_s, "logs": self.logs, "recycle_after": self.recycle_after,
                "expect": [e.__dict__ for e in self.expectations], "metrics": list(self.metrics)}

    @classmethod
    def from_dict(cls, data: dict, out_dir: Path) -> CampaignSpec:
        """The spec back from a manifest (paths as recorded)."""
        return cls(scenario=Path(data["scenario"]), out_dir=Path(out_dir), runs=int(data["runs"]),
                   seed=int(data["seed"]), dispersions=[parse_table(dict(t)) for t in data["vary"]],
                   sets=list(data["set"]), mode=data["mode"], duration_s=data["duration_s"], logs=data["logs"],
                   recycle_after=int(data["recycle_after"]),
                   expectations=[Expectation(**e) for e in data["expect"]], name=data["name"],
                   metrics=list(data.get("metrics", [])))


# ------------------------------------------------------------------------------ reading

_FILE_KEYS = {"name", "scenario", "runs", "seed", "set", "mode", "duration_s", "logs", "workers", "scheduler",
              "recycle_after", "metrics"}


def read_campaign_file(path: Path) -> dict:
    """A campaign file: [campaign] (scenario relative to the file), [[vary]], [[expect]]."""
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise CampaignError(f"campaign {path}: not valid TOML: {err}") from None
    unknown = set(raw) - {"campaign", "vary", "expect"}
    if unknown:
        raise CampaignError(f"campaign {path}: unknown table(s) {', '.join(sorted(unknown))} — "
                            "a campaign file has [campaign], [[vary]] and [[expect]]")
    camp = dict(raw.get("campaign", {}))
    bad = set(camp) - _FILE_KEYS
    if bad:
        close = {k: difflib.get_close_matches(k, sorted(_FILE_KEYS), n=1) for k in bad}
        hints = "; ".join(f"{k}" + (f" (did you mean {c[0]}?)" if c else "") for k, c in close.items())
        raise CampaignError(f"campaign {path}: unknown key(s) in [campaign]: {hints}")
    if "scenario" not in camp:
        raise CampaignError(f"campaign {path}: [campaign] needs scenario = \"path/to/scenario.toml\"")
    scen = Path(camp["scenario"])
    if not scen.is_absolute():
        beside = path.resolve().parent / scen
        scen = beside if beside.is_file() else scen
    camp["scenario"] = scen
    camp["vary"] = list(raw.get("vary", []))
    camp["expect"] = list(raw.get("expect", []))
    return camp


def is_campaign_file(path: Path) -> bool:
    try:
        return "campaign" in tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return False


def build_spec(target: Path, *, out: str | None, runs: int | None = None, seed: int | None = None,
               vary: Sequence[str] = (), sets: Sequence[str] = (), expect: Sequence[str] = (),
               mode: str | None = None, duration_s: float | None = None, logs: str | None = None,
               workers: int | None = None, scheduler: str | None = None,
               recycle_after: int | None = None) -> CampaignSpec:
    """A campaign from a scenario plus options, or a campaign file plus options (options win;
    --vary and --expect add to the file's)."""
    target = Path(target)
    if not target.is_file():
        raise CampaignError(f"{target}: file not found — give a scenario TOML or a campaign TOML")
    f: dict = read_campaign_file(target) if is_campaign_file(target) else {"scenario": target}
    try:
        dispersions = [parse_table(dict(t)) for t in f.get("vary", [])] + [parse_text(v) for v in vary]
    except DispersionError as err:
        raise CampaignError(str(err)) from None
    expectations = [parse_expectation(e) for e in f.get("expect", [])] + [parse_expectation(e) for e in expect]
    if out is None:
        raise CampaignError("--out: give the campaign's output directory, e.g. --out campaigns/alpha")

    def pick(value, key, default):
        return value if value is not None else f.get(key, default)

    spec = CampaignSpec(
        scenario=Path(f["scenario"]).resolve(), out_dir=Path(out), runs=pick(runs, "runs", 1), seed=pick(seed, "seed", 0),
        dispersions=dispersions, sets=list(f.get("set", [])) + list(sets), mode=pick(mode, "mode", None),
        duration_s=pick(duration_s, "duration_s", None), logs=pick(logs, "logs", "summary"),
        workers=pick(workers, "workers", None), scheduler=pick(scheduler, "scheduler", None),
        recycle_after=pick(recycle_after, "recycle_after", DEFAULT_RECYCLE_AFTER), expectations=expectations,
        name=f.get("name", target.stem), metrics=list(f.get("metrics", [])))
    _check_options(spec)
    return spec


def _check_options(spec: CampaignSpec) -> None:
    def integer(name, value, low):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise CampaignError(f"{name}: expected an integer >= {low}, got {value!r}")

    if not all(isinstance(m, str) and m for m in spec.metrics):
        raise CampaignError(f"metrics: expected a list of metric names, got {spec.metrics!r}")
    integer("--runs", spec.runs, 1)
    integer("--seed", spec.seed, 0)
    integer("--recycle-after", spec.recycle_after, 1)
    if spec.workers is not None:
        integer("--workers", spec.workers, 1)
    if spec.logs not in LOG_LEVELS:
        raise CampaignError(f"--logs: {spec.logs!r} is not one of {', '.join(LOG_LEVELS)}")
    if spec.mode is not None and spec.mode not in ("hil", "inprocess", "direct"):
        raise CampaignError(f"--mode: {spec.mode!r} is not one of hil, inprocess, direct")
    if spec.duration_s is not None and not (isinstance(spec.duration_s, (int, float)) and spec.duration_s > 0):
        raise CampaignError(f"--duration: must be > 0 s, got {spec.duration_s!r}")
    if spec.scheduler is not None and not re.match(r"^(tcp|tls|inproc|ws|wss)://", str(spec.scheduler)):
        raise CampaignError(f"--scheduler: {spec.scheduler!r} is not a Dask scheduler address — "
                            "expected e.g. tcp://10.0.0.5:8786")
    seen = set()
    for d in spec.dispersions:
        if d.key in seen:
            raise CampaignError(f"{d.key}: dispersed twice — keep one dispersion per key")
        seen.add(d.key)
        if d.key == "run.seed":
            raise CampaignError("run.seed: each member's seed comes from the campaign seed and its index "
                                "(--seed sets the campaign seed); it is not dispersed")
        if d.key.startswith("output."):
            raise CampaignError(f"{d.key}: output settings are the campaign's (--logs), not dispersed")


# ------------------------------------------------------------------------------ seeds

def run_seed(campaign_seed: int, index: int) -> int:
    """run.seed of member `index`: the first word of SeedSequence(campaign_seed).spawn(...)[index]."""
    return int(np.random.SeedSequence(campaign_seed, spawn_key=(index,)).generate_state(1, np.uint32)[0])


def draw_rng(campaign_seed: int, index: int, key: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(campaign_seed, spawn_key=(index, 1, zlib.crc32(key.encode()))))


# ------------------------------------------------------------------------------ keys

def toml_literal(value: Any) -> str:
    """A sampled value as the TOML literal `--set` reads back to the same value
    (bench.scenario.toml_literal), or a CampaignError saying why it cannot be one."""
    if value is None:
        raise CampaignError("a value of None cannot be written to a scenario")
    try:
        return scenario_toml_literal(value)
    except (TypeError, ValueError) as err:
        raise CampaignError(f"cannot write {value!r} ({type(value).__name__}) to a scenario: {err}") from None


def _walk(data: Any, parts: Sequence[str]) -> Any:
    for p in parts:
        if isinstance(data, list) and p.isdigit() and int(p) < len(data):
            data = data[int(p)]
        elif isinstance(data, dict) and p in data:
            data = data[p]
        else:
            raise KeyError(p)
    return data


def _set_path(data: Any, parts: Sequence[str], value: Any) -> None:
    for p in parts[:-1]:
        data = data[int(p)] if isinstance(data, list) else data[p]
    last = parts[-1]
    if isinstance(data, list):
        data[int(last)] = value
    else:
        data[last] = value


class KeyResolver:
    """Nominal values of dispersed keys in one loaded scenario, and the `--set` overrides
    that give a member its values."""

    def __init__(self, scn):
        from bench.run.build import build_sensors, fsw_config, knowledge_of, spacecraft_of
        self.scn = scn
        self.tree = scn.to_dict()
        self.spacecraft = spacecraft_of(scn).model_dump(mode="json")
        self.cfg = fsw_config(scn, spacecraft_of(scn), build_sensors(scn, spacecraft_of(scn)))
        # the flight software's knowledge of the campaign's scenario: every member flies
        # with it (a truth dispersion leaves it alone) unless the key itself is dispersed
        self.knowledge = knowledge_of(scn, spacecraft_of(scn))

    def nominal(self, key: str) -> Any:
        parts = key.split(".")
        if parts[:2] == ["spacecraft", "overrides"] and len(parts) > 2:
            try:
                return _walk(self.spacecraft, parts[2:])
            except KeyError:
                raise CampaignError(self._unknown(key, self.spacecraft, parts[2:], "the spacecraft spec "
                                                  f"({Path(self.scn.spacecraft.file).name})", "spacecraft.overrides."))
        if parts[0] == "sensors" and len(parts) == 4 and parts[2] == "overrides":
            from sensors.params import resolve_params
            dev = self.scn.sensors.devices().get(parts[1])
            if dev is None:
                raise CampaignError(f"{key}: unknown key — sensors are {', '.join(self.scn.sensors.devices())}")
            try:
                return resolve_params(parts[1], dev.params, dev.overrides or None).get(parts[3])
            except (KeyError, ValueError) as err:
                raise CampaignError(f"{key}: {err}") from None
        if parts[:2] == ["fsw", "knowledge"]:
            if len(parts) != 3 or parts[2] not in self.knowledge:
                close = difflib.get_close_matches(parts[-1], list(self.knowledge), n=1, cutoff=0.5)
                hint = f" — did you mean fsw.knowledge.{close[0]}?" if close else (
                    f" — keys there: {', '.join(self.knowledge)}")
                raise CampaignError(f"{key}: unknown key, not in the flight software's knowledge{hint}")
            return self.knowledge[parts[2]]
        if parts[:2] == ["fsw", "gains"]:
            gain = ".".join(parts[2:])
            if gain not in FSW_GAINS:
                raise CampaignError(f"{key}: unknown key — the flight software reads the gains "
                                    f"{', '.join('fsw.gains.' + g for g in FSW_GAINS)}")
            return getattr(self.cfg, FSW_GAINS[gain])
        try:
            return _walk(self.tree, parts)
        except KeyError:
            raise CampaignError(self._unknown(key, self.tree, parts, "the scenario", "")) from None

    @staticmethod
    def _unknown(key: str, tree: Any, parts: Sequence[str], where: str, prefix: str) -> str:
        node, good = tree, []
        for p in parts:
            try:
                node = _walk(node, [p])
                good.append(p)
            except KeyError:
                break
        here = ".".join(good)
        options = [str(k) for k in node] if isinstance(node, dict) else (
            [str(i) for i in range(len(node))] if isinstance(node, list) else [])
        missing = parts[len(good)] if len(good) < len(parts) else parts[-1]
        close = difflib.get_close_matches(missing, options, n=1, cutoff=0.5)
        hint = (f" — did you mean {prefix}{'.'.join(good + [close[0]])}?" if close else
                f" — keys there: {', '.join(options)}" if options else "")
        return f"{key}: unknown key, not in {where}{' under ' + prefix + here if here else ''}{hint}"

    def overrides(self, values: dict[str, Any]) -> list[str]:
        """`--set` strings giving a member its values, after the pins of the campaign
        scenario's knowledge (every `fsw.knowledge` key not dispersed: the truth's
        dispersions never reach what the flight software is told). A spacecraft key inside a list
        (spacecraft.overrides.thrusters.0.direction) rewrites the whole list, since the
        spec's overrides merge tables, not lists."""
        out = [f"fsw.knowledge.{k}={toml_literal(v)}" for k, v in self.knowledge.items()
               if f"fsw.knowledge.{k}" not in values]
        lists: dict = {}
        for key, value in values.items():
            parts = key.split(".")
            if parts[:2] == ["spacecraft", "overrides"] and any(p.isdigit() for p in parts[2:]):
                top = parts[2]
                lists.setdefault(top, json.loads(json.dumps(self.spacecraft[top])))
                _set_path(lists[top], parts[3:], value)
            else:
                out.append(f"{key}={toml_literal(value)}")
        out += [f"spacecraft.overrides.{top}={toml_literal(v)}" for top, v in lists.items()]
        return out


# ------------------------------------------------------------------------------ the plan

@dataclass(frozen=True)
class Member:
    index: int
    run_seed: int
    cell: int                     # grid point (0 without grids)
    values: dict[str, Any]        # drawn or swept value of every dispersed key
    overrides: tuple[str, ...]    # what load_scenario is given on top of the campaign's --set


@dataclass
class Plan:
    spec: CampaignSpec
    members: list[Member]
    nominal: dict[str, Any]
    grid_keys: list[str]
    scenario_hash: str

    @property
    def campaign_hash(self) -> str:
        """What determines the table: the spec (not where it is written, nor on how many workers)
        and the scenario with its files."""
        data = self.spec.to_dict()
        data.pop("logs")
        data.pop("recycle_after")
        data.pop("expect")
        data.pop("metrics")
        data["scenario"] = self.scenario_hash
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def load_base(spec: CampaignSpec):
    from bench.scenario import ScenarioError, load_scenario
    try:
        return load_scenario(spec.scenario, list(spec.sets))
    except (ScenarioError, OSError) as err:
        raise CampaignError(str(err)) from None


def member_of(spec: CampaignSpec, resolver: KeyResolver, nominal: dict, index: int) -> Member:
    grids = [d for d in spec.dispersions if d.kind == "grid"]
    cells = list(itertools.product(*[grid_values(d) for d in grids])) or [()]
    cell = index // spec.runs
    values: dict[str, Any] = {}
    for d in spec.dispersions:
        if d.kind == "grid":
            values[d.key] = cells[cell][grids.index(d)]
        else:
            try:
                values[d.key] = draw(d, nominal[d.key], draw_rng(spec.seed, index, d.key))
            except DispersionError as err:
                raise CampaignError(str(err)) from None
    seed = run_seed(spec.seed, index)
    return Member(index, seed, cell, values, tuple(resolver.overrides(values)) + (f"run.seed={seed}",))


def n_members(spec: CampaignSpec) -> int:
    return math.prod(len(grid_values(d)) for d in spec.dispersions if d.kind == "grid") * spec.runs


def prepare(spec: CampaignSpec, *, check_members: bool = True) -> Plan:
    """Resolve, draw and check everything; raise CampaignError naming the key before any run."""
    base = load_base(spec)
    from plant.spacecraft import SpecError
    try:
        resolver = KeyResolver(base)
    except (SpecError, ValueError, KeyError) as err:
        raise CampaignError(f"{spec.scenario}: {err}") from None
    nominal = {}
    for d in spec.dispersions:
        nominal[d.key] = resolver.nominal(d.key)
        try:
            check_nominal(d, nominal[d.key])
        except DispersionError as err:
            raise CampaignError(str(err)) from None
    members = [member_of(spec, resolver, nominal, i) for i in range(n_members(spec))]
    if check_members:
        for m in members:
            check_member(spec, m)
    return Plan(spec, members, nominal, [d.key for d in spec.dispersions if d.kind == "grid"],
                base.scenario_hash())


def member_scenario(spec: CampaignSpec, member: Member):
    from bench.scenario import load_scenario
    return load_scenario(spec.scenario, list(spec.sets) + list(member.overrides))


def check_member(spec: CampaignSpec, member: Member) -> None:
    """Load and build (spacecraft, sensors) one member's scenario; a refusal names the key."""
    from bench.run.build import build_sensors, spacecraft_of
    from bench.scenario import ScenarioError
    from plant.spacecraft import SpecError
    keys = ", ".join(member.values) or "no dispersed key"
    try:
        scn = member_scenario(spec, member)
        sc = spacecraft_of(scn)
        build_sensors(scn, sc)
    except ScenarioError as err:
        lines = "; ".join(str(p) for p in err.problems)
        raise CampaignError(f"run {member.index} ({_values_text(member)}): the scenario loader refuses it: "
                            f"{lines}") from None
    except SpecError as err:
        raise CampaignError(f"run {member.index} ({_values_text(member)}): the spacecraft spec refuses it "
                            f"({keys}): {err}") from None
    except (ValueError, KeyError) as err:
        raise CampaignError(f"run {member.index} ({_values_text(member)}): the sensors refuse it ({keys}): "
                            f"{err}") from None


def _values_text(member: Member) -> str:
    text = ", ".join(f"{k}={v!r}" for k, v in member.values.items())
    return text if len(text) < 300 else text[:300] + "..."
