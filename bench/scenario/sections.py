"""The scenario tables a run is built from: [run], [epoch], [orbit], [attitude],
[spacecraft], [environment], [sensors.*], [actuators.*] and [output] ([fsw] has its own
module). Each table is a frozen pydantic model that checks its own keys and the rules
between them; the rules that join two tables live on `Scenario` (bench.scenario.model).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from datetime import date, datetime, timezone
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from bench.scenario.base import (
    EPOCH_RANGE_UTC,
    MAX_BODY_RATE_DEGPS,
    MAX_DURATION_S,
    MAX_REALTIME_FACTOR,
    MIN_ALTITUDE_KM,
    MU_EARTH_M3PS2,
    R_EARTH_EQ_KM,
    Angle,
    Vec3,
    _resolve_file,
    _rule,
    _Spec,
    n_ticks_of,
)
from plant.spacecraft import MAX_EXTENT_M

# --------------------------------------------------------------------------- [run]

def transport_problem(value: str) -> str | None:
    """Why ``value`` is not a python-can transport spec ("auto" or "interface[:channel]"), or None."""
    from can.interfaces import VALID_INTERFACES  # python-can's own list of back-ends

    interface = value.split(":", 1)[0]
    if value == "auto" or interface in VALID_INTERFACES:
        return None
    close = difflib.get_close_matches(interface, sorted(VALID_INTERFACES), n=3)
    hint = f" — did you mean {close[0]!r}?" if close else ""
    return (f"{value!r} is not a python-can interface{hint} — expected \"auto\" or "
            f"\"interface[:channel]\" with interface one of {', '.join(sorted(VALID_INTERFACES))}")


# A run name becomes a folder name (runs/<name>): it must stay one folder below runs/,
# so it starts with a letter, digit or _ (never ".", "..", a hidden name or an option).
RUN_NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$"


class RunSection(_Spec):
    name: Annotated[str, Field(pattern=RUN_NAME_PATTERN, max_length=80,
                               description="run name (letters, digits, _ . -)")]
    description: str = ""
    duration_s: Annotated[float, Field(gt=0.0, le=MAX_DURATION_S, description="simulated duration, s")]
    # SeedSequence takes any size; 2^63 - 1 keeps the seed an int64 wherever it is stored
    seed: Annotated[int, Field(ge=0, le=2**63 - 1, description="root seed of numpy SeedSequence")]
    mode: Literal["hil", "inprocess", "direct"] = "hil"
    fidelity: Literal["6dof", "orbit"] = "6dof"
    # at least one tick per 100 s: the RK4 step must stay far below the ~5400 s LEO period
    tick_hz: Annotated[float, Field(ge=0.01, le=1000.0, description="plant/lockstep tick rate, Hz")] = 10.0
    transport: str = "auto"
    realtime_factor: Annotated[float | None, Field(gt=0.0, le=MAX_REALTIME_FACTOR,
                                                   description="sim s per wall s")] = None
    stop_on_reentry_altitude_km: Annotated[float | None, Field(gt=0.0, le=1000.0)] = 120.0
    stop_on_propellant_exhausted: bool = True
    # end the run ("target_energy") once the orbit's energy (the scenario's own gravity
    # model) is down to the flight software's target orbit's (seed 000 Phase I: the
    # deorbit ends at the Phase II energy)
    stop_on_target_energy: bool = False

    @field_validator("transport")
    @classmethod
    def _known_interface(cls, value: str) -> str:
        problem = transport_problem(value)
        if problem is not None:
            raise _rule(problem)
        return value

    @model_validator(mode="after")
    def _fits_together(self) -> RunSection:
        if self.mode != "hil" and self.transport not in ("auto", "virtual"):
            raise _rule(f"mode {self.mode!r} runs without an external bus, so transport "
                        f"{self.transport!r} would be ignored — set transport = \"auto\" or use mode = \"hil\"",
                        "transport")
        if n_ticks_of(self.duration_s, self.tick_hz) < 1:
            raise _rule(f"{self.duration_s!r} s is shorter than one tick (1/tick_hz = {1.0 / self.tick_hz:g} s): "
                        f"the run would do nothing — expected at least {1.0 / self.tick_hz:g} s", "duration_s")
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
        if parsed.tzinfo is not None and parsed.utcoffset() is None:
            raise _rule(f"{value!s} has no usable time zone — append Z for UTC")
        if parsed.tzinfo is None:
            raise _rule(f"{value!s} has no time zone — append Z for UTC, e.g. \"{parsed.isoformat()}Z\"")
        lo, hi = EPOCH_RANGE_UTC
        try:
            inside = lo <= parsed < hi
        except (OverflowError, ValueError):  # an offset that moves the instant past year 1 or 9999
            inside = False
        if not inside:
            raise _rule(f"{value!s} is outside {lo:%Y}-{hi:%Y} — expected an epoch from {lo:%Y-%m-%d} to "
                        f"{hi:%Y-%m-%d} (the span of the time scales' UTC model)")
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
    altitude_km: Annotated[float | None, Field(ge=MIN_ALTITUDE_KM, le=1.0e5)] = None
    perigee_altitude_km: Annotated[float | None, Field(ge=MIN_ALTITUDE_KM, le=1.0e5)] = None
    apogee_altitude_km: Annotated[float | None, Field(ge=MIN_ALTITUDE_KM, le=1.0e6)] = None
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
        if r - R_EARTH_EQ_KM * 1e3 < MIN_ALTITUDE_KM * 1e3:
            raise _rule(f"|r| = {r:.1f} m is {(r - R_EARTH_EQ_KM * 1e3) / 1e3:.1f} km above the equatorial "
                        f"radius — expected a start at least {MIN_ALTITUDE_KM:g} km up (the plate forces are "
                        "free-molecular)", "r_eci_m")
        if r > 1.0e9:
            raise _rule(f"|r| = {r:.4g} m is beyond the Moon's orbit — expected |r| <= 1e9 m "
                        "(r_eci_m is in metres)", "r_eci_m")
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
        if self.a_km is not None and self.a_km * (1.0 - (self.e or 0.0)) - R_EARTH_EQ_KM < MIN_ALTITUDE_KM:
            perigee = self.a_km * (1.0 - (self.e or 0.0)) - R_EARTH_EQ_KM
            raise _rule(f"perigee altitude a(1-e) - R_E = {perigee:.1f} km — expected at least "
                        f"{MIN_ALTITUDE_KM:g} km (the plate forces are free-molecular)",
                        "e" if self.e else "a_km")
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
    pointing_error_rsw_deg: Annotated[list[Annotated[float, Field(ge=-180.0, le=180.0)]],
                                      Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]

    @model_validator(mode="after")
    def _one_attitude(self) -> AttitudeSection:
        if self.q_ib is not None and self.align is not None:
            raise _rule("both q_ib and align are given — keep one", "align")
        if self.q_ib is not None:
            norm = math.sqrt(sum(c * c for c in self.q_ib))
            if abs(norm - 1.0) > 1e-3:
                raise _rule(f"|q_ib| = {norm:.6f} — expected a unit quaternion [w, x, y, z] "
                            "(norm within 1e-3 of 1)", "q_ib")
        rate = math.sqrt(sum(c * c for c in self.w_body_degps))
        if not rate <= MAX_BODY_RATE_DEGPS:
            raise _rule(f"|w| = {rate:.6g} deg/s — expected at most {MAX_BODY_RATE_DEGPS:g} deg/s (one turn "
                        "a second: CubeSat tip-off rates are a few deg/s, the gyro reads up to 18.8 deg/s)",
                        "w_body_degps")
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
    # above 1 mHz: one sample per 1000 s is already slower than any attitude or orbit loop
    rate_hz: Annotated[float | None, Field(ge=1.0e-3)] = None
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

    @model_validator(mode="after")
    def _known_parameter_sets(self) -> SensorsSection:
        from sensors.params import PARAMETER_SETS  # the emulators' own table of sets

        for name, device in self.devices().items():
            if device.params is not None and device.params not in PARAMETER_SETS[name]:
                known = ", ".join(sorted(PARAMETER_SETS[name]))
                hint = difflib.get_close_matches(device.params, sorted(PARAMETER_SETS[name]), n=1)
                raise _rule(f"{device.params!r} is not a parameter set of the {name} emulator"
                            + (f" — did you mean {hint[0]!r}?" if hint else "")
                            + f" — expected one of {known}", f"sensors.{name}.params")
        return self


# --------------------------------------------------------------------------- [actuators]

class ActuatorSet(_Spec):
    enabled: bool = True
    params: str | None = None
    overrides: dict[str, Any] = {}  # free-form: validated by the plant against the spec


class ThrusterSet(ActuatorSet):
    # Seed thesis 000, section 4.3, eq. 33: actual thrust = command x (1 + U(-0.2 %, +0.2 %)).
    # Below 1: the spec's noise_frac is the same quantity and takes [0, 1).
    thrust_noise_frac: Annotated[float | None, Field(ge=0.0, lt=1.0)] = None
    thrust_noise: Literal["uniform", "gaussian"] = "uniform"
    thrust_bias_frac: Annotated[float | None, Field(ge=-1.0, le=1.0)] = None
    misalignment_deg: Annotated[float | None, Field(ge=0.0, le=90.0)] = None
    # where the thrust acts (body, m), e.g. seed thesis 001's spin-up offsets (§6.2); the
    # spec's bound on positions (plant.spacecraft.MAX_EXTENT_M)
    position_m: Annotated[list[Annotated[float, Field(ge=-MAX_EXTENT_M, le=MAX_EXTENT_M)]],
                          Field(min_length=3, max_length=3)] | None = None


class ActuatorsSection(_Spec):
    wheels: ActuatorSet = ActuatorSet()
    thruster: ThrusterSet = ThrusterSet()
    magnetorquers: ActuatorSet = ActuatorSet()

    @model_validator(mode="after")
    def _implemented(self) -> ActuatorsSection:
        # keys the schema reserves but the plant does not read yet: refused rather than
        # silently ignored (a failed actuator would otherwise fly as a healthy one)
        for name in type(self).model_fields:
            part = getattr(self, name)
            for key, unused in (("enabled", part.enabled is False), ("params", part.params is not None),
                                ("overrides", bool(part.overrides))):
                if unused:
                    raise _rule("is not implemented by the plant yet — remove it (the actuator's values "
                                "are set in the spacecraft file or in spacecraft.overrides)",
                                f"actuators.{name}.{key}")
        th = self.thruster
        if th.thrust_noise != "uniform":
            raise _rule("only \"uniform\" is implemented by the plant's thruster (seed thesis 000, eq. 33)",
                        "actuators.thruster.thrust_noise")
        if th.thrust_bias_frac is not None:
            raise _rule("is not implemented by the plant's thruster yet — remove it",
                        "actuators.thruster.thrust_bias_frac")
        return self


# --------------------------------------------------------------------------- [output]

class OutputSection(_Spec):
    dir: Annotated[str | None, Field(min_length=1)] = None  # None: the CLI's --out, else runs/<run.name>
    truth_rate_hz: Annotated[float, Field(ge=1.0e-3)] = 1.0
    fsw_rate_hz: Annotated[float, Field(ge=1.0e-3)] = 1.0
    plots: bool = True
    can_log: bool = True
    mavlink_tlog: bool = True


