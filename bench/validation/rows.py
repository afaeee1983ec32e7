"""What a validation row and a validation case are: `Figure` (one row of
docs/validation.md: thesis value, tolerance and its reason, what kind of result it is),
`Case` (one run that yields figures) and `CaseResult` (what the run gave), with the
helpers every seed's case list shares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CLI = "cubesat-bench"
# how the validation cases are run from a shell; "cubesat-bench validate" once the
# subcommand (add_parser below) is registered in bench/cli/main.py
VALIDATE_CMD = "cubesat-bench validate"



# ------------------------------------------------------------------------------ figures

# What a row is. Only "reproduced" rows count in the document's headline.
REPRODUCED = "reproduced"    # thesis inputs in, thesis figure out, nothing fitted to that figure
CALIBRATED = "calibrated"    # a bench parameter was fitted to this figure (Figure.calibration says which)
CROSS_CHECK = "cross-check"  # the same physics as another row, flown another way: not a separate result
SENSITIVITY = "sensitivity"  # the bench's answer with one parameter moved (no thesis value)
BEYOND_KIND = "beyond"       # a case the thesis did not fly
KINDS = (REPRODUCED, CALIBRATED, CROSS_CHECK, SENSITIVITY, BEYOND_KIND)


@dataclass(frozen=True)
class Figure:
    """One thesis number and how the bench's is read from a run's metrics.

    `kind` says what the row is (KINDS); a calibrated row names, in `calibration`, the
    parameter fitted and the figure it was fitted to. `tol_reason` says where the
    tolerance comes from. `undefined` (non-empty) says the estimator has no value in
    this configuration (e.g. a denominator that goes to zero): the row prints that
    reason instead of a number, and is not within."""

    label: str                 # what it is, where in the thesis
    metric: str                # key of summary.json "metrics" (unit in the name)
    thesis: float              # in the metric's unit
    tol_rel: float | None = None
    tol_abs: float | None = None
    scale: float = 1.0         # shown value = metric * scale (e.g. kg -> g)
    unit: str = ""             # unit of the shown value
    bound: bool = False        # the thesis gives a bound: within when |bench| <= thesis
    kind: str = REPRODUCED
    calibration: str = ""
    tol_reason: str = ""
    undefined: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Figure {self.label!r}: kind {self.kind!r} is not one of {KINDS}")
        if self.kind == CALIBRATED and not self.calibration:
            raise ValueError(f"Figure {self.label!r}: a calibrated row names the parameter fitted and "
                             "the figure it was fitted to (calibration=...)")
        if self.kind in (REPRODUCED, CALIBRATED, CROSS_CHECK) and not self.undefined and not self.tol_reason:
            raise ValueError(f"Figure {self.label!r}: a thesis row says where its tolerance comes from "
                             "(tol_reason=...)")

    @property
    def counted(self) -> bool:
        """Counted in the headline: a reproduced row (not calibrated, not a cross-check)."""
        return self.kind == REPRODUCED

    def tolerance_text(self) -> str:
        if self.undefined:
            return "—"
        if self.bound:
            return f"≤ {self.thesis * self.scale:g} {self.unit} in magnitude".replace("  ", " ")
        if self.tol_rel is not None:
            return f"±{self.tol_rel * 100:g} % of the thesis value"
        if self.tol_abs is not None:
            return f"±{self.tol_abs * self.scale:g} {self.unit}".rstrip()
        return "—"

    def within(self, value: float) -> bool | None:
        if self.undefined:
            return False
        if not math.isfinite(self.thesis):
            return None
        if not math.isfinite(value):
            return False
        if self.bound:
            return abs(value) <= self.thesis
        if self.tol_rel is not None:
            return abs(value - self.thesis) <= self.tol_rel * abs(self.thesis)
        if self.tol_abs is not None:
            return abs(value - self.thesis) <= self.tol_abs
        return None


# metrics of a phase ended by the flight software: `validate` adds them to the run's
VALIDATE_ONLY_PREFIXES = ("end_energy_", "fsw_end_")


@dataclass(frozen=True)
class Case:
    """One run: a scenario with overrides, and the figures it reproduces."""

    name: str
    seed: str                  # "000", "001", "002"
    scenario: str              # path from the repository root
    figures: tuple[Figure, ...]
    overrides: tuple[str, ...] = ()
    driver: str = "run"        # "run" | "open_loop_burn"
    steady_from_s: float | None = None   # also compute steady-state figures from this sim time on
    raan_burn: bool = False               # also compute seed 001's thrust-determination figures
    mission: bool = False                 # also compute seed 000's end-of-mission figures (mission_figures)
    # the regression tests' fast slice: the same case cut to this much sim time (None: the
    # whole case is fast enough to rerun in `make test`)
    slice_s: float | None = None

    def command(self, out_root: str = "out/validation") -> str:
        # figures only `validate` computes from a run's logs (bench.validation.measures.phase_end_figures)
        derived = any(f.metric.startswith(VALIDATE_ONLY_PREFIXES) for f in self.figures)
        if (self.driver == "run" and self.steady_from_s is None and not self.raan_burn and not self.mission
                and not derived):
            sets = " ".join(f'--set "{o}"' for o in self.overrides)
            return f"{CLI} run {self.scenario} {sets} --out {out_root}/{self.name}".replace("  ", " ")
        return f"{VALIDATE_CMD} --only {self.name} --out {out_root}"


@dataclass
class CaseResult:
    case: Case
    metrics: dict = field(default_factory=dict)
    end_reason: str = ""
    sim_time_s: float = math.nan
    wall_time_s: float = math.nan
    error: str = ""
    commit: str = ""           # the commit it ran on ("+modified": with local changes)
    source_hash: str = ""      # bench.validation.validate.source_hash of the code it ran on
    scenario_hash: str = ""    # the scenario's hash, overrides applied
    case_hash: str = ""        # bench.validation.validate.case_hash: what the case runs
    slice_metrics: dict = field(default_factory=dict)   # metrics of the fast slice (Case.slice_s)


# a thesis bound is its own tolerance
BOUND_TOL = "the thesis states a bound"
# the orbit-fidelity twin of a 6dof file: the same run with the attitude given (velocity-
# aligned plus a fixed rotation, as the theses assume) instead of flown
ORBIT_TWIN = ("run.fidelity=orbit", "attitude.q_ib=", "attitude.w_body_degps=", "attitude.align=velocity")


def beyond(label: str, metric: str, scale: float = 1.0, unit: str = "") -> Figure:
    """A row of a case the thesis did not fly: no thesis value, the bench's figure."""
    return Figure(label, metric, math.nan, scale=scale, unit=unit, kind=BEYOND_KIND)
