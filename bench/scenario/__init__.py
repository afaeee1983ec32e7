"""Scenario files: the TOML schema of a run, its validation, and command-line overrides.

This package owns what a scenario file may say and how it is checked before anything
starts. A scenario is read with ``tomllib`` (UTF-8), the CLI's ``--set
path.to.key=value`` overrides are applied to the raw table, and the result is
validated by frozen pydantic models (``extra="forbid"`` everywhere, strict types: a
string is never silently turned into a number; finite values only: NaN and inf are
refused). Every problem found is reported at once in a :class:`ScenarioError`, one
line per problem, naming the key path (``orbit.inclination_deg``) and saying what is
expected; unknown keys get a "did you mean" hint, which catches wrong unit suffixes
(``altitude_m`` for ``altitude_km``). Units live in key names and values are stored
exactly as written (km stays km); conversion to SI happens in the few derived helpers
(:meth:`OrbitSection.elements`) or in the plant. Loading checks the scenario file and
that the files it references exist; :func:`check_parts` then builds what the file
names from those files (spacecraft spec with its overrides, sensor emulators), so a
run refuses a bad part before any process starts.

Modules: ``base`` (strict base model, limits, constants), ``sections`` (the tables),
``fsw`` (the [fsw] table, with the flight software's knowledge of the vehicle), ``model`` (`Scenario` and its cross-table rules),
``errors`` (messages), ``schema_walk`` (key paths and hints), ``loading`` (file and
overrides), ``parts`` (the referenced parts).
"""

from bench.scenario.base import (
    MAX_BODY_RATE_DEGPS,
    MAX_DURATION_S,
    MAX_REALTIME_FACTOR,
    MIN_ALTITUDE_KM,
    MU_EARTH_M3PS2,
    R_EARTH_EQ_KM,
    REPO_ROOT,
    n_ticks_of,
)
from bench.scenario.errors import Problem, ScenarioError
from bench.scenario.fsw import (
    Burn,
    FswSection,
    Knowledge,
    TargetOrbit,
    fsw_command_problem,
    inertia_problem,
    mavlink_url_problem,
)
from bench.scenario.loading import load_scenario, toml_literal, validate_scenario
from bench.scenario.model import Scenario
from bench.scenario.parts import check_parts
from bench.scenario.schema_walk import schema_key_paths
from bench.scenario.sections import (
    ActuatorSet,
    ActuatorsSection,
    AttitudeSection,
    EnvironmentSection,
    EpochSection,
    KeplerianElements,
    OrbitSection,
    OutputSection,
    RunSection,
    SensorDevice,
    SensorsSection,
    SpacecraftSection,
    ThrusterSet,
    transport_problem,
)

__all__ = [
    "MAX_BODY_RATE_DEGPS", "MAX_DURATION_S", "MAX_REALTIME_FACTOR", "MIN_ALTITUDE_KM", "MU_EARTH_M3PS2",
    "R_EARTH_EQ_KM", "REPO_ROOT",
    "ActuatorSet", "ActuatorsSection", "AttitudeSection", "Burn", "EnvironmentSection", "EpochSection",
    "FswSection", "KeplerianElements", "Knowledge", "OrbitSection", "OutputSection", "Problem", "RunSection", "Scenario",
    "ScenarioError", "SensorDevice", "SensorsSection", "SpacecraftSection", "TargetOrbit", "ThrusterSet",
    "check_parts", "fsw_command_problem", "inertia_problem", "load_scenario", "mavlink_url_problem", "n_ticks_of",
    "schema_key_paths", "toml_literal", "transport_problem", "validate_scenario",
]
