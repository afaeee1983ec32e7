"""The lockstep contract checked at both ends (protocols/lockstep.py), frame by frame.

References: the tick rule of docs/interface.md and the DBC comments of SYNC,
TICK_ACK and the command messages (protocols/cubesat.dbc): commands "after SYNC and
before TICK_ACK", TICK_ACK "last frame of the flight software's answer", n_cmds "the
number of actuator frames sent for this tick before this ack"; the attacks are the
ones reproduced in issue 13 (an unsolicited WHEEL_SPEED_CMD_0 held by the plant,
spoofed TICK_ACKs counted as acknowledged, spoofed SYNCs stepping the flight
software out of order).  Expected counts are exact bookkeeping of the frames each
test puts on the (scripted) bus.
"""
from collections import Counter, deque

import numpy as np
import pytest

from protocols.can_codec import CanCodec
from protocols.lockstep import (CLIENT_VIOLATIONS, MAX_ANSWER_RESENDS, SERVER_VIOLATIONS, LockstepClient,
                                LockstepServer)
from protocols.transport import FramePipe, open_bus

CODEC = CanCodec()
TICK_US = 100_000
# every frame the plant receives ends in exactly one of these (SERVER_FATES) and every
# frame the flight software receives in exactly one of CLIENT_FATES
SERVER_FATES = ("malformed", "commands_received", "duplicate_commands", "commands_repeated", "late_frames",
                "acked", "acks_refused", "own_id_frames", "other_frames")
CLIENT_FATES = ("malformed", "syncs", "duplicate_syncs", "syncs_flooded", "syncs_conflicting",
                "duplicate_syncs_open", "syncs_out_of_order", "orphan_tick_ends", "ticks", "own_id_frames",
                "frames")


class ScriptedPipe:
    """A FramePipe stand-in: what is sent goes to `respond` (the other node), whose
    frames queue up for `recv`; `inject` puts a third party's frames on the bus."""

    def __init__(self, respond=lambda d: []):
        self.respond = respond
        self.inbox: deque = deque()
        self.sent: list = []
        self.received = 0

    def send(self, frames):
        for f in frames:
            self.sent.append(CODEC.decode(f))
            self.inbox.extend(self.respond(CODEC.decode(f)))

    def inject(self, *frames):
        self.inbox.extend(frames)

    def recv(self, timeout=0.0):
        if self.inbox:
            self.received += 1
            return self.inbox.popleft()
        return None


def torque_cmd(t8, torque=100):
    return CODEC.encode("WHEEL_TORQUE_CMD_0", {"torque_0": torque, "torque_1": 0, "torque_2": 0,
                                               "tick_mod": t8, "enable_mask": 7})


def speed_cmd(t8, speed_radps=600.0):
    return CODEC.encode("WHEEL_SPEED_CMD_0", {"speed_0": int(speed_radps / 0.05), "speed_1": 0, "speed_2": 0,
                                              "tick_mod": t8, "enable_mask": 7})


def ack(t_us, n_cmds):
    return CODEC.encode("TICK_ACK", {"t_us": t_us, "fsw_mode": 0, "degraded": 0, "n_cmds": n_cmds})


class HonestFsw:
    """Answers every SYNC with one WHEEL_TORQUE_CMD_0 and its TICK_ACK; `before` and
    `between` frames are a spoofer's, placed before the answer or between its command
    and its ACK."""

    def __init__(self):
        self.before, self.between = [], []
        self.answered = 0

    def __call__(self, d):
        if d.name != "SYNC":
            return []
        self.answered += 1
        t8, t_us = d.signals["tick_mod"] % 256, d.signals["t_us"]
        out = [f(t8, t_us) for f in self.before] + [torque_cmd(t8)]
        out += [f(t8, t_us) for f in self.between] + [ack(t_us, 1)]
        self.before, self.between = [], []
        return out


def server_of(pipe):
    return LockstepServer(pipe, CODEC, tick_us=TICK_US, timeout_s=0.01, max_retries=3)


def assert_server_books_every_frame(server, pipe):
    st = server.stats
    assert sum(st[k] for k in SERVER_FATES) == pipe.received
    assert st["contract_violations"] == sum(st[k] for k in SERVER_VIOLATIONS)


def test_clean_answers_have_no_violation_and_deliver_each_command_once():
    fsw = HonestFsw()
    pipe = ScriptedPipe(fsw)
    server = server_of(pipe)
    for k in range(20):
        r = server.step(k, k * TICK_US)
        assert r.acked and r.attempts == 1
        assert list(r.fresh) == ["WHEEL_TORQUE_CMD_0"] and r.fresh["WHEEL_TORQUE_CMD_0"].signals["tick_mod"] == k
    assert server.stats["contract_violations"] == 0 and server.stats["acked"] == 20
    assert_server_books_every_frame(server, pipe)


@pytest.mark.parametrize("t8_offset", [0, 1, 7])
def test_unsolicited_speed_command_between_ticks_is_a_violation_and_not_delivered(t8_offset):
    """Issue 13: one WHEEL_SPEED_CMD_0 (600 rad/s) sent between ticks was held by the
    plant for the rest of the run.  Whatever tick_mod it names (the next tick's
    included), it arrived outside every tick's window."""
    pipe = ScriptedPipe(HonestFsw())
    server = server_of(pipe)
    server.step(0, 0)
    pipe.inject(speed_cmd((1 + t8_offset) % 256))
    for k in range(1, 5):
        r = server.step(k, k * TICK_US)
        assert "WHEEL_SPEED_CMD_0" not in r.commands and r.acked
    assert server.stats["commands_outside_tick"] == 1
    assert server.stats["contract_violations"] == 1
    assert_server_books_every_frame(server, pipe)


def test_foreign_command_inside_the_window_is_not_delivered():
    """A spoofed WHEEL_SPEED_CMD_0 with the right tick_mod inside the window: the fsw's
    TICK_ACK says 1 command, 2 arrived, so that answer is not acknowledged; the SYNC is
    resent, the fsw answers again (1 + ACK) and only that answer is delivered."""
    fsw = HonestFsw()
    pipe = ScriptedPipe(fsw)
    server = server_of(pipe)
    fsw.between = [lambda t8, t_us: speed_cmd(t8)]
    r = server.step(0, 0)
    assert r.acked and r.attempts == 2 and fsw.answered == 2
    assert set(r.commands) == {"WHEEL_TORQUE_CMD_0"}
    assert server.stats["ack_cmd_count_mismatch"] == 1 and server.stats["commands_not_in_answer"] == 1
    assert server.stats["contract_violations"] == 1
    assert_server_books_every_frame(server, pipe)


def test_second_command_of_one_key_in_a_tick_is_a_violation_the_first_stands():
    fsw = HonestFsw()
    pipe = ScriptedPipe(lambda d: [] if d.name != "SYNC" else
                        [torque_cmd(0, 100), torque_cmd(0, -100), ack(0, 2)])
    server = server_of(pipe)
    r = server.step(0, 0)
    assert r.acked and r.fresh["WHEEL_TORQUE_CMD_0"].signals["torque_0"] == 100
    assert server.stats["commands_repeated"] == 1 and server.stats["contract_violations"] == 1
    assert_server_books_every_frame(server, pipe)


def test_spoofed_acks_are_not_counted_as_acknowledged():
    """Issue 13: spoofed TICK_ACKs made 6000 ticks 'acked' of 5026 answered.  A spoofed
    ACK with the wrong n_cmds ahead of the answer is refused (the fsw's closes the tick);
    one for a tick that is not running, or more ACKs than SYNCs sent, are violations.
    Acknowledged ticks equal answered ticks."""
    fsw = HonestFsw()
    pipe = ScriptedPipe(fsw)
    server = server_of(pipe)
    fsw.before = [lambda t8, t_us: ack(t_us, 5)]           # right tick, wrong answer
    r0 = server.step(0, 0)
    assert r0.acked and r0.attempts == 1 and set(r0.fresh) == {"WHEEL_TORQUE_CMD_0"}
    assert server.stats["acks_refused"] == 1 and server.stats["acks_unsolicited"] == 1
    pipe.inject(ack(123_456_789, 1))                        # names no recent tick
    server.step(1, TICK_US)
    fsw.between = []
    r2 = server.step(2, 2 * TICK_US)
    pipe.inject(ack(2 * TICK_US, 1))                        # a second ACK for tick 2 (one SYNC)
    server.step(3, 3 * TICK_US)
    assert r2.acked
    assert server.stats["acks_unsolicited"] == 3
    assert server.stats["acked"] == fsw.answered == 4
    assert server.stats["contract_violations"] == 3
    assert_server_books_every_frame(server, pipe)


def test_a_frame_on_the_plants_own_id_is_a_violation():
    pipe = ScriptedPipe(HonestFsw())
    server = server_of(pipe)
    server.step(0, 0)
    pipe.inject(CODEC.encode("SYNC", {"t_us": TICK_US, "tick_mod": 1}),
                CODEC.encode("MAG", {"bx": 1, "by": 2, "bz": 3, "epoch_mod": 1, "seq": 1, "valid": 1,
                                     "saturated": 0, "fault": 0}))
    server.step(1, TICK_US)
    assert server.stats["own_id_frames"] == 2 and server.stats["contract_violations"] == 2
    assert_server_books_every_frame(server, pipe)


# ------------------------------------------------------------------ the flight software's end

def tick_frames(k, t_us=None, n_frames=0):
    t_us = k * TICK_US if t_us is None else t_us
    return [CODEC.encode("SYNC", {"t_us": t_us, "tick_mod": k % 65536}),
            CODEC.encode("TICK_END", {"tick_mod": k % 65536, "n_frames": n_frames, "t_lo_us": t_us % (1 << 32)})]


class Client:
    def __init__(self):
        self.pipe = ScriptedPipe()
        self.ticks = []
        self.client = LockstepClient(self.pipe, CODEC, lambda ti: self.ticks.append((ti.tick_mod, ti.t_us)) or [])

    def feed(self, *frames):
        self.pipe.inject(*frames)
        while self.client.poll(0.0):
            pass

    def assert_books_every_frame(self):
        st = self.client.stats
        assert sum(st[k] for k in CLIENT_FATES) == self.pipe.received
        assert st["contract_violations"] == sum(st[k] for k in CLIENT_VIOLATIONS)


def test_spoofed_syncs_do_not_step_the_flight_software_out_of_order():
    """Issue 13: spoofed SYNCs put 195 out-of-order rows into fsw.parquet.  A SYNC of a
    tick behind the last one answered, far ahead of it, or whose sim time does not move
    forward with its tick, is ignored and counted; the plant's ticks go on."""
    c = Client()
    c.feed(*tick_frames(0), *tick_frames(1))
    c.feed(*tick_frames(0, t_us=7 * TICK_US))              # behind
    c.feed(*tick_frames(5000))                              # beyond MAX_TICK_GAP
    c.feed(*tick_frames(2, t_us=TICK_US // 2))              # sim time going back
    c.feed(*tick_frames(3, t_us=3 * TICK_US + 10 ** 12))    # 11 days in 2 ticks
    c.feed(*tick_frames(2))
    assert c.ticks == [(0, 0), (1, TICK_US), (2, 2 * TICK_US)]
    st = c.client.stats
    assert st["syncs_out_of_order"] == 4 and st["orphan_tick_ends"] == 4
    assert st["contract_violations"] == 4
    c.assert_books_every_frame()


def test_plant_gaps_are_not_violations():
    """A tick the plant gave up on leaves a gap in tick_mod: counted as missed, no violation."""
    c = Client()
    c.feed(*tick_frames(0), *tick_frames(3))
    assert c.ticks == [(0, 0), (3, 3 * TICK_US)]
    assert c.client.stats["missed_ticks"] == 2 and c.client.stats["contract_violations"] == 0


def test_resend_of_the_answered_tick_is_answered_a_bounded_number_of_times():
    c = Client()
    c.feed(*tick_frames(0))
    sync0 = tick_frames(0)[0]
    c.feed(*[sync0] * (MAX_ANSWER_RESENDS + 8))
    c.feed(CODEC.encode("SYNC", {"t_us": 0, "tick_mod": 9}))   # the answered tick's time, another tick
    st = c.client.stats
    assert c.ticks == [(0, 0)]
    assert st["answers_resent"] == MAX_ANSWER_RESENDS and st["syncs_flooded"] == 8
    assert st["syncs_conflicting"] == 1 and st["contract_violations"] == 9
    assert len([d for d in c.pipe.sent if d.name == "TICK_ACK"]) == 1 + MAX_ANSWER_RESENDS
    c.assert_books_every_frame()


def test_frames_on_the_flight_softwares_own_ids_are_violations():
    """Seen by the lockstep itself, and where the pipe drops them as its own echo
    (python-can's virtual bus, like python-can-remote, does not echo a sender)."""
    c = Client()
    c.feed(ack(0, 0), torque_cmd(0))
    assert c.client.stats["own_id_frames"] == 2 and c.client.stats["frames"] == 0
    c.assert_books_every_frame()
    bus_fsw, bus_other = open_bus("virtual:contract-own"), open_bus("virtual:contract-own")
    try:
        client = LockstepClient(FramePipe(bus_fsw, CODEC.ids_sent_by("FSW")), CODEC, lambda ti: [])
        for f in tick_frames(0):
            bus_other.send(f)
        client.poll(0.2)
        assert client.stats["contract_violations"] == 0
        bus_other.send(ack(0, 0))
        client.poll(0.2)
        assert client.stats["own_id_frames"] == 1 and client.stats["contract_violations"] == 1
        echoing = LockstepClient(FramePipe(bus_fsw, CODEC.ids_sent_by("FSW")), CODEC, lambda ti: [],
                                 transport_echoes=True)
        bus_other.send(ack(0, 0))
        echoing.poll(0.2)
        assert echoing.stats["contract_violations"] == 0   # cannot be told from the echo
    finally:
        bus_fsw.shutdown(); bus_other.shutdown()


def test_lossy_lockstep_over_a_bus_has_no_violation():
    """5 % of SYNCs and TICK_ACKs lost (the loss test of test_protocols_lockstep): every
    retry, resend and late answer is the contract working, not a breach of it."""
    from test_protocols_lockstep import run_pair
    server, client, *_ = run_pair("contract-loss", 300, 0.05, seed=7)
    assert server.stats["retries"] > 0 and client.stats["duplicate_syncs"] > 0
    assert server.stats["acked"] == 300
    assert server.stats["contract_violations"] == 0 and client.stats["contract_violations"] == 0
