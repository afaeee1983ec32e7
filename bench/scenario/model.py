"""`Scenario`: the whole validated scenario, the rules that join two of its tables, its
plain-dict form for summary.json and its hash.
"""

from __future__ import annotations

import hashlib
import json
from datetime import timedelta
from pathlib import Path
from typing import Any

from pydantic import PrivateAttr, model_validator

from bench.scenario.base import _MAGNETIC_MODEL_VALIDITY, _divides_tick, _rule, _Spec
from bench.scenario.faults import FaultEntry, plan_problems
from bench.scenario.fsw import FswSection
from bench.scenario.sections import (
    ActuatorsSection,
    AttitudeSection,
    EnvironmentSection,
    EpochSection,
    OrbitSection,
    OutputSection,
    RunSection,
    SensorsSection,
    SpacecraftSection,
)


def magnetic_window_problem(scn: Scenario, duration_s: float) -> str | None:
    """Why a run of ``duration_s`` from the epoch leaves its geomagnetic model's validity, or None."""
    if scn.environment.magnetic_model == "none":
        return None
    start, end = _MAGNETIC_MODEL_VALIDITY[scn.environment.magnetic_model]
    t0 = scn.epoch.datetime_utc
    t1 = t0 + timedelta(seconds=duration_s)
    if t0 < start or t1 > end:
        return (f"the run ({t0:%Y-%m-%d} to {t1:%Y-%m-%d}) leaves the validity of "
                f"{scn.environment.magnetic_model} ({start:%Y-%m-%d} to {end:%Y-%m-%d}) — move the epoch")
    return None


class Scenario(_Spec):
    """One validated scenario: the frozen spec a run is built from."""

    run: RunSection
    epoch: EpochSection
    orbit: OrbitSection
    attitude: AttitudeSection = AttitudeSection()
    spacecraft: SpacecraftSection
    environment: EnvironmentSection = EnvironmentSection()
    sensors: SensorsSection = SensorsSection()
    actuators: ActuatorsSection = ActuatorsSection()
    fsw: FswSection = FswSection()
    output: OutputSection = OutputSection()
    faults: list[FaultEntry] = []

    _source: Path | None = PrivateAttr(default=None)
    # SHA-256 of each referenced file's content as it was when the scenario was loaded
    _file_digests: dict[str, str] = PrivateAttr(default_factory=dict)

    def model_post_init(self, context: Any, /) -> None:
        for path in (self.spacecraft.file, self.environment.atmosphere_table):
            if path is not None:
                self._file_digests[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()

    @model_validator(mode="after")
    def _cross_section(self) -> Scenario:
        tick_hz = self.run.tick_hz
        for name, device in self.sensors.devices().items():
            if device.rate_hz is not None and not _divides_tick(device.rate_hz, tick_hz):
                raise _rule(f"{device.rate_hz} Hz does not divide run.tick_hz = {tick_hz} Hz — samples "
                            "fall on ticks; choose tick_hz / n", f"sensors.{name}.rate_hz")
        for key in ("truth_rate_hz", "fsw_rate_hz"):
            rate = getattr(self.output, key)
            if not _divides_tick(rate, tick_hz):
                raise _rule(f"{rate} Hz does not divide run.tick_hz = {tick_hz} Hz — logs are written "
                            "on ticks; choose tick_hz / n", f"output.{key}")
        for n, burn in enumerate(self.fsw.burns):
            if burn.start_s is not None and burn.start_s >= self.run.duration_s:
                raise _rule(f"burn starts at {burn.start_s} s, after the run ends "
                            f"(run.duration_s = {self.run.duration_s} s)", f"fsw.burns.{n}.start_s")
        for key, message in plan_problems(self)[:1]:
            raise _rule(message, key)
        if self.environment.magnetic_model == "none":
            if self.sensors.devices()["mag"].enabled:
                raise _rule("a magnetometer needs a field — set environment.magnetic_model = \"WMM2025\" "
                            "or [sensors.mag] enabled = false", "environment.magnetic_model")
            return self
        problem = magnetic_window_problem(self, self.run.duration_s)
        if problem is not None:
            raise _rule(problem, "epoch.utc")
        return self

    @property
    def source(self) -> Path | None:
        """The scenario file this was loaded from (None when built from a dict)."""
        return self._source

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict of every value (defaults filled in), for summary.json."""
        return self.model_dump(mode="json")

    def scenario_hash(self) -> str:
        """Stable SHA-256 of what determines a run.

        Canonical JSON of every value with defaults filled in (so two files that mean the
        same run hash the same), referenced files replaced by the SHA-256 of their content
        as read at load time (so the hash is the same on every machine and changes when
        the spacecraft file does), and ``output.dir`` left out (where a run is written does not change it).
        """
        data = self.to_dict()
        data["output"].pop("dir", None)
        if not data["faults"]:
            del data["faults"]   # a scenario without faults hashes as it did before the plan existed
        if not self.fsw.knowledge.given():
            # an empty [fsw.knowledge] is the spacecraft's nominal values: the run of a
            # scenario written before the table existed, hashed as it was
            data["fsw"].pop("knowledge")
        data["spacecraft"]["file"] = self._file_digests[self.spacecraft.file]
        if self.environment.atmosphere_table is not None:
            data["environment"]["atmosphere_table"] = self._file_digests[self.environment.atmosphere_table]
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(canonical.encode()).hexdigest()
