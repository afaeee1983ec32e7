"""The lockstep handshake between the plant (clock owner) and the flight software.

It owns the tick protocol, identical on every transport: the plant sends SYNC,
(BENCH_CONFIG + BENCH_EPOCH at start and every 10 s of sim time), the tick's
sample frames and TICK_END; the flight software runs one cycle on the frames
received since the previous tick, sends its actuator frames (each carrying
tick_mod mod 256) and TICK_ACK echoing SYNC.t_us.  The plant advances on that
ACK, or after a bounded number of SYNC resends (same t_us) proceeds with the
last commands it holds; a duplicate SYNC makes the flight software resend its
answer without stepping again.  In real-time mode the plant uses absolute
wall-clock deadlines t0 + k*dt/factor and never waits past them.  Both ends
count every loss, retry, late frame and timeout in ``stats``.  ``LossyBus``
is the seeded frame-dropping wrapper the tests use to prove it.

Both ends also check the other's traffic against the contract and count each
breach in ``stats`` under its own key and in the total ``contract_violations``
(the keys are ``SERVER_VIOLATIONS`` and ``CLIENT_VIOLATIONS``).  The plant takes
a command only inside its tick's window (after the tick's SYNC, up to the
TICK_ACK that closes the answer carrying it), once per tick and key; a TICK_ACK
acknowledges only when it echoes the tick's t_us and its n_cmds equals the
command frames of the answer it closes (those since the tick's SYNC or the last
TICK_ACK, a frame repeated unchanged by a resent answer counted once); more
TICK_ACKs for a tick than SYNCs sent for it, commands
for no recent tick or differing from the answer acknowledged, and frames on
the node's own ids are violations, never delivered.  The flight software takes
a SYNC only for a tick after the last one answered (at most ``MAX_TICK_GAP``
ahead, sim time moving forward by at most ``MAX_TICK_US`` a tick); a resend of
the answered tick is answered again, at most ``MAX_ANSWER_RESENDS`` times.
Frames on the node's own ids are seen where the pipe drops them as its own
echo (``FramePipe.stats['own_echo']``): on transports that do not echo a
sender's frames (python-can-remote, protocols.can_hub, socketcan, virtual;
``transport_echoes=False``, the default) each is someone else using the id.

The parts live in the modules beside this one and are importable from here:
``protocols.lockstep_contract`` (limits, violation names, shared records),
``protocols.lockstep_server`` (the plant's end), ``protocols.lockstep_client``
(the flight software's end), ``protocols.lockstep_direct`` (the tick without a
bus) and ``protocols.lossy_bus`` (the seeded lossy bus of the tests).
"""
from __future__ import annotations

from protocols.lockstep_client import LockstepClient
from protocols.lockstep_contract import (CLIENT_VIOLATIONS, COMMAND_MESSAGES, CONFIG_PERIOD_US, MAX_ANSWER_RESENDS,
                                         MAX_TICK_GAP, MAX_TICK_US, SERVER_VIOLATIONS, ConfigSchedule, OnTick,
                                         TickInput, TickResult, command_key)
from protocols.lockstep_direct import DirectLink
from protocols.lockstep_server import LockstepServer
from protocols.lossy_bus import LossyBus

__all__ = ["CLIENT_VIOLATIONS", "COMMAND_MESSAGES", "CONFIG_PERIOD_US", "MAX_ANSWER_RESENDS", "MAX_TICK_GAP",
           "MAX_TICK_US", "SERVER_VIOLATIONS", "ConfigSchedule", "DirectLink", "LockstepClient", "LockstepServer",
           "LossyBus", "OnTick", "TickInput", "TickResult", "command_key"]
