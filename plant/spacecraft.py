"""Spacecraft specification: the frozen description of one spacecraft, read from TOML.

A `SpacecraftSpec` is everything about the vehicle that does not change during a run
(the MjModel of our own code): the bus box and its faces, deployable plates, reaction
wheels, thrusters with their propellant, magnetorquers. It is validated once, when
loaded (an unknown key, a wrong type, NaN or infinity, or a value outside what a small
spacecraft can have is refused with the key path named, before any model is built),
and it computes its own mass properties as a function of the propellant
left, which is the reference the MuJoCo model is checked against.

Body frame: origin at the geometric centre of the bus box, +z along the long axis.
All positions are body-frame metres from that origin.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]

# Limits of what this bench flies (CubeSats and small satellites): generous bounds
# that refuse nonsense (a mistyped exponent, a value in the wrong unit) before MuJoCo
# sees it, never a real design. Positions and sizes: within 10 m of the bus centre.
MAX_EXTENT_M = 10.0
MAX_MASS_KG = 1000.0
# The tachometer frames carry wheel speeds up to 1638 rad/s (protocols DBC, WHEEL_SPEED
# w_0..w_5: 16 bits at 0.05 rad/s) and at most six wheels; CubeSat wheels run below
# 10 000 rpm (1047 rad/s).
MAX_WHEEL_SPEED_RADPS = 1500.0
MAX_WHEELS = 6

Position = Annotated[list[Annotated[float, Field(ge=-MAX_EXTENT_M, le=MAX_EXTENT_M)]],
                     Field(min_length=3, max_length=3)]
Mass = Annotated[float, Field(ge=0.0, le=MAX_MASS_KG)]


def _unit_vector(v: list[float]) -> list[float]:
    n = math.sqrt(sum(x * x for x in v))
    if not math.isfinite(n):
        raise ValueError("components are too large to be a direction — give e.g. [0, 0, 1]")
    if n < 1e-9:
        raise ValueError("must be a non-zero vector")
    return [x / n for x in v]


class _Strict(BaseModel):
    # strict: "4" is not a number; allow_inf_nan=False: TOML's nan and inf are refused
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class SurfaceSpec(_Strict):
    """Aerodynamic and optical properties of a surface."""

    accommodation: float = Field(1.0, ge=0.0, le=1.0, description="energy accommodation coefficient (Sentman)")
    wall_temperature_K: float = Field(300.0, gt=0.0, le=5000.0)
    absorbed: float = Field(0.7, ge=0.0, le=1.0)
    specular: float = Field(0.1, ge=0.0, le=1.0)
    diffuse: float = Field(0.2, ge=0.0, le=1.0)
    aero_model: Literal["sentman", "specular"] = "sentman"

    @model_validator(mode="after")
    def _fractions_sum_to_one(self):
        total = self.absorbed + self.specular + self.diffuse
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"absorbed + specular + diffuse must equal 1 (got {total:.6g})")
        return self


class PlateSpec(_Strict):
    """A flat plate: a deployable panel, a wing or a drag fin."""

    name: str
    area_m2: float = Field(gt=0.0, le=100.0)
    normal: Vec3
    cp_m: Position = Field(description="centre of pressure, body frame")
    hinge_m: Position | None = None
    two_sided: bool = True
    mass_kg: Mass = 0.0
    surface: SurfaceSpec | None = None  # None: the bus surface

    _unit = field_validator("normal")(lambda v: _unit_vector(v))


class WheelSpec(_Strict):
    name: str
    axis: Vec3
    position_m: Position = [0.0, 0.0, 0.0]
    rotor_inertia_kgm2: float = Field(gt=0.0, le=10.0, description="about the spin axis")
    transverse_inertia_kgm2: float | None = Field(None, gt=0.0, le=10.0)
    mass_kg: Mass = 0.13
    max_torque_Nm: float = Field(gt=0.0, le=10.0)
    max_speed_radps: float = Field(gt=0.0, le=MAX_WHEEL_SPEED_RADPS)
    coulomb_friction_Nm: float = Field(0.0, ge=0.0, le=10.0)
    viscous_friction_Nmps: float = Field(0.0, ge=0.0, le=10.0, description="N*m per rad/s")
    torque_resolution_Nm: float = Field(0.0, ge=0.0, le=10.0)

    _unit = field_validator("axis")(lambda v: _unit_vector(v))


class ThrusterSpec(_Strict):
    name: str
    position_m: Position
    direction: Vec3 = Field(description="direction of the force on the spacecraft, body frame")
    misalignment_deg: float = Field(0.0, ge=0.0, le=90.0)
    misalignment_azimuth_deg: float = Field(0.0, ge=-360.0, le=360.0)
    thrust_min_N: float = Field(0.0, ge=0.0, le=100.0)
    thrust_max_N: float = Field(gt=0.0, le=100.0)
    isp_s: float = Field(gt=0.0, le=1.0e5)
    noise_frac: float = Field(0.0, ge=0.0, lt=1.0, description="uniform +/- fraction of the command")
    ramp_up_s: float = Field(0.0, ge=0.0, le=1.0e4)
    ramp_down_s: float = Field(0.0, ge=0.0, le=1.0e4)
    min_impulse_bit_Ns: float = Field(0.0, ge=0.0, le=1.0e3)
    propellant_kg: Mass = 0.0
    tank_position_m: Position = [0.0, 0.0, 0.0]

    _unit = field_validator("direction")(lambda v: _unit_vector(v))

    @model_validator(mode="after")
    def _range(self):
        if self.thrust_min_N > self.thrust_max_N:
            raise ValueError("thrust_min_N must not exceed thrust_max_N")
        return self

    def force_direction_body(self) -> np.ndarray:
        """The actual force direction: the nominal one tilted by the misalignment."""
        d = np.asarray(self.direction, float)
        if self.misalignment_deg == 0.0:
            return d
        # a perpendicular basis, then tilt toward the azimuth by the misalignment angle
        ref = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = np.cross(d, ref)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        az = math.radians(self.misalignment_azimuth_deg)
        tilt = math.radians(self.misalignment_deg)
        return math.cos(tilt) * d + math.sin(tilt) * (math.cos(az) * e1 + math.sin(az) * e2)


class MagnetorquerSpec(_Strict):
    # per axis, >= 0 (0: no rod on that axis); CubeSat rods give 0.1-2 A m^2
    max_dipole_Am2: Annotated[list[Annotated[float, Field(ge=0.0, le=100.0)]],
                              Field(min_length=3, max_length=3)] = [0.2, 0.2, 0.2]


class BusSpec(_Strict):
    size_m: Vec3 = [0.1, 0.1, 0.3405]
    dry_mass_kg: float = Field(gt=0.0, le=MAX_MASS_KG,
                               description="everything but propellant, wheels and plates included")
    com_offset_m: Position = Field([0.0, 0.0, 0.0], description="centre of mass of the dry structure, body frame")
    inertia_kgm2: list[list[float]] | None = Field(
        None, description="dry inertia about the dry centre of mass, body axes (3x3); computed when absent")
    faces: bool = Field(True, description="generate the six bus faces as plates")
    surface: SurfaceSpec = SurfaceSpec()

    @field_validator("size_m")
    @classmethod
    def _positive(cls, v):
        if min(v) <= 0 or max(v) > 2.0 * MAX_EXTENT_M:
            raise ValueError(f"every box dimension must be positive and at most {2.0 * MAX_EXTENT_M:g} m")
        return v

    @field_validator("inertia_kgm2")
    @classmethod
    def _inertia(cls, v):
        if v is None:
            return v
        if len(v) != 3 or any(len(row) != 3 for row in v):
            raise ValueError("inertia must be a symmetric 3x3 matrix")
        a = np.asarray(v, float)
        if np.abs(a).max() > 1.0e4:
            raise ValueError("inertia entries must be within 1e4 kg m^2 (a small spacecraft: a few kg m^2)")
        if a.shape != (3, 3) or not np.allclose(a, a.T, atol=1e-12):
            raise ValueError("inertia must be a symmetric 3x3 matrix")
        if np.linalg.eigvalsh(a).min() <= 0:
            raise ValueError("inertia must be positive definite")
        return v


class SpacecraftSpec(_Strict):
    name: str = "spacecraft"
    description: str = ""
    bus: BusSpec
    plates: list[PlateSpec] = []
    wheels: Annotated[list[WheelSpec], Field(max_length=MAX_WHEELS)] = []
    thrusters: list[ThrusterSpec] = []
    magnetorquers: MagnetorquerSpec | None = None

    @model_validator(mode="after")
    def _mass_budget(self):
        parts = sum(w.mass_kg for w in self.wheels) + sum(p.mass_kg for p in self.plates)
        if parts >= self.bus.dry_mass_kg:
            raise ValueError(f"wheels and plates ({parts:.4g} kg, wheels.N.mass_kg + plates.N.mass_kg) weigh "
                             f"more than the dry mass (bus.dry_mass_kg = {self.bus.dry_mass_kg:.4g} kg) — "
                             "expected a dry mass that includes them")
        return self

    # ---- derived geometry -------------------------------------------------

    @property
    def propellant_kg(self) -> float:
        return sum(t.propellant_kg for t in self.thrusters)

    @property
    def dry_mass_kg(self) -> float:
        """Mass without propellant, wheels included (kg): the dry parts summed in the
        order `mass_properties` sums them, so dry + tank shares gives its mass exactly."""
        return sum(p[0] for p in self._dry_parts(True))

    def all_plates(self) -> "PlateArrays":
        """Every plate of the vehicle as arrays: bus faces first, then deployables."""
        rows = []
        if self.bus.faces:
            hx, hy, hz = (0.5 * s for s in self.bus.size_m)
            sx, sy, sz = self.bus.size_m
            for n, c, a in (((1, 0, 0), (hx, 0, 0), sy * sz), ((-1, 0, 0), (-hx, 0, 0), sy * sz),
                            ((0, 1, 0), (0, hy, 0), sx * sz), ((0, -1, 0), (0, -hy, 0), sx * sz),
                            ((0, 0, 1), (0, 0, hz), sx * sy), ((0, 0, -1), (0, 0, -hz), sx * sy)):
                rows.append((a, n, c, False, self.bus.surface))
        for p in self.plates:
            rows.append((p.area_m2, p.normal, p.cp_m, p.two_sided, p.surface or self.bus.surface))
        return PlateArrays.from_rows(rows)

    # ---- mass properties --------------------------------------------------

    def structure_mass_kg(self) -> float:
        """Dry mass less wheels and plates: the box structure."""
        return self.bus.dry_mass_kg - sum(w.mass_kg for w in self.wheels) - sum(p.mass_kg for p in self.plates)

    def wheel_inertia_body(self, w: WheelSpec) -> np.ndarray:
        """Rotor inertia tensor of one wheel about its own centre, body axes."""
        a = np.asarray(w.axis, float)
        jt = w.transverse_inertia_kgm2 if w.transverse_inertia_kgm2 is not None else 0.5 * w.rotor_inertia_kgm2
        return jt * (np.eye(3) - np.outer(a, a)) + w.rotor_inertia_kgm2 * np.outer(a, a)

    def _propellant_parts(self, propellant_kg: float):
        """Propellant as point masses at the tanks, shared in proportion to the loads."""
        total = self.propellant_kg
        out = []
        for t in self.thrusters:
            mp = propellant_kg * (t.propellant_kg / total) if total > 0 else 0.0
            if mp > 0:
                out.append((mp, np.asarray(t.tank_position_m, float), np.zeros((3, 3))))
        return out

    def _dry_parts(self, include_wheels: bool):
        """(mass, position, own inertia about own centre) of the dry parts."""
        if self.bus.inertia_kgm2 is not None:
            # the given dry inertia already holds the wheels and plates
            m = self.bus.dry_mass_kg
            c = np.asarray(self.bus.com_offset_m, float)
            i = np.asarray(self.bus.inertia_kgm2, float)
            if include_wheels:
                return [(m, c, i)]
            parts = [(m, c, i)]
            for w in self.wheels:  # remove each wheel: negative mass at its place
                parts.append((-w.mass_kg, np.asarray(w.position_m, float), -self.wheel_inertia_body(w)))
            return parts
        ms = self.structure_mass_kg()
        sx, sy, sz = self.bus.size_m
        parts = [(ms, np.asarray(self.bus.com_offset_m, float),
                  ms / 12.0 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2]))]
        parts += [(p.mass_kg, np.asarray(p.cp_m, float), np.zeros((3, 3))) for p in self.plates if p.mass_kg > 0]
        if include_wheels:
            parts += [(w.mass_kg, np.asarray(w.position_m, float), self.wheel_inertia_body(w)) for w in self.wheels]
        return parts

    def mass_properties(self, propellant_kg: float | None = None, include_wheels: bool = True):
        """Mass (kg), centre of mass (body, m) and inertia about the CoM (kg m^2, body axes).

        With `include_wheels=False` the wheels are left out (the MuJoCo wheel bodies
        carry them); the result is then that of the spacecraft body alone.
        """
        if propellant_kg is None:
            propellant_kg = self.propellant_kg
        parts = self._dry_parts(include_wheels) + self._propellant_parts(propellant_kg)
        m = sum(p[0] for p in parts)
        com = sum(p[0] * p[1] for p in parts) / m
        inertia = np.zeros((3, 3))
        for mi, ri, ii in parts:
            d = ri - com
            inertia += ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
        return m, com, inertia


class PlateArrays:
    """All plates as contiguous arrays, the form the force kernels take."""

    __slots__ = ("area_m2", "normal_body", "cp_body_m", "two_sided", "accommodation",
                 "wall_temperature_K", "absorbed", "specular", "diffuse", "specular_aero")

    @classmethod
    def from_rows(cls, rows) -> "PlateArrays":
        self = cls()
        self.area_m2 = np.array([r[0] for r in rows], float)
        self.normal_body = np.array([r[1] for r in rows], float).reshape(-1, 3)
        self.cp_body_m = np.array([r[2] for r in rows], float).reshape(-1, 3)
        self.two_sided = np.array([r[3] for r in rows], bool)
        s = [r[4] for r in rows]
        self.accommodation = np.array([x.accommodation for x in s], float)
        self.wall_temperature_K = np.array([x.wall_temperature_K for x in s], float)
        self.absorbed = np.array([x.absorbed for x in s], float)
        self.specular = np.array([x.specular for x in s], float)
        self.diffuse = np.array([x.diffuse for x in s], float)
        self.specular_aero = np.array([x.aero_model == "specular" for x in s], bool)
        return self

    def __len__(self) -> int:
        return len(self.area_m2)


class SpecError(ValueError):
    """A spacecraft file that cannot be used; the message names the key path and the fix.

    ``problems``: (key path inside the spec, e.g. "bus.dry_mass_kg" or "" for the whole
    file; what is wrong — what is expected), so a caller can name the key the way its
    user wrote it (a scenario's ``spacecraft.overrides``)."""

    def __init__(self, message: str, problems: list[tuple[str, str]] | None = None):
        super().__init__(message)
        self.problems = list(problems) if problems is not None else [("", message)]


_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}


def shown(value) -> str:
    """A value as an error message shows it: its repr, cut to 60 characters (a number past
    Python's 4300-digit str() limit is named, not converted); the scenario, sensor and
    option checks word their messages with it too."""
    try:
        text = repr(value)
    except ValueError:  # an integer past Python's 4300-digit conversion limit
        return "(a number too long to show)"
    return text if len(text) <= 60 else text[:57] + "..."


def _explain(e: dict) -> str:
    """One pydantic error record in the project's wording: problem — expected ..."""
    kind, ctx, value = e["type"], e.get("ctx") or {}, e.get("input")
    if kind == "finite_number":
        return f"{shown(value)} is not a finite number — expected a finite number"
    if kind in _BOUNDS:
        bound = float(next(iter(ctx.values())))
        return f"{shown(value)} is out of range — expected a value {_BOUNDS[kind]} {bound:g}"
    if kind in ("float_type", "int_type", "bool_type", "string_type", "list_type", "model_type", "dict_type"):
        wanted = {"float_type": "a number", "int_type": "an integer", "bool_type": "true or false",
                  "string_type": "a quoted string", "list_type": "a list [..]", "model_type": "a table",
                  "dict_type": "a table"}[kind]
        return f"expected {wanted}, got {type(value).__name__} {shown(value)}"
    if kind == "missing":
        return "required key is missing — add it"
    if kind == "extra_forbidden":
        return "unknown key — remove it or check its spelling (see the spacecraft files in spacecraft/)"
    if kind in ("too_short", "too_long"):
        return (f"has {ctx.get('actual_length')} item(s) — expected "
                + (f"at least {ctx.get('min_length')}" if kind == "too_short" else f"at most {ctx.get('max_length')}"))
    if kind == "literal_error":
        return f"{shown(value)} is not allowed — expected one of {ctx.get('expected')}"
    if kind == "value_error":
        return str(ctx.get("error", e["msg"]))
    return e["msg"]


def _format_errors(err: ValidationError, source: str) -> SpecError:
    problems = [(".".join(str(p) for p in e["loc"]), _explain(e)) for e in err.errors()]
    lines = [f"{source}: invalid spacecraft specification"]
    lines += [f"  {path or '(top level)'}: {message}" for path, message in problems]
    return SpecError("\n".join(lines), problems)


def spec_from_dict(data: dict, source: str = "<dict>") -> SpacecraftSpec:
    try:
        return SpacecraftSpec.model_validate(data)
    except ValidationError as err:
        raise _format_errors(err, source) from None
    except RecursionError:
        raise SpecError(f"{source}: tables nested too deeply to be a spacecraft specification") from None


def load_spacecraft(path: str | Path, overrides: dict | None = None) -> SpacecraftSpec:
    """Read and validate a spacecraft TOML file; `overrides` is merged on top (nested dicts)."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"spacecraft file not found: {path} (give a path to a TOML file, e.g. spacecraft/3u.toml)")
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from None
    except UnicodeDecodeError as err:
        raise SpecError(f"{path}: not UTF-8 text (byte at offset {err.start}) — save it as UTF-8") from None
    except (OSError, ValueError, RecursionError) as err:
        raise SpecError(f"{path}: cannot read it as TOML: {err}") from None
    if overrides:
        data = _merge(data, overrides)
    return spec_from_dict(data, str(path))


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out
