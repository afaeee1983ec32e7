"""The validation cases: every seed's reproduced figures and the beyond-the-thesis
cases, in the order docs/validation.md shows them, and the figures not run yet.

`CASES` is assembled from the per-seed lists (bench/validation/cases_seed000.py,
cases_seed001.py, cases_seed002.py); `PENDING` holds the figures with no case yet and
the reason. The row and case types live in bench/validation/rows.py and are re-exported
here, where the runner, the document and the tests read them.
"""

from __future__ import annotations

from bench.validation.cases_seed000 import (SEED000_6DOF, SEED000_BEYOND, SEED000_CASES, SEED000_FILTERS,
                                            SEED000_ORBIT1, SEED000_ORBIT_TWIN, add_attitude_cost,
                                            attitude_loop_cost)
from bench.validation.cases_seed001 import (_T61, _T62, SEED001_ELEC_SPINUP, SEED001_KNOWLEDGE,
                                            SPINUP_TOL_REL, alpha_override, seed001_cases)
from bench.validation.cases_seed002 import (SEED002, SEED002_6DOF, SEED002_BEYOND, aoa_override,
                                            seed002_cases, seed002_held_attitude)
from bench.validation.rows import (BEYOND_KIND, BOUND_TOL, CALIBRATED, CLI, CROSS_CHECK, KINDS, REPO,
                                   REPRODUCED, SENSITIVITY, VALIDATE_CMD, Case, CaseResult, Figure)

__all__ = ["BEYOND", "BEYOND_KIND", "BOUND_TOL", "CALIBRATED", "CASES", "CLI", "CROSS_CHECK", "KINDS", "PENDING",
           "REPO", "REPRODUCED", "SEED000_6DOF", "SEED000_ORBIT1", "SEED000_ORBIT_TWIN", "SEED001_ELEC_SPINUP",
           "SEED001_KNOWLEDGE", "SEED002", "SEED002_6DOF", "SENSITIVITY", "SPINUP_TOL_REL", "VALIDATE_CMD", "Case",
           "CaseResult", "Figure", "_T61", "_T62", "add_attitude_cost", "alpha_override", "aoa_override",
           "attitude_loop_cost", "seed002_held_attitude"]

BEYOND = "beyond the thesis"

CASES: tuple[Case, ...] = (tuple(seed002_cases()) + tuple(seed001_cases()) + SEED000_CASES + SEED000_BEYOND
                           + SEED002_BEYOND + SEED000_FILTERS)

# Figures with no case yet: (seed, figure, thesis value, reason).
PENDING: tuple[tuple[str, str, str, str], ...] = (
    ("001", "The attitude loop's own α: the electric mode's steady offset (Fig. 6.7) and the α growth during "
     "the chemical burn (Fig. 6.3); the STK cross-checks (App. B)", "4.715°; ΔΩ −1.136° / −8.394°",
     "not run as figures: the RAAN rows above hold α constant (the orbit fidelity), and the drift comes from "
     "the thesis's PD loop, whose gains are not given (seed extract 001 §8 item 4). The 6-DOF fidelity flies "
     "it closed loop: `cubesat-bench run scenarios/seed001_raan_chemical.toml --set run.fidelity=6dof` "
     "(the 4.1e-3 N m bias torque of the centre-of-mass offset, from the spacecraft file, beats the "
     "1e-3 N m wheels and α grows through the burn; not a row yet). The STK 10 N case needs STK's fuel "
     "settings (extract §8 item 16)."),
    ("002", "Table 3.5 (controlled angle of attack, 3555 s)", "3555 s",
     "not yet run: the thesis's altitude-hold α loop is not in the bundled flight software; "
     "seed extract 002 §7.2 shows the printed gain and limits do not give 3555 s anyway."),
    ("002", "Table 3.6 (thrust-matching impulse)", "7.85e-13 / 1.44e-14 kN·s",
     "not reproducible: seed extract 002 §7.1 item 11 finds the documented model needs about 12 orders "
     "of magnitude more impulse; not a validation target."),
)

