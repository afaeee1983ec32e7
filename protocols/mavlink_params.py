"""The MAVLink parameter protocol of the flight software.

It owns the wire's REAL32 (``as_real32``) and the range check every value that
changes the spacecraft goes through (``range_refusal``), the ``ParamTable`` of
flight-software parameters (every value with a range, an optional cross-check and
a set callback, stored as REAL32 so a read-back equals what was sent), and
``ParamService``, the part of ``MavlinkEndpoint`` that serves PARAM_SET,
PARAM_REQUEST_READ and PARAM_REQUEST_LIST against that table (the signature check
and the refusal answers stay in the endpoint's receiving path).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Callable, Mapping

from protocols.mavlink import cubesat as mavlink

F32_MAX = 3.4028234663852886e38


def as_real32(x: float) -> float:
    """``x`` rounded to the wire's REAL32 (beyond its range: ±inf, as a sender's float would be)."""
    x = float(x)
    if math.isfinite(x) and abs(x) > F32_MAX:
        return math.copysign(math.inf, x)
    return struct.unpack("<f", struct.pack("<f", x))[0]


def range_refusal(label: str, value: float, lo: float, hi: float) -> str | None:
    """Why ``value`` may not be used for ``label`` (NaN, ±inf or outside [lo, hi]), or None."""
    value = float(value)
    if math.isfinite(value) and lo <= value <= hi:
        return None
    return f"{label} = {value:.4g} refused: outside [{lo:.4g}, {hi:.4g}]"


@dataclass
class Param:
    value: float
    on_set: Callable[[str, float], None] | None = None
    lo: float = -F32_MAX   # every parameter is finite; a range narrows that
    hi: float = F32_MAX
    param_type: int = mavlink.MAV_PARAM_TYPE_REAL32


class ParamTable:
    """Flight-software parameters: name (<= 16 chars) -> float in [lo, hi], with set callbacks.

    ``check(name, value)`` (optional) refuses values that depend on other parameters
    (e.g. a minimum above its maximum) with a reason text, or returns None."""

    def __init__(self, values: Mapping[str, float] | None = None,
                 check: Callable[[str, float], str | None] | None = None):
        self._p: dict[str, Param] = {}
        self._index: dict[str, int] = {}
        self.check = check
        for k, v in (values or {}).items():
            self.add(k, v)

    def add(self, name: str, value: float, on_set: Callable[[str, float], None] | None = None, *,
            lo: float = -F32_MAX, hi: float = F32_MAX) -> None:
        if not 0 < len(name) <= 16 or not name.isascii():
            raise ValueError(f"MAVLink parameter ids are 1 to 16 ASCII characters: {name!r}")
        if not (lo <= float(value) <= hi):
            raise ValueError(f"parameter {name} = {value!r} lies outside its own range [{lo}, {hi}]")
        self._index[name] = len(self._p)
        self._p[name] = Param(as_real32(value), on_set, float(lo), float(hi))

    def names(self) -> list[str]:
        return list(self._p)

    def get(self, name: str) -> float:
        return self._p[name].value

    def range(self, name: str) -> tuple[float, float]:
        p = self._p[name]
        return p.lo, p.hi

    def index(self, name: str) -> int:
        return self._index[name]

    def __contains__(self, name) -> bool:
        return name in self._p

    def __len__(self) -> int:
        return len(self._p)

    def refusal(self, name: str, value: float) -> str | None:
        """Why ``value`` may not be set (not finite, outside the range as REAL32, refused
        by ``check``), or None."""
        p = self._p[name]
        # compared as the wire's REAL32, so the range's own ends can be sent
        v = as_real32(value)
        why = range_refusal(name, v, as_real32(p.lo), as_real32(p.hi))
        if why is None and self.check is not None:
            why = self.check(name, v)
        return why

    def set(self, name: str, value: float) -> float:
        """Set a parameter (stored as REAL32 like the wire value, so a read-back equals
        what was sent); ValueError with the reason if ``refusal`` refuses it."""
        why = self.refusal(name, value)
        if why is not None:
            raise ValueError(why)
        p = self._p[name]
        p.value = as_real32(value)
        if p.on_set is not None:
            p.on_set(name, p.value)
        return p.value


class ParamService:
    """PARAM_* handling of ``MavlinkEndpoint`` (a mixin: it uses the endpoint's
    ``params``, ``mav``, ``send``, ``stats`` and ``_refuse_write``)."""

    def _param_set(self, msg) -> None:
        name = self._param_name(msg)
        if name is None:
            self._refuse_write("PARAM_SET", msg, "unknown",
                               f"PARAM_SET {param_text(msg.param_id)!r}: no such parameter")
            return
        why = self.params.refusal(name, msg.param_value)
        if why is not None:
            self._refuse_write("PARAM_SET", msg, "range", why)
            return
        try:
            self.params.set(name, msg.param_value)
        except Exception:
            self.stats["handler_error"] += 1
            self._refuse_write("PARAM_SET", msg, "failed", f"PARAM_SET {name} failed")
            return
        self.stats["param_set"] += 1
        self._send_param(name)   # the PARAM_SET reply is the new value

    def _param_name(self, msg) -> str | None:
        pid = param_text(msg.param_id)
        return pid if pid in self.params else None

    def _send_param(self, name: str) -> None:
        self.send(self.mav.param_value_encode(name.encode("ascii"), self.params.get(name),
                                              mavlink.MAV_PARAM_TYPE_REAL32, len(self.params),
                                              self.params.index(name)))


def param_text(pid) -> str:
    if isinstance(pid, (bytes, bytearray)):
        pid = pid.decode("ascii", "replace")
    return str(pid).rstrip("\x00")


def param_id_bytes(pid) -> bytes:
    return (pid if isinstance(pid, (bytes, bytearray)) else str(pid).encode("ascii", "replace"))[:16]
