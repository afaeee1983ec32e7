"""The cycle guard and the book every stage writes to: counters, events, failures.

Each stage of the cycle runs through `Guard.run`, so that nothing it meets ends the
flight software. A stage that owns estimator or output state names the part it
produces (`Estimation` owns "ekf" and "att", `Control` owns "outputs"); the guard
snapshots that part before the stage, checks it is finite afterwards, and on an
exception or a non-finite result puts it back (the previous estimate kept, or zero
commands), counts the failure (`estimator_faults` for numerical failures,
`software_errors` for anything else, whose traceback is kept in `last_error`), writes
the first of each kind and every tenfold after to the events, and, when a failure
lasts (an estimator faulted FAULTS_TO_RESET cycles running, or any output failure),
starts the estimator again from its sensors and sends the spacecraft safe.
"""

from __future__ import annotations

import math
import traceback
from collections import Counter
from typing import Callable

# consecutive faulted cycles after which an estimator is started again from its sensors
FAULTS_TO_RESET = 10
COUNTERS = ("frames", "stale", "invalid", "gps_fixes", "gps_updates", "cycles", "commands", "commands_rejected",
            "param_sets", "burns", "burns_aborted", "frames_rejected", "estimator_faults", "software_errors",
            "nonfinite_state", "fdir_isolations", "fdir_gate_refused", "fdir_wheels_failed")


class Ledger:
    """What the stages count and report: counters by name, timed event texts, and the
    time of the cycle being run (the time every count and event of it carries)."""

    __slots__ = ("counters", "events", "t_s")

    def __init__(self):
        self.counters = {k: 0 for k in COUNTERS}
        self.events: list[tuple[float, str]] = []
        self.t_s = 0.0

    def event(self, t_s: float, text: str) -> None:
        self.events.append((t_s, text))

    def tenfold(self, n: int) -> bool:
        """True for the first occurrence and every tenfold after (1, 10, 100, …)."""
        return n == 10 ** (len(str(n)) - 1)


class Guard:
    """Runs stages guarded; owns the failure book (`faults`, `last_fault_t`, `last_error`).

    `go_safe(t_s, why)` is what a lasting failure does (abort a burn, enter safe mode):
    the mode stage's business, handed in by the cycle that composes the stages."""

    __slots__ = ("ledger", "faults", "fault_run", "last_fault_t", "last_error", "go_safe")

    def __init__(self, ledger: Ledger, go_safe: Callable[[float, str], None]):
        self.ledger = ledger
        # (stage, kind) -> count of guarded failures; consecutive faulted cycles per stage
        self.faults: Counter = Counter()
        self.fault_run: dict[str, int] = {}
        self.last_fault_t = -math.inf
        self.last_error: str | None = None   # the traceback of the last software error
        self.go_safe = go_safe

    def run(self, stage: str, owner, part: str | None, fn, *args):
        """Run `fn(*args)` as stage `stage`; `owner.snapshot/finite/restore(part)` for
        the state it produces (`owner` None: it produces no guarded state). Returns
        what `fn` returned, or None after a failure."""
        before = owner.snapshot(part) if owner is not None else None
        try:
            out = fn(*args)
        except Exception as err:  # noqa: BLE001 - counted and logged in fault, never swallowed
            self.fault(stage, owner, part, before, err)
            return None
        if owner is not None and not owner.finite(part):
            self.fault(stage, owner, part, before, None)
            return None
        if self.fault_run.get(stage):
            self.fault_run[stage] = 0
        return out

    def fault(self, stage: str, owner, part: str | None, before, err: Exception | None) -> None:
        """Book one failed stage: restore, count, log, and escalate a lasting failure."""
        book = self.ledger
        counters = book.counters
        t_s = book.t_s
        if owner is not None:
            owner.restore(part, before)
        self.last_fault_t = t_s
        if err is None:
            kind = "nonfinite_state"
            counters["nonfinite_state"] += 1
            counters["estimator_faults"] += 1
        elif isinstance(err, (ArithmeticError, ValueError)):   # LinAlgError is a ValueError
            kind = type(err).__name__
            counters["estimator_faults"] += 1
        else:
            # not a property of the input: a defect of the flight code, kept visible
            kind = type(err).__name__
            counters["software_errors"] += 1
            self.last_error = "".join(traceback.format_exception(err))
        self.faults[(stage, kind)] += 1
        n = self.faults[(stage, kind)]
        if book.tenfold(n):
            where = ""
            if err is not None and err.__traceback__ is not None:
                last = traceback.extract_tb(err.__traceback__)[-1]
                where = f" at {last.name}:{last.lineno}"
            book.event(t_s, f"{stage} failed x{n}: {kind}{where}")
        run = self.fault_run[stage] = self.fault_run.get(stage, 0) + 1
        estimator = part in ("ekf", "att")
        if part == "outputs" or (estimator and run >= FAULTS_TO_RESET):
            if estimator:
                owner.reset(part)   # started again from the sensors
                self.fault_run[stage] = 0
                book.event(t_s, f"{stage}: estimator restarted after {run} failed cycles")
            self.go_safe(t_s, f"{stage} failed")

    def troubled(self, t_s: float, timeout_s: float) -> bool:
        """A guarded stage failed within timeout_s."""
        return t_s - self.last_fault_t < timeout_s
