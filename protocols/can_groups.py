"""Assemblers of the multi-frame samples: the GPS group, the IMU pair, the CSS pair.

It owns which frames make one sample (``GroupSpec``: an opener, then its members in
the same tick, optionally matched on a signal such as the IMU pair's ``seq``), the
completed sample (``GroupSample``) and the assembler that joins decoded frames into
samples and counts what it could not join (``GroupAssembler``).  It works on the
``DecodedFrame`` records of ``protocols.can_codec`` and never touches bytes.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping

if TYPE_CHECKING:
    from protocols.can_codec import DecodedFrame


@dataclass(frozen=True, slots=True)
class GroupSpec:
    """A multi-frame sample: ``opener`` first, then ``members`` in the same tick.

    ``match_signal`` (if set) must carry the same value in every frame of the
    group (e.g. the IMU pair's ``seq``).
    """

    name: str
    opener: str
    members: tuple[str, ...]
    match_signal: str | None = None


GPS_GROUP = GroupSpec("GPS", "GPS_TIME", ("GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ"))
IMU_GROUP = GroupSpec("IMU", "GYRO", ("ACCEL",), match_signal="seq")
CSS_GROUP = GroupSpec("CSS", "CSS_A", ("CSS_B",), match_signal="seq")
GROUPS = (GPS_GROUP, IMU_GROUP, CSS_GROUP)


@dataclass(frozen=True, slots=True)
class GroupSample:
    """A completed group: frames by message name, in arrival order."""

    group: str
    frames: Mapping[str, DecodedFrame]

    def merged(self) -> dict[str, int]:
        """All raw signals of the group in one dict, keyed ``MESSAGE.signal``."""
        return {f"{n}.{k}": v for n, f in self.frames.items() for k, v in f.signals.items()}


@dataclass
class GroupAssembler:
    """Joins the frames of one ``GroupSpec`` arriving within one tick.

    Feed every decoded frame (and SYNC, which closes the tick) to ``push``;
    it returns a ``GroupSample`` when the group is complete.  ``stats``:
    ``complete``, ``incomplete`` (group opened but not completed before the
    next opener or SYNC), ``orphan`` (member frame with no open group),
    ``mismatch`` (member whose ``match_signal`` differs), ``duplicate``.
    """

    spec: GroupSpec
    stats: Counter = field(default_factory=Counter)
    _open: dict | None = field(default=None, init=False, repr=False)

    def push(self, frame: DecodedFrame) -> GroupSample | None:
        spec = self.spec
        if frame.name == "SYNC":
            self._close_incomplete()
            return None
        if frame.name == spec.opener:
            self._close_incomplete()
            self._open = {frame.name: frame}
        elif frame.name in spec.members:
            if self._open is None:
                self.stats["orphan"] += 1
                return None
            if frame.name in self._open:
                self.stats["duplicate"] += 1
                return None
            if spec.match_signal is not None and (
                    frame.signals.get(spec.match_signal)
                    != self._open[spec.opener].signals.get(spec.match_signal)):
                self.stats["mismatch"] += 1
                return None
            self._open[frame.name] = frame
        else:
            return None
        if len(self._open) == 1 + len(spec.members):
            done = GroupSample(spec.name, MappingProxyType(self._open))
            self._open = None
            self.stats["complete"] += 1
            return done
        return None

    def _close_incomplete(self) -> None:
        if self._open is not None:
            self.stats["incomplete"] += 1
            self._open = None

