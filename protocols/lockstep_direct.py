"""The lockstep tick without a bus: the ``direct`` run mode's link.

It owns ``DirectLink``, which builds exactly the ``TickInput`` the wire path would
deliver (same frames, same order, same raw integers, configuration frames on the
same schedule) from decoded samples, calls the flight software's cycle and returns
the ``TickResult`` a ``LockstepServer`` would, so a plant loop runs unchanged on
either link.
"""
from __future__ import annotations

from collections import Counter
from types import MappingProxyType
from typing import Callable, Mapping, Sequence

from protocols.can_codec import CanCodec, DecodedFrame
from protocols.lockstep_contract import COMMAND_MESSAGES, ConfigSchedule, OnTick, TickInput, TickResult, command_key

class DirectLink:
    """The ``direct`` run mode: the same tick, without a bus.

    ``step(tick, t_us, samples)`` takes the tick's samples as (message name,
    raw signals) pairs (``burst(t_us, samples)`` gives the same list with the
    BENCH_CONFIG / BENCH_EPOCH frames the schedule adds), builds exactly the ``TickInput`` the wire path would
    deliver (same frames, same order, same raw integers, BENCH_CONFIG /
    BENCH_EPOCH on the same schedule; receive timestamps 0.0), calls the flight
    software's ``on_tick`` and returns a ``TickResult`` from the command frames
    it returns, so a plant loop runs unchanged on either link.
    """

    def __init__(self, codec: CanCodec, on_tick: OnTick, *, tick_us: int,
                 epoch_mjd_day: int = 0, epoch_tod_us: int = 0, run_id: int = 0,
                 status: Callable[[], tuple[int, int]] = lambda: (0, 0)):
        self.codec, self.on_tick, self.status = codec, on_tick, status
        self.tick_us = int(tick_us)
        self._config = ConfigSchedule(self.tick_us, epoch_mjd_day, epoch_tod_us, run_id)
        self._commands: dict = {}
        self.stats = Counter({"contract_violations": 0})   # none possible without a bus

    def take_config_frames(self, t_us: int) -> int:
        """The BENCH_CONFIG / BENCH_EPOCH frames the tick at t_us carries, taken as sent
        (the schedule moves on to the next period, as `step` would) and counted: for a
        fast path that delivers the tick itself."""
        return len(self._config.due(t_us))

    def _frame(self, name: str, raw: Mapping[str, int]) -> DecodedFrame:
        if set(raw) != set(self.codec.signal_names(name)):
            raise ValueError(f"{name}: signals must be exactly {self.codec.signal_names(name)}")
        return DecodedFrame(name, MappingProxyType({k: int(v) for k, v in raw.items()}),
                            self.codec.ids[name], 0.0)

    def step(self, tick: int, t_us: int, samples: Sequence[tuple[str, Mapping[str, int]]] = ()) -> TickResult:
        sync = self._frame("SYNC", {"t_us": t_us, "tick_mod": tick % 65536})
        burst = [self._frame(n, raw) for n, raw in (*self._config.due(t_us), *samples)]
        cmds = list(self.on_tick(TickInput(tick % 65536, t_us, sync, tuple(burst), len(burst))))
        fresh = {}
        for f in cmds:
            # the flight software may answer with frames, or with (name, raw) pairs (no encoding)
            d = self._frame(*f) if isinstance(f, tuple) else self.codec.decode(f)
            if d is None or d.name not in COMMAND_MESSAGES or d.signals["tick_mod"] != tick % 256:
                self.stats["late_frames"] += 1
                continue
            fresh[command_key(d)] = d
        self._commands.update(fresh)
        mode, degraded = self.status()
        ack = self._frame("TICK_ACK", {"t_us": t_us, "fsw_mode": mode, "degraded": degraded,
                                       "n_cmds": len(cmds)})
        self.stats["ticks"] += 1
        self.stats["acked"] += 1
        return TickResult(tick, t_us, True, 1, MappingProxyType(fresh),
                          MappingProxyType(dict(self._commands)), ack)
