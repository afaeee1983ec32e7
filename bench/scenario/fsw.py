"""The [fsw] table: which flight software flies, its mode plan, gains, burns, target
orbit, ground link and its knowledge of the vehicle ([fsw.knowledge]); with the checks
of a foreign flight-software command line and of a pymavlink connection string (shared
with the CLI's --fsw).
"""

from __future__ import annotations

import ipaddress
import re
import shlex
import shutil
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from bench.scenario.base import (
    MAX_DURATION_S,
    MIN_ALTITUDE_KM,
    R_EARTH_EQ_KM,
    Angle,
    ModeName,
    _rule,
    _Spec,
)


class Burn(_Spec):
    start_s: Annotated[float | None, Field(ge=0.0)] = None
    true_latitude_deg: Annotated[float | None, Field(ge=0.0, lt=360.0)] = None
    not_before_s: Annotated[float, Field(ge=0.0, le=MAX_DURATION_S)] = 0.0
    duration_s: Annotated[float, Field(gt=0.0, le=MAX_DURATION_S)]
    thrust_N: Annotated[float, Field(gt=0.0, le=10.0)]
    direction: Literal["along", "anti", "normal", "antinormal"] = "along"
    kind: Literal["raan", "along_track", "spinup"] = "along_track"

    @model_validator(mode="after")
    def _one_start(self) -> Burn:
        if (self.start_s is None) == (self.true_latitude_deg is None):
            raise _rule("give exactly one of start_s (sim time) or true_latitude_deg "
                        "(argument of latitude the burn is centred on)")
        if "not_before_s" in self.model_fields_set and self.start_s is not None:
            raise _rule("not_before_s is used with true_latitude_deg only", "not_before_s")
        return self


class TargetOrbit(_Spec):
    perigee_altitude_km: Annotated[float, Field(ge=MIN_ALTITUDE_KM, le=1.0e5)]
    apogee_altitude_km: Annotated[float | None, Field(ge=MIN_ALTITUDE_KM, le=1.0e6)] = None
    # the point of the target orbit whose energy the controller holds (with zonal
    # gravity the energy depends on where on the orbit: up to ~3e4 m^2/s^2 in LEO);
    # inclination None: the initial orbit's
    inclination_deg: Annotated[float | None, Field(ge=0.0, le=180.0)] = None
    raan_deg: Angle = 0.0
    argp_deg: Angle = 0.0
    true_anomaly_deg: Angle = 0.0

    @model_validator(mode="after")
    def _ordered(self) -> TargetOrbit:
        if self.apogee_altitude_km is not None and self.apogee_altitude_km < self.perigee_altitude_km:
            raise _rule("apogee is below perigee — swap them", "apogee_altitude_km")
        return self

    @property
    def a_m(self) -> float:
        apogee = self.apogee_altitude_km if self.apogee_altitude_km is not None else self.perigee_altitude_km
        return (R_EARTH_EQ_KM + 0.5 * (self.perigee_altitude_km + apogee)) * 1e3

    @property
    def e(self) -> float:
        apogee = self.apogee_altitude_km if self.apogee_altitude_km is not None else self.perigee_altitude_km
        return (apogee - self.perigee_altitude_km) * 1e3 / (2.0 * self.a_m)



def _bounded(high: float, low: float = 0.0, strict: bool = True):
    """A number above `low` (strictly when `strict`) and at most `high`: the bounds refuse
    nonsense (a 1e300 m centre of mass), not a flight team's values."""
    return Annotated[float, Field(gt=low, le=high)] if strict else Annotated[float, Field(ge=low, le=high)]


Length10 = Annotated[float, Field(ge=-10.0, le=10.0)]         # m: inside a CubeSat's frame, with margin
Point = Annotated[list[Length10], Field(min_length=3, max_length=3)]
Unit = Annotated[float, Field(ge=-1.0, le=1.0)]
Direction = Annotated[list[Unit], Field(min_length=3, max_length=3)]
InertiaRow = Annotated[list[Annotated[float, Field(ge=-1.0e4, le=1.0e4)]], Field(min_length=3, max_length=3)]


class Knowledge(_Spec):
    """What the flight software is told about its vehicle: the flight team's table.

    Every key left out is filled from the spacecraft spec as the scenario builds it
    (mass, inertia and centre of mass from its mass properties, the thruster's nominal
    direction, position and range) and from the data sheets of the fitted sensors
    (`bench.run.build.knowledge_of`), so a scenario without this table flies as before.
    A key given here is what the flight code believes whatever the truth is: dispersing
    the truth (the spacecraft spec, the sensors' error models) leaves it alone, and a
    knowledge error is a dispersion of these keys. Names and units are those of the
    flight software's configuration (`firmware_sim.config.FswConfig`)."""

    mass_kg: _bounded(1.0e4) | None = None
    inertia_kgm2: Annotated[list[InertiaRow] | None, Field(min_length=3, max_length=3)] = None
    com_body_m: Point | None = None                 # centre of mass, body frame
    drag_area_m2: _bounded(100.0) | None = None     # onboard drag model: reference area
    drag_cd: _bounded(10.0) | None = None
    thruster_axis_body: Direction | None = None     # unit direction of the force on the spacecraft
    thruster_position_body_m: Point | None = None
    thrust_min_N: _bounded(10.0, strict=False) | None = None
    thrust_max_N: _bounded(10.0, strict=False) | None = None
    isp_s: _bounded(1.0e5) | None = None
    # data-sheet noise (1 sigma) the estimators weight the measurements with
    mag_sigma_nT: _bounded(1.0e6) | None = None
    css_sigma_rad: _bounded(3.2) | None = None
    # the correlated part of their error (1 sigma), which the attitude filter must not average away
    mag_sys_nT: _bounded(1.0e6, strict=False) | None = None
    css_sys_rad: _bounded(3.2, strict=False) | None = None
    fss_sigma_rad: _bounded(3.2) | None = None
    gps_sigma_r_m: _bounded(1.0e5) | None = None
    gps_sigma_v_mps: _bounded(1.0e3) | None = None
    gyro_arw_rad_sqrts: _bounded(1.0) | None = None
    gyro_rrw_rad_s1p5: _bounded(1.0) | None = None
    accel_sigma_mps2: _bounded(100.0) | None = None
    accel_bias_sigma_mps2: _bounded(100.0) | None = None

    @field_validator("inertia_kgm2")
    @classmethod
    def _inertia(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is None:
            return value
        problem = inertia_problem(value)
        if problem:
            rows = ", ".join(f"fsw.knowledge.inertia_kgm2.{i}" for i in range(3))
            raise _rule(f"the tensor (its rows {rows}) is {problem} — give the 3x3 inertia tensor about the "
                        "centre of mass, body axes, kg m^2")
        return value

    @field_validator("thruster_axis_body")
    @classmethod
    def _unit(cls, value: list[float] | None) -> list[float] | None:
        if value is not None and abs(float(np.linalg.norm(value)) - 1.0) > 1e-6:
            raise _rule(f"{value!r} has norm {float(np.linalg.norm(value)):.6g} — give a unit vector "
                        "(the direction of the force), e.g. [1.0, 0.0, 0.0]")
        return value

    @model_validator(mode="after")
    def _thrust_range(self) -> Knowledge:
        if (self.thrust_min_N is not None and self.thrust_max_N is not None
                and self.thrust_min_N > self.thrust_max_N):
            raise _rule(f"thrust_min_N = {self.thrust_min_N} is above fsw.knowledge.thrust_max_N = "
                        f"{self.thrust_max_N} — swap them", "thrust_min_N")
        return self

    def given(self) -> dict:
        """The keys the scenario gives (None: fill from the spacecraft and the sensors)."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


def inertia_problem(J) -> str:
    """Why J is not a rigid body's inertia tensor ("" when it is): symmetric,
    positive-definite, principal moments satisfying the triangle inequality
    I_i <= I_j + I_k (every mass distribution satisfies it)."""
    J = np.asarray(J, float)
    if J.shape != (3, 3) or not np.all(np.isfinite(J)):
        return "not a finite 3x3 matrix"
    if not np.allclose(J, J.T, rtol=0, atol=1e-12 * max(np.abs(J).max(), 1e-300)):
        return "not symmetric"
    lam = np.linalg.eigvalsh(J)
    if lam[0] <= 1e-9 * lam[-1]:   # below this fraction of the largest: singular in practice
        return f"not positive-definite (principal moments {lam.tolist()})"
    if lam[2] > lam[0] + lam[1]:
        return f"principal moments {lam.tolist()} break the triangle inequality"
    return ""


_LABEL = r"[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"  # one label of a host name (RFC 1123)
_HOST_NAME = re.compile(rf"^(?=.{{1,253}}$){_LABEL}(\.{_LABEL})*$")
_MAVLINK_EXAMPLES = "\"udp:127.0.0.1:14550\", \"udpout:127.0.0.1:14550\", \"tcp:127.0.0.1:5760\""


def mavlink_url_problem(value: str) -> str | None:
    """Why ``value`` is not a pymavlink connection string the flight software can open, or
    None: the ground link's own parser (protocols.mavlink_link.parse_mavlink_url: scheme,
    HOST:PORT, port 1..65535), then what a scenario adds to it (a host that is an IPv4
    address or a host name, a serial device that names one)."""
    from protocols.mavlink_link import parse_mavlink_url
    try:
        parsed = parse_mavlink_url(value)
    except ValueError as err:
        return f"{err} — expected e.g. {_MAVLINK_EXAMPLES}"
    if parsed.scheme == "serial":
        if value.startswith("/dev/"):
            device = value.split(",", 1)[0]
            return None if len(device) > 5 and "\x00" not in device else (
                f"{value!r} names no serial device — expected e.g. \"/dev/ttyUSB0,57600\"")
        return None if re.fullmatch(r"COM[0-9]{1,3}(,[0-9]+)?", value) else (
            f"{value!r} is not a serial port — expected e.g. \"COM3,57600\"")
    host = parsed.host
    try:
        ipaddress.IPv4Address(host)
    except ValueError:
        if not _HOST_NAME.match(host) or host.replace(".", "").isdigit():
            return (f"{value!r}: {host!r} is not an IPv4 address or a host name — "
                    f"expected e.g. {value.partition(':')[0]}:127.0.0.1:{parsed.port}")
    return None


def fsw_command_problem(command: str) -> str | None:
    """Why a foreign flight-software command line cannot be started, or None.

    The same steps the bench takes to start it (bench.run.processes.start_fsw: its
    placeholders replaced, then split as a shell would), so a command that passes here
    is one Popen can run."""
    if not command.strip():
        return "is empty — give the command line of the flight software (or leave it out for the bundled one)"
    try:
        argv = shlex.split(command.format(can="remote", config="fsw_config.json", out="out",
                                          mavlink="udpout:127.0.0.1:14550", system_id=1,
                                          signing_passphrase_file="signing_passphrase.txt"))
    except (KeyError, IndexError, ValueError, AttributeError) as err:
        detail = f"unknown placeholder {{{err.args[0]}}}" if isinstance(err, KeyError) else str(err)
        return (f"{command!r} cannot be read: {detail} — expected a command line with {{can}}, {{config}}, "
                "{out}, {mavlink}, {system_id} or {signing_passphrase_file} placeholders only "
                "(double other braces: {{ }})")
    if not argv:
        return f"{command!r} has no program — give the command line of the flight software"
    program = argv[0]
    found = shutil.which(program) if "/" not in program else (program if Path(program).is_file() else None)
    if found is None:
        return (f"program {program!r} not found (nor on PATH) — give the flight software's executable, "
                "e.g. \"python my_fsw.py --can {can}\"")
    return None


# Gains the flight software reads (bench.run.build.fsw_config), with the range of each:
# (low, high, what is expected). Ranges are wide: they refuse nonsense, not tuning.
_GAINS = {
    "attitude": {"kp": (0.0, 1.0, "N m per rad, 0..1"), "kd": (0.0, 10.0, "N m s per rad, 0..10")},
    "energy": {"c": (0.0, 1.0e12, "the seed 000 eq. 10 gain, 0..1e12"),
               "off_when_surplus": (0.0, 1.0, "0 or 1"),
               "direction": (-1.0, 1.0, "1 (thrust raises the energy) or -1 (lowers it)")},
    "ekf": {"q_sqrt": (0.0, 1.0, "m s^-1.5, 0..1"), "zonal_degree": (2.0, 6.0, "an integer 2..6"),
            "burn_q_frac": (0.0, 10.0, "a fraction of the commanded acceleration, 0..10")},
}
_WHOLE = {("energy", "off_when_surplus"): (0.0, 1.0), ("energy", "direction"): (-1.0, 1.0)}


def _gain_problem(group: str, key: str, value: float) -> str | None:
    if group not in _GAINS:
        return f"unknown gain group — expected one of {', '.join(_GAINS)}"
    if key not in _GAINS[group]:
        return f"unknown gain — expected one of {', '.join(_GAINS[group])} in [fsw.gains.{group}]"
    low, high, expected = _GAINS[group][key]
    allowed = _WHOLE.get((group, key))
    if allowed is not None and value not in allowed:
        return f"{value!r} is not allowed — expected {expected}"
    if not low <= value <= high or (key == "zonal_degree" and value != int(value)):
        return f"{value!r} is out of range — expected {expected}"
    return None


class FswSection(_Spec):
    command: Annotated[str | None, Field(min_length=1)] = None  # None = bundled flight software
    mode_sequence: Annotated[list[ModeName], Field(min_length=1)] = ["detumble", "sun_point", "nominal"]
    # "external": a separate attitude unit holds the commanded pointing; the flight
    # software runs orbit determination and the energy controller only
    adcs: Literal["onboard", "external"] = "onboard"
    # the orbit estimator (firmware_sim.orbit.ukf.select_orbit_filter): the compiled EKF,
    # or filterpy's unscented filter on the same model (slower: no express ticks)
    orbit_filter: Literal["ekf", "ukf"] = "ekf"
    # the phase ends on the flight software's own estimate: when its orbit estimate's
    # energy reaches the target's it reports it, steps to the mode after "nominal" in
    # mode_sequence (no thrust), and the run stops on that report (run.duration_s
    # supervises: a flight software that never declares is stopped there)
    end_on_target_energy: bool = False
    gains: dict[str, dict[str, float]] = {}  # groups and keys of _GAINS: read by bench.run.build.fsw_config
    burns: list[Burn] = []
    target: TargetOrbit | None = None
    mavlink_url: str = "udp:127.0.0.1:14550"
    # The port of mavlink_url is instance 0's: a run takes the first instance i no other
    # run holds (a lock per instance) and uses port + 10 i and system id 1 + i, as PX4
    # SITL offsets its instances, so two runs never hear each other's ground stations.
    mavlink_instance: Annotated[int, Field(ge=0, le=254)] | Literal["auto"] = "auto"
    mavlink_system_id: Annotated[int, Field(ge=1, le=255)] | None = None   # None: 1 + instance
    # local address of the flight software's MAVLink socket; another only when asked
    mavlink_bind: str = "127.0.0.1"
    # the flight team's table of the vehicle (empty: the spacecraft's nominal values)
    knowledge: Knowledge = Knowledge()
    # hil: the flight computer's watchdog period [s, wall time]; a flight software that
    # dies or acknowledges no tick for this long is restarted and resumes from its
    # persisted state (bench.run.processes.Watchdog); 0: none, the run ends instead
    watchdog_s: Annotated[float, Field(ge=0.0, le=600.0)] = 0.0

    @field_validator("mavlink_url")
    @classmethod
    def _mavlink_url(cls, value: str) -> str:
        problem = mavlink_url_problem(value)
        if problem is not None:
            raise _rule(problem)
        return value

    @field_validator("mavlink_bind")
    @classmethod
    def _mavlink_bind(cls, value: str) -> str:
        try:
            ipaddress.IPv4Address(value)
        except ValueError:
            raise _rule(f"{value!r} is not an IPv4 address — expected \"127.0.0.1\" (this machine only) "
                        "or the address of one of its interfaces") from None
        return value

    @field_validator("command")
    @classmethod
    def _command(cls, value: str | None) -> str | None:
        problem = None if value is None else fsw_command_problem(value)
        if problem is not None:
            raise _rule(problem)
        return value

    @field_validator("gains")
    @classmethod
    def _gains(cls, value: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
        for group, table in value.items():
            for key, gain in (table.items() if group in _GAINS else [("", 0.0)]):
                problem = _gain_problem(group, key, gain)
                if problem is not None:
                    raise _rule(problem, ".".join(["fsw", "gains", group] + ([key] if key else [])))
        return value

    @model_validator(mode="after")
    def _end_has_a_next_mode(self) -> FswSection:
        seq = self.mode_sequence
        if self.end_on_target_energy and ("nominal" not in seq or seq.index("nominal") + 1 >= len(seq)):
            raise _rule("end_on_target_energy needs a mode after \"nominal\" in mode_sequence, the one the "
                        "flight software steps to when the target is reached — e.g. [\"nominal\", \"sun_point\"]",
                        "mode_sequence")
        return self

    @model_validator(mode="after")
    def _burns_have_a_mode(self) -> FswSection:
        if self.burns and "manoeuvre" not in self.mode_sequence:
            raise _rule("burns are planned but \"manoeuvre\" is not in mode_sequence — add it",
                        "mode_sequence")
        return self


