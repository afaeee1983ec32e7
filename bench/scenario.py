"""Scenario files: the TOML schema of a run, its validation, and command-line overrides.

This module owns what a scenario file may say and how it is checked before anything
starts. A scenario is read with ``tomllib``, the CLI's ``--set path.to.key=value``
overrides are applied to the raw table, and the result is validated by frozen
pydantic models (``extra="forbid"`` everywhere, strict types: a string is never
silently turned into a number). Every problem found is reported at once in a
:class:`ScenarioError`, one line per problem, naming the key path
(``orbit.inclination_deg``) and saying what is expected; unknown keys get a
"did you mean" hint, which catches wrong unit suffixes (``altitude_m`` for
``altitude_km``). Units live in key names and values are stored exactly as written
(km stays km); conversion to SI happens in the few derived helpers here
(:meth:`OrbitSection.elements`) or in the plant. The module checks the scenario file
itself and that the files it references exist; it does not read those files (the
spacecraft spec and its overrides are validated by the plant).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass
from datetime import date, datetime, timedelta, timezone
from pathlib import Path
from typing import Annotated, Any, Literal, Sequence

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

REPO_ROOT = Path(__file__).resolve().parents[1]

# WGS-84 equatorial radius (NIMA TR8350.2, Table 3.1). Scenario altitudes given as
# Keplerian sizes (altitude_km, perigee/apogee_altitude_km) are radii minus this value.
R_EARTH_EQ_KM = 6378.137
# WGS-84 Earth gravitational parameter (NIMA TR8350.2, Table 3.1).
MU_EARTH_M3PS2 = 3.986004418e14

# Validity windows of the shipped geomagnetic models (WMM2025 report, NOAA/BGS 2024).
_MAGNETIC_MODEL_VALIDITY = {
    "WMM2025": (datetime(2025, 1, 1, tzinfo=timezone.utc), datetime(2030, 1, 1, tzinfo=timezone.utc)),
    "WMMHR2025": (datetime(2025, 1, 1, tzinfo=timezone.utc), datetime(2030, 1, 1, tzinfo=timezone.utc)),
}

# Names people reach for that the schema spells differently: hints for unknown keys
# that string similarity alone would not find.
_SYNONYMS = {
    "gyro": "imu",
    "gyroscope": "imu",
    "magnetometer": "mag",
    "magnetometers": "mag",
    "sun_sensor": "css",
    "sun_sensors": "css",
    "coarse_sun_sensors": "css",
    "fine_sun_sensor": "fss",
    "gnss": "gps",
    "tachometer": "tach",
    "tachometers": "tach",
    "wheel": "wheels",
    "reaction_wheels": "wheels",
    "thrusters": "thruster",
    "magnetorquer": "magnetorquers",
    "mtq": "magnetorquers",
    "inc_deg": "inclination_deg",
    "i_deg": "inclination_deg",
    "ecc": "e",
    "eccentricity": "e",
    "sma_km": "a_km",
    "nu_deg": "true_anomaly_deg",
    "ta_deg": "true_anomaly_deg",
    "aop_deg": "argp_deg",
    "burn": "burns",
    "q": "q_ib",
    "quaternion": "q_ib",
    "f107": "f107_sfu",
    "f107a": "f107a_sfu",
}

# Unit suffixes used in key names, for the wording of type errors.
_UNIT_WORDS = {
    "_s": "seconds", "_km": "km", "_m": "m", "_deg": "degrees", "_degps": "deg/s",
    "_hz": "Hz", "_N": "newtons", "_kg": "kg", "_mps": "m/s", "_sfu": "solar flux units",
    "_frac": "fraction of 1", "_ticks": "ticks", "_m2ps2": "m^2/s^2", "_Nm": "N m",
}


class _Spec(BaseModel):
    """Base of every scenario table: frozen, strict, unknown keys refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def _rule(message: str, key: str | None = None) -> PydanticCustomError:
    """A cross-field problem; ``key`` is appended to the location so the message names it."""
    return PydanticCustomError("scenario_rule", "{message}", {"message": message, "key": key})


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Angle = Annotated[float, Field(ge=-360.0, le=360.0)]
ModeName = Literal["detumble", "sun_point", "nominal", "manoeuvre", "safe"]


def _divides_tick(rate_hz: float, tick_hz: float) -> bool:
    ratio = tick_hz / rate_hz
    return ratio >= 1.0 - 1e-9 and abs(ratio - round(ratio)) < 1e-6


def _resolve_file(value: str, info: ValidationInfo) -> str:
    """Resolve a referenced file: absolute, else beside the scenario file, else the repo root."""
    ctx = info.context or {}
    path = Path(value).expanduser()
    candidates = [path] if path.is_absolute() else [
        Path(ctx.get("scenario_dir", Path.cwd())) / path,
        Path(ctx.get("repo_root", REPO_ROOT)) / path,
    ]
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate.resolve())
    tried = ", ".join(str(c) for c in candidates)
    raise _rule(f"file {value!r} not found (looked at {tried}) — give a path relative to the "
                "scenario file or to the repository root")


# --------------------------------------------------------------------------- [run]

class RunSection(_Spec):
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_.\-]+$", max_length=80,
                               description="run name (letters, digits, _ . -)")]
    description: str = ""
    duration_s: Annotated[float, Field(gt=0.0, description="simulated duration, s")]
    seed: Annotated[int, Field(ge=0, description="root seed of numpy SeedSequence")]
    mode: Literal["hil", "inprocess", "direct"] = "hil"
    fidelity: Literal["6dof", "orbit"] = "6dof"
    tick_hz: Annotated[float, Field(gt=0.0, le=1000.0, description="plant/lockstep tick rate, Hz")] = 10.0
    transport: str = "auto"
    realtime_factor: Annotated[float | None, Field(gt=0.0, description="sim s per wall s")] = None
    stop_on_reentry_altitude_km: Annotated[float | None, Field(gt=0.0, le=1000.0)] = 120.0
    stop_on_propellant_exhausted: bool = True
    # end the run ("target_energy") once the orbit's J2-J6 energy is down to the flight
    # software's target orbit (seed 000 Phase I: the deorbit ends at the Phase II energy)
    stop_on_target_energy: bool = False

    @field_validator("transport")
    @classmethod
    def _known_interface(cls, value: str) -> str:
        from can.interfaces import VALID_INTERFACES  # python-can's own list of back-ends

        interface = value.split(":", 1)[0]
        if value == "auto" or interface in VALID_INTERFACES:
            return value
        close = difflib.get_close_matches(interface, sorted(VALID_INTERFACES), n=3)
        hint = f" — did you mean {close[0]!r}?" if close else ""
        raise _rule(f"{value!r} is not a python-can interface{hint} — expected \"auto\" or "
                    f"\"interface[:channel]\" with interface one of {', '.join(sorted(VALID_INTERFACES))}")

    @model_validator(mode="after")
    def _transport_fits_mode(self) -> RunSection:
        if self.mode != "hil" and self.transport not in ("auto", "virtual"):
            raise _rule(f"mode {self.mode!r} runs without an external bus, so transport "
                        f"{self.transport!r} would be ignored — set transport = \"auto\" or use mode = \"hil\"",
                        "transport")
        return self


# --------------------------------------------------------------------------- [epoch]

class EpochSection(_Spec):
    utc: Annotated[str, Field(description="ISO 8601 UTC instant, e.g. 2025-03-20T12:00:00Z")]

    @field_validator("utc", mode="before")
    @classmethod
    def _iso_utc(cls, value: Any) -> Any:
        if isinstance(value, datetime):  # an unquoted TOML date-time
            parsed = value
        elif isinstance(value, date):
            raise _rule(f"{value} is a date without a time — write e.g. \"{value}T00:00:00Z\"")
        elif isinstance(value, str):
            try:
                parsed = datetime.fromisoformat(value)
            except ValueError:
                raise _rule(f"{value!r} is not an ISO 8601 date-time — write e.g. "
                            "\"2025-03-20T12:00:00Z\"") from None
        else:
            return value  # let the strict str check report the wrong type
        if parsed.tzinfo is None:
            raise _rule(f"{value!s} has no time zone — append Z for UTC, e.g. \"{parsed.isoformat()}Z\"")
        return parsed.astimezone(timezone.utc).isoformat().replace("+00:00", "Z")

    @property
    def datetime_utc(self) -> datetime:
        return datetime.fromisoformat(self.utc)


# --------------------------------------------------------------------------- [orbit]

@dataclass(frozen=True)
class KeplerianElements:
    """Osculating elements in SI (m, rad), ECI = GCRF."""

    a_m: float
    e: float
    i_rad: float
    raan_rad: float
    argp_rad: float
    nu_rad: float


_KEPLER_KEYS = ("a_km", "altitude_km", "perigee_altitude_km", "apogee_altitude_km", "e",
                "inclination_deg", "raan_deg", "argp_deg", "true_anomaly_deg")
_CARTESIAN_KEYS = ("r_eci_m", "v_eci_mps")


class OrbitSection(_Spec):
    # Keplerian form
    a_km: Annotated[float | None, Field(gt=R_EARTH_EQ_KM, le=1.0e6)] = None
    altitude_km: Annotated[float | None, Field(gt=0.0, le=1.0e5)] = None
    perigee_altitude_km: Annotated[float | None, Field(gt=0.0, le=1.0e5)] = None
    apogee_altitude_km: Annotated[float | None, Field(gt=0.0, le=1.0e6)] = None
    e: Annotated[float | None, Field(ge=0.0, lt=1.0)] = None
    inclination_deg: Annotated[float | None, Field(ge=0.0, le=180.0)] = None
    raan_deg: Angle | None = None
    argp_deg: Angle | None = None
    true_anomaly_deg: Angle | None = None
    # Cartesian form
    r_eci_m: Vec3 | None = None
    v_eci_mps: Vec3 | None = None

    @model_validator(mode="after")
    def _one_form(self) -> OrbitSection:
        given = self.model_fields_set
        kepler = [k for k in _KEPLER_KEYS if k in given]
        cart = [k for k in _CARTESIAN_KEYS if k in given]
        if kepler and cart:
            raise _rule(f"both a Keplerian form ({', '.join(kepler)}) and a Cartesian state "
                        f"({', '.join(cart)}) are given — keep exactly one form")
        if not kepler and not cart:
            raise _rule("no orbit given — give Keplerian elements (altitude_km or a_km or "
                        "perigee_altitude_km + apogee_altitude_km, inclination_deg, ...) or a "
                        "Cartesian state (r_eci_m, v_eci_mps)")
        if cart:
            return self._check_cartesian()
        return self._check_keplerian()

    def _check_cartesian(self) -> OrbitSection:
        for key in _CARTESIAN_KEYS:
            if getattr(self, key) is None:
                raise _rule("a Cartesian state needs both r_eci_m and v_eci_mps", key)
        r = math.dist(self.r_eci_m, (0.0, 0.0, 0.0))
        v = math.dist(self.v_eci_mps, (0.0, 0.0, 0.0))
        if r <= R_EARTH_EQ_KM * 1e3:
            raise _rule(f"|r| = {r:.1f} m is inside the Earth — r_eci_m is in metres "
                        f"(the Earth's radius is {R_EARTH_EQ_KM * 1e3:.0f} m)", "r_eci_m")
        if 0.5 * v * v - MU_EARTH_M3PS2 / r >= 0.0:  # vis-viva specific energy >= 0: unbound
            raise _rule(f"|v| = {v:.1f} m/s at |r| = {r:.0f} m is an escape trajectory — "
                        "v_eci_mps is in m/s", "v_eci_mps")
        return self

    def _check_keplerian(self) -> OrbitSection:
        given = self.model_fields_set
        sizes = [k for k in ("a_km", "altitude_km") if k in given]
        pair = [k for k in ("perigee_altitude_km", "apogee_altitude_km") if k in given]
        if len(sizes) + (1 if pair else 0) != 1:
            raise _rule("give the orbit size exactly one way: a_km (with e), altitude_km "
                        "(circular), or perigee_altitude_km + apogee_altitude_km")
        if pair:
            if len(pair) == 1:
                missing = ({"perigee_altitude_km", "apogee_altitude_km"} - set(pair)).pop()
                raise _rule(f"{pair[0]} needs {missing} too", missing)
            if self.e is not None:
                raise _rule("e follows from perigee_altitude_km and apogee_altitude_km — remove e", "e")
            if self.apogee_altitude_km < self.perigee_altitude_km:
                raise _rule(f"apogee ({self.apogee_altitude_km} km) is below perigee "
                            f"({self.perigee_altitude_km} km) — swap them", "apogee_altitude_km")
        if "altitude_km" in given and self.e not in (None, 0.0):
            raise _rule("altitude_km means a circular orbit — for an elliptic orbit give a_km and e, "
                        "or perigee_altitude_km and apogee_altitude_km", "e")
        if self.a_km is not None and self.a_km * (1.0 - (self.e or 0.0)) <= R_EARTH_EQ_KM:
            raise _rule(f"perigee radius a(1-e) = {self.a_km * (1 - (self.e or 0.0)):.1f} km is "
                        "inside the Earth", "e")
        if self.inclination_deg is None:
            raise _rule("a Keplerian orbit needs inclination_deg", "inclination_deg")
        return self

    @property
    def is_cartesian(self) -> bool:
        return self.r_eci_m is not None

    def elements(self) -> KeplerianElements | None:
        """The Keplerian form in SI, or None for a Cartesian state."""
        if self.is_cartesian:
            return None
        if self.perigee_altitude_km is not None:
            r_p = R_EARTH_EQ_KM + self.perigee_altitude_km
            r_a = R_EARTH_EQ_KM + self.apogee_altitude_km
            a_km, e = 0.5 * (r_p + r_a), (r_a - r_p) / (r_a + r_p)  # r_p = a(1 - e), r_a = a(1 + e)
        elif self.altitude_km is not None:
            a_km, e = R_EARTH_EQ_KM + self.altitude_km, 0.0
        else:
            a_km, e = self.a_km, self.e or 0.0
        return KeplerianElements(
            a_m=a_km * 1e3, e=e,
            i_rad=math.radians(self.inclination_deg),
            raan_rad=math.radians(self.raan_deg or 0.0),
            argp_rad=math.radians(self.argp_deg or 0.0),
            nu_rad=math.radians(self.true_anomaly_deg or 0.0),
        )


# --------------------------------------------------------------------------- [attitude]

class AttitudeSection(_Spec):
    q_ib: Annotated[list[float] | None, Field(min_length=4, max_length=4)] = None
    align: Literal["velocity", "nadir", "sun"] | None = None
    w_body_degps: Vec3 = [0.0, 0.0, 0.0]
    pointing_error_rsw_deg: Vec3 = [0.0, 0.0, 0.0]

    @model_validator(mode="after")
    def _one_attitude(self) -> AttitudeSection:
        if self.q_ib is not None and self.align is not None:
            raise _rule("both q_ib and align are given — keep one", "align")
        if self.q_ib is not None:
            norm = math.sqrt(sum(c * c for c in self.q_ib))
            if abs(norm - 1.0) > 1e-3:
                raise _rule(f"|q_ib| = {norm:.6f} — expected a unit quaternion [w, x, y, z] "
                            "(norm within 1e-3 of 1)", "q_ib")
        return self

    @property
    def q_ib_unit(self) -> tuple[float, float, float, float] | None:
        """q_ib normalised exactly (the file may carry rounded components)."""
        if self.q_ib is None:
            return None
        norm = math.sqrt(sum(c * c for c in self.q_ib))
        return tuple(c / norm for c in self.q_ib)  # type: ignore[return-value]


# --------------------------------------------------------------------------- [spacecraft]

class SpacecraftSection(_Spec):
    file: Annotated[str, Field(description="spacecraft spec TOML")]
    overrides: dict[str, Any] = {}  # free-form: validated by the plant against the spec

    @field_validator("file")
    @classmethod
    def _exists(cls, value: str, info: ValidationInfo) -> str:
        return _resolve_file(value, info)


# --------------------------------------------------------------------------- [environment]

class EnvironmentSection(_Spec):
    gravity: Literal["pointmass", "zonal", "sh"] = "zonal"
    zonal_degree: Annotated[int, Field(ge=2, le=6)] = 6
    sh_degree: Annotated[int, Field(ge=2, le=20)] = 20
    atmosphere: Literal["msis", "exponential", "table", "seed002", "none"] = "msis"
    atmosphere_table: str | None = None
    msis_version: Literal[0, 2.0, 2.1] = 2.1
    f107_sfu: Annotated[float, Field(ge=50.0, le=400.0)] = 150.0
    f107a_sfu: Annotated[float, Field(ge=50.0, le=400.0)] = 150.0
    ap: Annotated[float, Field(ge=0.0, le=400.0)] = 15.0
    magnetic_model: Literal["WMM2025", "WMMHR2025", "none"] = "WMM2025"   # none: no field (no magnetometer)
    srp: bool = True
    eclipse: Literal["conical", "cylindrical", "none"] = "conical"
    lift: bool = False
    third_body: bool = False
    pole_frame: Literal["true", "eci"] = "true"
    altitude: Literal["geodetic", "spherical"] = "geodetic"
    corotating_atmosphere: bool = True
    hyperthermal: bool = False

    @field_validator("atmosphere_table")
    @classmethod
    def _table_exists(cls, value: str | None, info: ValidationInfo) -> str | None:
        return None if value is None else _resolve_file(value, info)

    @model_validator(mode="after")
    def _options_fit(self) -> EnvironmentSection:
        given = self.model_fields_set
        if "zonal_degree" in given and self.gravity != "zonal":
            raise _rule(f"zonal_degree applies to gravity = \"zonal\" only (gravity is "
                        f"{self.gravity!r}) — remove it or set gravity = \"zonal\"", "zonal_degree")
        if "sh_degree" in given and self.gravity != "sh":
            raise _rule(f"sh_degree applies to gravity = \"sh\" only (gravity is {self.gravity!r}) "
                        "— remove it or set gravity = \"sh\"", "sh_degree")
        if self.atmosphere == "table" and self.atmosphere_table is None:
            raise _rule("atmosphere = \"table\" needs atmosphere_table = \"path/to/table.csv\"",
                        "atmosphere_table")
        if self.atmosphere != "table" and self.atmosphere_table is not None:
            raise _rule(f"atmosphere_table is used only with atmosphere = \"table\" (atmosphere is "
                        f"{self.atmosphere!r})", "atmosphere_table")
        if not self.corotating_atmosphere and self.gravity == "sh":
            raise _rule("corotating_atmosphere = false is available with gravity = \"pointmass\" or "
                        "\"zonal\" only (the Earth-fixed field must keep turning)", "corotating_atmosphere")
        if self.hyperthermal and self.atmosphere in ("msis", "none"):
            raise _rule(f"hyperthermal = true needs a 1-D atmosphere without its own gas temperature "
                        f"(exponential, table or seed002; atmosphere is {self.atmosphere!r})", "hyperthermal")
        msis_keys = {"msis_version", "f107_sfu", "f107a_sfu", "ap"} & given
        if msis_keys and self.atmosphere != "msis":
            raise _rule(f"{', '.join(sorted(msis_keys))} apply to atmosphere = \"msis\" only "
                        f"(atmosphere is {self.atmosphere!r})", sorted(msis_keys)[0])
        return self


# --------------------------------------------------------------------------- [sensors]

class SensorDevice(_Spec):
    enabled: bool = True
    params: str | None = None  # named parameter set of the sensor emulator, e.g. "sgr05u"
    rate_hz: Annotated[float | None, Field(gt=0.0)] = None
    latency_ticks: Annotated[int | None, Field(ge=0, le=1000)] = None
    dropout_frac: Annotated[float | None, Field(ge=0.0, le=1.0)] = None
    overrides: dict[str, Any] = {}  # free-form: validated by the sensor emulator


class SensorsSection(_Spec):
    gps: SensorDevice = SensorDevice()
    mag: SensorDevice = SensorDevice()
    css: SensorDevice = SensorDevice()
    fss: SensorDevice = SensorDevice()
    imu: SensorDevice = SensorDevice()
    tach: SensorDevice = SensorDevice()

    def devices(self) -> dict[str, SensorDevice]:
        return {name: getattr(self, name) for name in type(self).model_fields}


# --------------------------------------------------------------------------- [actuators]

class ActuatorSet(_Spec):
    enabled: bool = True
    params: str | None = None
    overrides: dict[str, Any] = {}  # free-form: validated by the plant against the spec


class ThrusterSet(ActuatorSet):
    # Seed thesis 000, section 4.3, eq. 33: actual thrust = command x (1 + U(-0.2 %, +0.2 %)).
    thrust_noise_frac: Annotated[float | None, Field(ge=0.0, le=1.0)] = None
    thrust_noise: Literal["uniform", "gaussian"] = "uniform"
    thrust_bias_frac: Annotated[float | None, Field(ge=-1.0, le=1.0)] = None
    misalignment_deg: Annotated[float | None, Field(ge=0.0, le=90.0)] = None
    # where the thrust acts (body, m), e.g. seed thesis 001's spin-up offsets (§6.2)
    position_m: Vec3 | None = None


class ActuatorsSection(_Spec):
    wheels: ActuatorSet = ActuatorSet()
    thruster: ThrusterSet = ThrusterSet()
    magnetorquers: ActuatorSet = ActuatorSet()


# --------------------------------------------------------------------------- [fsw]

class Burn(_Spec):
    start_s: Annotated[float | None, Field(ge=0.0)] = None
    true_latitude_deg: Annotated[float | None, Field(ge=0.0, lt=360.0)] = None
    not_before_s: Annotated[float, Field(ge=0.0)] = 0.0
    duration_s: Annotated[float, Field(gt=0.0)]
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
    perigee_altitude_km: Annotated[float, Field(gt=0.0, le=1.0e5)]
    apogee_altitude_km: Annotated[float | None, Field(gt=0.0, le=1.0e6)] = None
    # the point of the target orbit whose energy the controller holds (with zonal
    # gravity the energy depends on where on the orbit: up to ~3e4 m^2/s^2 in LEO);
    # inclination None: the initial orbit's
    inclination_deg: Annotated[float | None, Field(ge=0.0, le=180.0)] = None
    raan_deg: float = 0.0
    argp_deg: float = 0.0
    true_anomaly_deg: float = 0.0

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



class FswSection(_Spec):
    command: Annotated[str | None, Field(min_length=1)] = None  # None = bundled flight software
    mode_sequence: Annotated[list[ModeName], Field(min_length=1)] = ["detumble", "sun_point", "nominal"]
    # "external": a separate attitude unit holds the commanded pointing; the flight
    # software runs orbit determination and the energy controller only
    adcs: Literal["onboard", "external"] = "onboard"
    gains: dict[str, dict[str, float]] = {}  # free-form: read by the flight software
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

    @field_validator("mavlink_url")
    @classmethod
    def _mavlink_url(cls, value: str) -> str:
        from protocols.mavlink_link import parse_mavlink_url
        try:
            parse_mavlink_url(value)
        except ValueError as err:
            raise _rule(f"{err} (e.g. \"udp:127.0.0.1:14550\", \"tcp:127.0.0.1:5760\")") from None
        return value

    @field_validator("mavlink_bind")
    @classmethod
    def _mavlink_bind(cls, value: str) -> str:
        import ipaddress
        try:
            ipaddress.IPv4Address(value)
        except ValueError:
            raise _rule(f"{value!r} is not an IPv4 address — expected \"127.0.0.1\" (this machine only) "
                        "or the address of one of its interfaces") from None
        return value

    @model_validator(mode="after")
    def _burns_have_a_mode(self) -> FswSection:
        if self.burns and "manoeuvre" not in self.mode_sequence:
            raise _rule("burns are planned but \"manoeuvre\" is not in mode_sequence — add it",
                        "mode_sequence")
        return self


# --------------------------------------------------------------------------- [output]

class OutputSection(_Spec):
    dir: str | None = None  # None: the CLI's --out, else runs/<run.name>
    truth_rate_hz: Annotated[float, Field(gt=0.0)] = 1.0
    fsw_rate_hz: Annotated[float, Field(gt=0.0)] = 1.0
    plots: bool = True
    can_log: bool = True
    mavlink_tlog: bool = True


# --------------------------------------------------------------------------- scenario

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
        if self.environment.magnetic_model == "none":
            if self.sensors.devices()["mag"].enabled:
                raise _rule("a magnetometer needs a field — set environment.magnetic_model = \"WMM2025\" "
                            "or [sensors.mag] enabled = false", "environment.magnetic_model")
            return self
        start, end = _MAGNETIC_MODEL_VALIDITY[self.environment.magnetic_model]
        t0 = self.epoch.datetime_utc
        t1 = t0 + timedelta(seconds=self.run.duration_s)
        if t0 < start or t1 > end:
            raise _rule(f"the run ({t0:%Y-%m-%d} to {t1:%Y-%m-%d}) leaves the validity of "
                        f"{self.environment.magnetic_model} ({start:%Y-%m-%d} to {end:%Y-%m-%d}) — "
                        "move the epoch", "epoch.utc")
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
        data["spacecraft"]["file"] = self._file_digests[self.spacecraft.file]
        if self.environment.atmosphere_table is not None:
            data["environment"]["atmosphere_table"] = self._file_digests[self.environment.atmosphere_table]
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(canonical.encode()).hexdigest()


# --------------------------------------------------------------------------- errors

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


# --------------------------------------------------------------------------- schema walk

def _unwrap(annotation: Any) -> Any:
    """Strip Annotated/Optional from a field type."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            annotation = args[0] if len(args) == 1 else annotation
            if len(args) != 1:
                return annotation
        else:
            return annotation


_FREE = object()  # marker: a free-form table, any key below is accepted


def _child(node: Any, key: str) -> tuple[bool, Any]:
    """(exists, child node) of one key path step in the schema."""
    if node is _FREE:
        return True, _FREE
    if isinstance(node, type) and issubclass(node, BaseModel):
        field = node.model_fields.get(key)
        if field is None:
            return False, None
        return True, _node_of(field.annotation)
    origin = typing.get_origin(node)
    if origin is list and key.isdigit():
        return True, _node_of(typing.get_args(node)[0])
    if origin is dict:
        return True, _node_of(typing.get_args(node)[1])
    return False, None


def _node_of(annotation: Any) -> Any:
    node = _unwrap(annotation)
    if node is Any or (typing.get_origin(node) is dict and _unwrap(typing.get_args(node)[1]) is Any):
        return _FREE
    return node


def _keys_at(node: Any) -> list[str]:
    if isinstance(node, type) and issubclass(node, BaseModel):
        return list(node.model_fields)
    return []


def _suggest(key: str, allowed: Sequence[str]) -> str:
    """A "did you mean" hint: synonyms, same stem with another unit suffix, then similarity."""
    if key in _SYNONYMS and _SYNONYMS[key] in allowed:
        return _SYNONYMS[key]
    stem = key.rsplit("_", 1)[0] if "_" in key else key
    same_stem = [k for k in allowed if k != key and (k.rsplit("_", 1)[0] == stem or k == stem)]
    if same_stem:
        return same_stem[0]
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    return close[0] if close else ""


def schema_key_paths() -> list[str]:
    """Every documented key path of the schema ("run.duration_s", "fsw.burns.N.kind", ...)."""
    paths: list[str] = []

    def walk(node: Any, prefix: str) -> None:
        for key in _keys_at(node):
            child = _node_of(node.model_fields[key].annotation)
            path = f"{prefix}{key}"
            if typing.get_origin(child) is list and isinstance(
                    _unwrap(typing.get_args(child)[0]), type) and issubclass(
                    _unwrap(typing.get_args(child)[0]), BaseModel):
                paths.append(path)
                walk(_unwrap(typing.get_args(child)[0]), f"{path}.N.")
            elif isinstance(child, type) and issubclass(child, BaseModel):
                walk(child, f"{path}.")
            else:
                paths.append(path)

    walk(Scenario, "")
    return paths


# --------------------------------------------------------------------------- loading

def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario file; raise ScenarioError listing every problem.

    ``overrides`` are the CLI's repeatable ``--set path.to.key=value``: the value is read
    as a TOML literal (``10``, ``1.5e-4``, ``true``, ``[1, 0, 0]``, ``"text"``), or taken
    as a plain string when it is not one, and applied to the raw table before validation;
    an empty value (``orbit.altitude_km=``) removes the key.
    """
    path = Path(path)
    source = str(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(source, [Problem("", f"file not found: {path}")]) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, [Problem("", f"not valid TOML: {exc}")]) from None
    raw.setdefault("run", {})
    if isinstance(raw["run"], dict):
        raw["run"].setdefault("name", re.sub(r"[^A-Za-z0-9_.\-]", "_", path.stem))
    scenario = validate_scenario(raw, overrides, source=source, scenario_dir=path.resolve().parent)
    scenario._source = path.resolve()
    return scenario


def validate_scenario(raw: dict[str, Any], overrides: Sequence[str] = (), *, source: str = "<dict>",
                      scenario_dir: Path | None = None) -> Scenario:
    """Validate a raw scenario table (as tomllib returns it) after applying ``overrides``."""
    raw = _deep_copy(raw)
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


def _deep_copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v) for v in value]
    return value


def _parse_literal(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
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


_VECTOR_KEYS = ("r_eci_m", "v_eci_mps", "w_body_degps", "pointing_error_rsw_deg", "q_ib")


def _describe_input(value: Any) -> str:
    kind = {str: "text", bool: "a boolean", int: "an integer", float: "a number",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    shown = repr(value) if not isinstance(value, (dict, list)) or len(repr(value)) < 60 else "..."
    return f"{kind} {shown}"


def _unit_of(key: str) -> str:
    for suffix, word in sorted(_UNIT_WORDS.items(), key=lambda kv: -len(kv[0])):
        if key.endswith(suffix):
            return f" in {word}"
    return ""


def _problem(err: Any, set_by: dict[str, str]) -> Problem:
    """Turn one pydantic error into a Problem naming the key path and the fix."""
    loc = [str(p) for p in err["loc"]]
    kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    key = loc[-1] if loc else ""
    unit = _unit_of(key)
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
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values()))
        message = f"{value!r} is out of range — expected a value {op} {bound}{unit}"
    elif kind == "literal_error":
        message = f"{value!r} is not allowed — expected one of {ctx.get('expected')}"
    elif kind in ("too_short", "too_long"):
        wanted = {"q_ib": "4 numbers [w, x, y, z]"}.get(key, "3 numbers [x, y, z]") if key in _VECTOR_KEYS \
            else f"at least {ctx.get('min_length')} item(s)"
        message = f"expected {wanted}, got {ctx.get('actual_length')}"
    elif kind == "string_pattern_mismatch":
        message = f"{value!r} has characters that are not allowed — use letters, digits, _ . -"
    else:
        message = err["msg"]
    path = ".".join(loc)
    origin = set_by.get(path)
    if origin is not None:
        message += f" (from --set {origin})"
    return Problem(path, message)
