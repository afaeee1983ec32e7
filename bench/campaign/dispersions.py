"""Dispersions: what a campaign may vary and how one value is drawn.

A dispersion is a scenario key (as `--set` takes it) and a distribution, written
`KIND(args)` on the command line (`normal(0.0, 0.5)`, `uniform(0, 15)`,
`grid(0, 5, 10, 15)`) or as a `[[vary]]` table of a campaign file. Scalar kinds:
normal (sigma is one standard deviation; `low`/`high` truncate it), uniform,
loguniform, choice, grid (full factorial with the other grids). Vector kinds keep the
physics valid: `inertia` perturbs the principal moments and turns the principal axes
by a random rotation, then checks positive-definiteness and the triangle inequality;
`rotation` turns an attitude quaternion or a rotation vector (deg) by a random
rotation; `cone` tilts a unit direction uniformly within a cone or by a 1σ tilt; `box` moves a point
uniformly within a box. Values are in the unit of the key. Every check of a
dispersion's own arguments happens in `parse_*`; the draws are pure functions of the
generator handed in (seeded by the campaign, never here).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.special import ndtr, ndtri

from bench.scenario.fsw import inertia_problem  # one check of a physical tensor, shared with [fsw.knowledge]

SCALAR_KINDS = ("normal", "uniform", "loguniform", "choice", "grid")
VECTOR_KINDS = ("inertia", "rotation", "cone", "box")
KINDS = SCALAR_KINDS + VECTOR_KINDS

# how often an inertia draw may be redrawn before the dispersion is called too wide
_INERTIA_TRIES = 1000
# eigenvalues below this fraction of the largest one count as not positive-definite
# (as bench.scenario.fsw.inertia_problem)
_PD_RTOL = 1e-9


class DispersionError(ValueError):
    """A dispersion that cannot be drawn; the message starts with the key."""


@dataclass(frozen=True)
class Dispersion:
    key: str
    kind: str
    args: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.args.items())
        return f"{self.key}={self.kind}({inner})"

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "dist": self.kind, **self.args}


# ------------------------------------------------------------------------------ parsing

# positional arguments of each kind, in order (choice and grid take their values)
_POSITIONAL = {
    "normal": ("mean", "sigma"), "uniform": ("low", "high"), "loguniform": ("low", "high"),
    "inertia": ("sigma_frac", "angle_deg"), "rotation": ("sigma_deg",), "cone": ("half_angle_deg",),
    "box": ("half",),
}
_ALLOWED = {
    "normal": {"mean", "sigma", "low", "high"}, "uniform": {"low", "high"}, "loguniform": {"low", "high"},
    "choice": {"values", "weights"}, "grid": {"values"}, "inertia": {"sigma_frac", "angle_deg"},
    "rotation": {"sigma_deg", "angle_deg"}, "cone": {"half_angle_deg", "sigma_deg"}, "box": {"half"},
}


def parse_text(item: str) -> Dispersion:
    """`KEY=KIND(args)` from the command line's `--vary`."""
    if "=" not in item:
        raise DispersionError(f"--vary {item!r}: expected KEY=KIND(args), e.g. "
                              "orbit.inclination_deg=normal(45.0, 0.1)")
    key, text = (s.strip() for s in item.split("=", 1))
    if not key:
        raise DispersionError(f"--vary {item!r}: no key before '='")
    try:
        node = ast.parse(text, mode="eval").body
    except SyntaxError:
        node = None
    if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Name):
        raise DispersionError(f"{key}: {text!r} is not KIND(args) — e.g. normal(45.0, 0.1), uniform(0, 15), "
                              f"grid(0, 5, 10, 15); kinds: {', '.join(KINDS)}")
    kind = node.func.id
    if kind not in KINDS:
        raise DispersionError(f"{key}: {kind!r} is not a dispersion kind — kinds: {', '.join(KINDS)}")
    try:
        args = [ast.literal_eval(a) for a in node.args]
        kwargs = {k.arg: ast.literal_eval(k.value) for k in node.keywords}
    except (ValueError, SyntaxError):
        raise DispersionError(f"{key}: the arguments of {text!r} must be numbers, strings or lists") from None
    if kind in ("choice", "grid"):
        if len(args) == 1 and isinstance(args[0], list):
            args = args[0]
        if args:
            kwargs["values"] = list(args)
        args = []
    return parse_table({"key": key, "dist": kind, **_positional(key, kind, args), **kwargs})


def _positional(key: str, kind: str, args: list) -> dict:
    names = _POSITIONAL.get(kind, ())
    if len(args) > len(names):
        raise DispersionError(f"{key}: {kind} takes at most {len(names)} positional argument(s) "
                              f"({', '.join(names) or 'none'}), got {len(args)}")
    return dict(zip(names, args))


def parse_table(table: dict[str, Any]) -> Dispersion:
    """One `[[vary]]` table: key, dist, and the arguments of the kind; checked here."""
    key = table.get("key")
    if not isinstance(key, str) or not key:
        raise DispersionError(f"[[vary]] {table!r}: needs key = \"path.to.key\"")
    kind = table.get("dist")
    if kind not in KINDS:
        raise DispersionError(f"{key}: dist {kind!r} is not one of {', '.join(KINDS)}")
    args = {k: v for k, v in table.items() if k not in ("key", "dist")}
    unknown = set(args) - _ALLOWED[kind]
    if unknown:
        raise DispersionError(f"{key}: {kind} takes {', '.join(sorted(_ALLOWED[kind]))}, "
                              f"not {', '.join(sorted(unknown))}")
    _check_args(key, kind, args)
    return Dispersion(key, kind, args)


def _number(key: str, name: str, value: Any, *, allow_list: bool = False) -> None:
    if allow_list and isinstance(value, list):
        for v in value:
            _number(key, name, v)
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DispersionError(f"{key}: {name} must be a finite number, got {value!r}")


def _check_args(key: str, kind: str, a: dict) -> None:
    def need(*names):
        for n in names:
            if n not in a:
                raise DispersionError(f"{key}: {kind} needs {n}")

    if kind == "normal":
        need("sigma")
        for n in ("mean", "sigma", "low", "high"):
            if n in a:
                _number(key, n, a[n], allow_list=n in ("mean", "sigma"))
        if any(s < 0 for s in np.atleast_1d(a["sigma"])):
            raise DispersionError(f"{key}: sigma = {a['sigma']!r} < 0 — sigma is one standard deviation, >= 0")
        if "low" in a and "high" in a and not a["low"] < a["high"]:
            raise DispersionError(f"{key}: truncation low = {a['low']} is not below high = {a['high']}")
    elif kind in ("uniform", "loguniform"):
        need("low", "high")
        _number(key, "low", a["low"], allow_list=kind == "uniform")
        _number(key, "high", a["high"], allow_list=kind == "uniform")
        if np.any(np.asarray(a["low"], float) > np.asarray(a["high"], float)):
            raise DispersionError(f"{key}: low = {a['low']} is above high = {a['high']}")
        if kind == "loguniform" and not a["low"] > 0:
            raise DispersionError(f"{key}: loguniform needs 0 < low, got low = {a['low']}")
    elif kind in ("choice", "grid"):
        need("values")
        values = a["values"]
        if not isinstance(values, list) or not values:
            raise DispersionError(f"{key}: {kind} needs a non-empty list of values")
        if kind == "grid":
            for v in values:
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise DispersionError(f"{key}: grid values must be numbers, got {v!r} — a grid sweeps a "
                                          "numeric key; use choice for other values")
        if "weights" in a:
            w = a["weights"]
            if (not isinstance(w, list) or len(w) != len(values)
                    or any(isinstance(x, bool) or not isinstance(x, (int, float)) or x < 0 for x in w)
                    or sum(w) <= 0):
                raise DispersionError(f"{key}: weights must be {len(values)} numbers >= 0 with a positive sum")
    elif kind == "inertia":
        need("sigma_frac")
        _number(key, "sigma_frac", a["sigma_frac"])
        _number(key, "angle_deg", a.get("angle_deg", 0.0))
        if a["sigma_frac"] < 0 or a.get("angle_deg", 0.0) < 0:
            raise DispersionError(f"{key}: sigma_frac and angle_deg must be >= 0")
        if a["sigma_frac"] >= 0.3:
            raise DispersionError(f"{key}: sigma_frac = {a['sigma_frac']} — principal moments dispersed by "
                                  "30 % or more (1 sigma) are not a spacecraft any more; give < 0.3")
    elif kind == "rotation":
        if ("sigma_deg" in a) == ("angle_deg" in a):
            raise DispersionError(f"{key}: rotation needs exactly one of sigma_deg (each rotation-vector "
                                  "component normal with this 1 sigma) or angle_deg (this angle, random axis)")
        name = "sigma_deg" if "sigma_deg" in a else "angle_deg"
        _number(key, name, a[name])
        if a[name] < 0:
            raise DispersionError(f"{key}: {name} = {a[name]} < 0")
    elif kind == "cone":
        if ("half_angle_deg" in a) == ("sigma_deg" in a):
            raise DispersionError(f"{key}: cone needs exactly one of half_angle_deg (uniform over the cap) or "
                                  "sigma_deg (the tilt's two components normal with this 1 sigma)")
        if "sigma_deg" in a:
            _number(key, "sigma_deg", a["sigma_deg"])
            if a["sigma_deg"] < 0:
                raise DispersionError(f"{key}: sigma_deg = {a['sigma_deg']} < 0 — sigma is one standard "
                                      "deviation, >= 0")
        else:
            _number(key, "half_angle_deg", a["half_angle_deg"])
            if not 0 <= a["half_angle_deg"] <= 180:
                raise DispersionError(f"{key}: half_angle_deg must be in [0, 180], got {a['half_angle_deg']}")
    elif kind == "box":
        need("half")
        h = a["half"]
        _number(key, "half", h, allow_list=True)
        if any(x < 0 for x in np.atleast_1d(h)) or (isinstance(h, list) and len(h) != 3):
            raise DispersionError(f"{key}: half must be one number or 3 numbers, each >= 0 (the box's half sizes)")


# ------------------------------------------------------------------------------ nominal checks

def check_nominal(d: Dispersion, nominal: Any) -> None:
    """Refuse a dispersion its key's nominal value cannot take (a mean is missing, a grid
    over text, a vector kind on a scalar)."""
    key, kind, a = d.key, d.kind, d.args
    if kind == "grid" and nominal is not None and (isinstance(nominal, bool) or not isinstance(nominal, (int, float))):
        raise DispersionError(f"{key}: grid over a non-numeric key (its value is {nominal!r}) — use choice")
    if kind in ("normal", "uniform", "loguniform") and nominal is not None and (
            isinstance(nominal, (bool, str, dict))):
        raise DispersionError(f"{key}: {kind} draws numbers, but the key holds {nominal!r} — use choice")
    if kind == "normal" and "mean" not in a and not _numeric(nominal):
        raise DispersionError(f"{key}: the scenario gives no number here ({nominal!r}) to centre the normal "
                              "on — give the mean: normal(mean, sigma)")
    if kind == "inertia":
        J = np.asarray(nominal, float) if _matrix(nominal) else None
        if J is None:
            raise DispersionError(f"{key}: inertia needs a 3x3 inertia tensor here, got {nominal!r} — give "
                                  "bus.inertia_kgm2 in the spacecraft file (or --set it) to disperse it")
        problem = inertia_problem(J)
        if problem:
            raise DispersionError(f"{key}: the nominal inertia is not physical ({problem})")
    if kind == "rotation" and not (_vector(nominal, 4) or _vector(nominal, 3)):
        raise DispersionError(f"{key}: rotation turns a quaternion [w, x, y, z] or a rotation vector (deg), "
                              f"got {nominal!r} — with attitude.align, give attitude.q_ib to disperse it")
    if kind == "cone" and not (_vector(nominal, 3) and np.linalg.norm(nominal) > 0):
        raise DispersionError(f"{key}: cone tilts a non-zero 3-vector (a direction), got {nominal!r}")
    if kind == "box" and not _vector(nominal, 3):
        raise DispersionError(f"{key}: box moves a 3-vector (a point), got {nominal!r}")


def _numeric(v: Any) -> bool:
    if isinstance(v, list):
        return bool(v) and all(_numeric(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _vector(v: Any, n: int) -> bool:
    return isinstance(v, (list, tuple)) and len(v) == n and _numeric(list(v))


def _matrix(v: Any) -> bool:
    return isinstance(v, (list, tuple)) and len(v) == 3 and all(_vector(r, 3) for r in v)


# ------------------------------------------------------------------------------ draws

def grid_values(d: Dispersion) -> list:
    return list(d.args["values"])


def draw(d: Dispersion, nominal: Any, rng: np.random.Generator) -> Any:
    """One value of a random dispersion (not grid), as plain Python numbers/lists."""
    a = d.args
    if d.kind == "normal":
        mean = np.asarray(a.get("mean", nominal), float)
        # a scalar mean or sigma on a vector key applies to each component
        shape = np.broadcast_shapes(mean.shape, np.shape(a["sigma"]), _shape_of(nominal))
        mean = np.broadcast_to(mean, shape)
        sigma = np.broadcast_to(np.asarray(a["sigma"], float), shape)
        low, high = a.get("low", -math.inf), a.get("high", math.inf)
        if math.isinf(low) and math.isinf(high):
            x = mean + sigma * rng.standard_normal(mean.shape)
        else:
            # inverse-CDF draw of the truncated normal: exact, one uniform per value
            with np.errstate(divide="ignore", invalid="ignore"):
                lo = ndtr(np.where(sigma > 0, (low - mean) / sigma, -np.inf))
                hi = ndtr(np.where(sigma > 0, (high - mean) / sigma, np.inf))
            if np.any((hi - lo) <= 1e-12) and np.any(sigma > 0):
                raise DispersionError(f"{d.key}: the truncation [{low}, {high}] holds no probability of "
                                      f"normal({mean.tolist()}, {sigma.tolist()})")
            u = rng.random(mean.shape)
            x = np.where(sigma > 0, mean + sigma * ndtri(lo + u * (hi - lo)), mean)
            x = np.clip(x, low, high)
        return _plain(x)
    if d.kind == "uniform":
        low, high = np.asarray(a["low"], float), np.asarray(a["high"], float)
        shape = np.broadcast_shapes(low.shape, high.shape, _shape_of(nominal))
        return _plain(low + (high - low) * rng.random(shape))
    if d.kind == "loguniform":
        return float(math.exp(math.log(a["low"]) + (math.log(a["high"]) - math.log(a["low"])) * rng.random()))
    if d.kind == "choice":
        values = a["values"]
        w = np.asarray(a.get("weights", [1.0] * len(values)), float)
        return values[int(rng.choice(len(values), p=w / w.sum()))]
    if d.kind == "inertia":
        return draw_inertia(np.asarray(nominal, float), a["sigma_frac"], a.get("angle_deg", 0.0), rng,
                            key=d.key).tolist()
    if d.kind == "rotation":
        return draw_rotation(nominal, rng, sigma_deg=a.get("sigma_deg"), angle_deg=a.get("angle_deg"))
    if d.kind == "cone":
        if "sigma_deg" in a:
            return draw_tilt(np.asarray(nominal, float), a["sigma_deg"], rng).tolist()
        return draw_cone(np.asarray(nominal, float), a["half_angle_deg"], rng).tolist()
    if d.kind == "box":
        half = np.broadcast_to(np.asarray(a["half"], float), (3,))
        return _plain(np.asarray(nominal, float) + half * (2.0 * rng.random(3) - 1.0))
    raise DispersionError(f"{d.key}: {d.kind} has no draw (a grid is enumerated, not drawn)")


def _shape_of(nominal: Any) -> tuple:
    return np.shape(nominal) if _numeric(nominal) else ()


def _plain(x: np.ndarray) -> Any:
    return float(x) if np.ndim(x) == 0 else np.asarray(x, float).tolist()


def _small_rotation(rng: np.random.Generator, sigma_deg: float) -> Rotation:
    return Rotation.from_rotvec(np.radians(sigma_deg) * rng.standard_normal(3))


def draw_inertia(J0: np.ndarray, sigma_frac: float, angle_deg: float, rng: np.random.Generator,
                 key: str = "inertia") -> np.ndarray:
    """J = R V diag(l') V^T R^T: principal moments l' = l (1 + sigma_frac n), n ~ N(0, 1)
    per moment, redrawn until positive and within the triangle inequality; principal axes
    V turned by R, a rotation vector with components N(0, angle_deg). Symmetric by
    construction; checked again before it is returned."""
    lam, V = np.linalg.eigh(J0)
    for _ in range(_INERTIA_TRIES):
        l_new = lam * (1.0 + sigma_frac * rng.standard_normal(3))
        s = np.sort(l_new)
        if s[0] > _PD_RTOL * s[2] and s[2] <= s[0] + s[1]:
            break
    else:
        raise DispersionError(f"{key}: no physical inertia in {_INERTIA_TRIES} draws with sigma_frac = "
                              f"{sigma_frac} (moments {lam.tolist()}) — narrow the dispersion")
    R = _small_rotation(rng, angle_deg).as_matrix() @ V if angle_deg > 0 else V
    J = R @ np.diag(l_new) @ R.T
    J = 0.5 * (J + J.T)
    problem = inertia_problem(J)
    if problem:
        raise DispersionError(f"{key}: drawn inertia is not physical ({problem})")
    return J


def draw_rotation(nominal, rng: np.random.Generator, *, sigma_deg=None, angle_deg=None) -> list:
    """The nominal attitude turned by a random body-frame rotation: rotation-vector
    components N(0, sigma_deg), or exactly angle_deg about a uniformly random axis.
    A quaternion [w, x, y, z] (body -> inertial) comes back as one (q0 ⊗ dq, w >= 0);
    a rotation vector in degrees as the composed rotation vector in degrees."""
    if sigma_deg is not None:
        dR = _small_rotation(rng, sigma_deg)
    else:
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        dR = Rotation.from_rotvec(np.radians(angle_deg) * axis)
    nom = list(nominal)
    if len(nom) == 4:
        w, x, y, z = nom
        q = (Rotation.from_quat([x, y, z, w]) * dR).as_quat()  # scipy: scalar last
        q = np.array([q[3], q[0], q[1], q[2]])
        return (q if q[0] >= 0 else -q).tolist()
    R0 = Rotation.from_rotvec(np.radians(np.asarray(nom, float)))
    return np.degrees((R0 * dR).as_rotvec()).tolist()


def draw_cone(d0: np.ndarray, half_angle_deg: float, rng: np.random.Generator) -> np.ndarray:
    """A unit direction uniform over the spherical cap of half-angle h around d0
    (cos(theta) uniform in [cos h, 1], azimuth uniform), with the norm of d0."""
    n = float(np.linalg.norm(d0))
    u = d0 / n
    cos_t = 1.0 - rng.random() * (1.0 - math.cos(math.radians(half_angle_deg)))
    phi = 2.0 * math.pi * rng.random()
    ref = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    return n * (cos_t * u + sin_t * (math.cos(phi) * e1 + math.sin(phi) * e2))


def draw_tilt(d0: np.ndarray, sigma_deg: float, rng: np.random.Generator) -> np.ndarray:
    """d0 tilted by a small rotation whose two components across d0 are N(0, sigma_deg)
    each (the component along d0 turns nothing): a direction known to 1 sigma per axis,
    the tilt angle Rayleigh-distributed with mode sigma_deg. Keeps the norm of d0."""
    n = float(np.linalg.norm(d0))
    u = d0 / n
    ref = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    a1, a2 = np.radians(sigma_deg) * rng.standard_normal(2)
    return n * Rotation.from_rotvec(a1 * e1 + a2 * e2).apply(u)
