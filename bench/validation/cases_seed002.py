"""Seed thesis 002's validation cases (Bickett 2019: the lifting re-entry): the fall
times of Tables 3.1 and 3.3 on the orbit fidelity, and the beyond-the-thesis 6dof falls
with Sentman plates and NRLMSIS.
"""

from __future__ import annotations

from bench.validation.rows import ORBIT_TWIN, Case, Figure, beyond

# Seed thesis 002 (Bickett 2019) Table 3.3: fall time 150 -> 50 km at fixed angle of attack.
_T33 = {0: 1603, 5: 1723, 10: 2132, 15: 2769, 20: 3321, 25: 3576, 30: 3549, 35: 3344, 40: 3056}
# Table 3.1: the step study, no lift (dt -> orbit time).
_T31 = {10.0: 1610.0, 5.0: 1605.0, 1.0: 1603.0, 0.5: 1603.0, 0.1: 1602.60, 0.01: 1602.42}
# the last digit Table 3.1 prints for each row (s)
_T31_DIGIT = {10.0: 1.0, 5.0: 1.0, 1.0: 1.0, 0.5: 1.0, 0.1: 0.01, 0.01: 0.01}
# Table 3.3's tolerance: twice the thesis's own spread of the same fall over its step
# study (Table 3.1: 1610 s at 10 s to 1602.42 s at 0.01 s, 0.47 %), chosen before the
# bench ran; the table prints whole seconds (0.03 %), far tighter
T33_TOL = ("±1 %: twice the thesis's own step-size spread of the fall (Table 3.1, 0.47 %); it prints "
           "whole seconds")

SEED002 = "scenarios/seed002_lift.toml"


def aoa_override(alpha_deg: float) -> str:
    """seed002_lift.toml's angle of attack: a nose-up pitch is -alpha about W."""
    return f"attitude.pointing_error_rsw_deg=[0.0, 0.0, {-float(alpha_deg) + 0.0:.1f}]"


def seed002_cases() -> list[Case]:
    cases = []
    for a, t in _T33.items():
        cases.append(Case(f"seed002_t33_a{a:02d}", "002", SEED002,
                          (Figure(f"Table 3.3 run {a // 5 + 1}, α = {a}°: fall time 150 → 50 km", "fall_time_s",
                                  float(t), tol_rel=0.01, unit="s", tol_reason=T33_TOL),),
                          overrides=(aoa_override(a),)))
    for dt, t in _T31.items():
        hz = 1.0 / dt
        rate = min(hz, 1.0)
        cases.append(Case(f"seed002_t31_dt{dt:g}", "002", SEED002,
                          (Figure(f"Table 3.1, dt = {dt:g} s, no lift: fall time", "fall_time_s", t,
                                  tol_abs=dt + 0.5 * _T31_DIGIT[dt], unit="s",
                                  tol_reason=f"one step ({dt:g} s: the fall ends on a whole step) plus half the "
                                             f"last digit the thesis prints ({_T31_DIGIT[dt]:g} s)"),),
                          overrides=(aoa_override(0), f"run.tick_hz={hz:g}", f"output.truth_rate_hz={rate:g}",
                                     f"output.fsw_rate_hz={rate:g}")))
    return cases


SEED002_6DOF = "scenarios/seed002_lift_6dof.toml"


def seed002_held_attitude(alpha_deg: float) -> tuple[str, ...]:
    """Overrides of scenarios/seed002_lift_6dof.toml for its orbit-fidelity twin: the
    attitude held at angle of attack alpha (what the thesis assumes), 1 Hz as seed002_lift."""
    return ORBIT_TWIN + (aoa_override(alpha_deg), "run.tick_hz=1.0", "output.truth_rate_hz=1.0")



SEED002_BEYOND: tuple[Case, ...] = (
    Case("seed002_6dof_orbit_a00", "002", SEED002_6DOF, (
        beyond("Sentman diffuse + NRLMSIS 2.1, attitude held at α = 0° (orbit fidelity; thesis's flat-plate "
               "model, Table 3.3 run 1: 1603 s): fall time 150 → 50 km", "fall_time_s", unit="s"),
    ), overrides=seed002_held_attitude(0.0)),
    Case("seed002_6dof_orbit_a25", "002", SEED002_6DOF, (
        beyond("Sentman diffuse + NRLMSIS 2.1, attitude held at α = 25° (orbit fidelity; thesis's flat-plate "
               "model, Table 3.3 run 6: 3576 s): fall time 150 → 50 km", "fall_time_s", unit="s"),
    ), overrides=seed002_held_attitude(25.0)),
    Case("seed002_6dof_free", "002", SEED002_6DOF, (
        beyond("same models in 6dof, attitude free from α = 25° (no controller): fall time 150 → 50 km",
               "fall_time_s", unit="s"),
        beyond("same: angle of attack in the relative wind, mean over the fall", "aoa_mean_deg", unit="°"),
        beyond("same: angle of attack, standard deviation", "aoa_std_deg", unit="°"),
        beyond("same: angle of attack, largest magnitude", "aoa_abs_max_deg", unit="°"),
        beyond("same: angle of attack at 50 km", "aoa_final_deg", unit="°"),
        beyond("same: largest body rate", "body_rate_max_degps", unit="°/s"),
    )),
)
