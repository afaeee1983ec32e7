"""What every scenario table shares: the strict base model, the error of a cross-field
rule, the shared value types, the physical limits of a run and the Earth constants.

The limits are the states a run can start from and survive: each one says where its
number comes from. They are checked when the scenario is loaded, before any process
starts, so a run never begins in a state the plant or the wire cannot carry.
"""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo
from pydantic_core import PydanticCustomError

REPO_ROOT = Path(__file__).resolve().parents[2]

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

# Lowest starting perigee altitude: the Karman line. The plate forces are free-molecular
# (Sentman), which holds above ~100 km; below it a CubeSat is in its final plunge, and
# the run would start where its own reentry stop (default 120 km) already ends it.
MIN_ALTITUDE_KM = 100.0
# Longest run: about ten years. The geomagnetic models cover five, the seed missions
# at most 60 days; the bound keeps the end instant a representable date.
MAX_DURATION_S = 3.2e8
# Fastest starting body rate, |w|: one turn per second. CubeSat tip-off rates are a few
# deg/s (the quick-start tumbles at 3.9 deg/s) and spin-stabilised ones a few rpm; the
# gyro's wire range is +-0.328 rad/s (18.8 deg/s), so anything faster only saturates it.
MAX_BODY_RATE_DEGPS = 360.0
# Fastest real-time pacing asked for: beyond a million times real time the pacing
# deadlines are below the clock's resolution, i.e. "as fast as possible" (no factor).
MAX_REALTIME_FACTOR = 1.0e6
# Epoch span: ERFA's UTC model (leap seconds, which the time scales need) starts in
# 1960; after 2100 no Earth-orientation or leap-second prediction means anything.
EPOCH_RANGE_UTC = (datetime(1960, 1, 1, tzinfo=timezone.utc), datetime(2100, 1, 1, tzinfo=timezone.utc))


class _Spec(BaseModel):
    """Base of every scenario table: frozen, strict, finite, unknown keys refused.

    `allow_inf_nan=False`: TOML has `nan` and `inf` literals, and no key of a scenario
    means anything with them (every bound below would let NaN through: NaN > 0 is False
    but so is NaN <= 0)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _rule(message: str, key: str | None = None) -> PydanticCustomError:
    """A cross-field problem; ``key`` is appended to the location so the message names it."""
    return PydanticCustomError("scenario_rule", "{message}", {"message": message, "key": key})


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Angle = Annotated[float, Field(ge=-360.0, le=360.0)]
ModeName = Literal["detumble", "sun_point", "nominal", "manoeuvre", "safe"]


def _divides_tick(rate_hz: float, tick_hz: float) -> bool:
    ratio = tick_hz / rate_hz
    return ratio >= 1.0 - 1e-9 and abs(ratio - round(ratio)) < 1e-6


def n_ticks_of(duration_s: float, tick_hz: float) -> int:
    """Ticks a run of ``duration_s`` makes (the tick is a whole number of microseconds)."""
    tick_us = int(round(1e6 / tick_hz))
    return int(round(duration_s * 1e6 / tick_us))


def _resolve_file(value: str, info: ValidationInfo) -> str:
    """Resolve a referenced file: absolute, else beside the scenario file, else the repo root."""
    ctx = info.context or {}
    if not value.strip() or "\x00" in value:
        raise _rule(f"{value!r} is not a file name — give a path relative to the scenario file "
                    "or to the repository root")
    try:
        path = Path(value).expanduser()
    except RuntimeError:  # "~nobody/x": no such user, so no home to expand
        path = Path(value)
    candidates = [path] if path.is_absolute() else [
        Path(ctx.get("scenario_dir", Path.cwd())) / path,
        Path(ctx.get("repo_root", REPO_ROOT)) / path,
    ]
    for candidate in candidates:
        try:
            if candidate.is_file():
                return str(candidate.resolve())
        except OSError:  # a name too long for the file system is simply not there
            continue
    tried = ", ".join(str(c) for c in candidates)
    raise _rule(f"file {value!r} not found (looked at {tried}) — give a path relative to the "
                "scenario file or to the repository root")
