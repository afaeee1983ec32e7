"""A seeded frame-dropping bus for tests of the lockstep handshake.

It owns ``LossyBus``, a python-can bus wrapped around another that drops a chosen
fraction of the frames of given ids, on send or on receive, from a seeded random
stream, and counts what it dropped: the loss the handshake must survive, made
reproducible.
"""
from __future__ import annotations

import time
from collections import Counter
from typing import Iterable, Sequence

import can
import numpy as np

class LossyBus(can.BusABC):
    """Test wrapper dropping a fraction of the frames of given ids, seeded.

    Drops on send (``drop_on='send'``) or on receive; ``stats['dropped']``
    counts drops, and ``stats[name-or-id]`` by arbitration id.  Forwards
    ``send_batch`` frame by frame through the drop decision.
    """

    def __init__(self, inner: can.BusABC, drop_ids: Iterable[int], fraction: float,
                 rng: np.random.Generator, drop_on: str = "send"):
        self.inner = inner
        self.drop_ids = frozenset(drop_ids)
        self.fraction = float(fraction)
        self.rng = rng
        self.drop_on = drop_on
        self.stats = Counter()
        self._inner_batch = getattr(inner, "send_batch", None)
        super().__init__(channel=getattr(inner, "channel_info", "lossy"))

    def _drop(self, msg: can.Message) -> bool:
        if msg.arbitration_id in self.drop_ids and self.rng.random() < self.fraction:
            self.stats["dropped"] += 1
            self.stats[msg.arbitration_id] += 1
            return True
        return False

    def send(self, msg: can.Message, timeout=None) -> None:
        if self.drop_on == "send" and self._drop(msg):
            return
        self.inner.send(msg, timeout)

    def send_batch(self, msgs: Sequence[can.Message]) -> None:
        keep = [m for m in msgs if not (self.drop_on == "send" and self._drop(m))]
        if not keep:
            return
        if self._inner_batch is not None:
            self._inner_batch(keep)
        else:
            for m in keep:
                self.inner.send(m)

    def _recv_internal(self, timeout):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            msg = self.inner.recv(remaining)
            if msg is None:
                return None, False
            if self.drop_on == "recv" and self._drop(msg):
                if deadline is not None and time.monotonic() >= deadline:
                    return None, False
                continue
            return msg, False

    def shutdown(self) -> None:
        super().shutdown()
