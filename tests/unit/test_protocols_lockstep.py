"""Unit tests of the lockstep handshake (protocols/lockstep.py) inside one process.

References: the lockstep rule of DESIGN.md / docs/interface.md (SYNC, samples,
TICK_END; commands then TICK_ACK echoing t_us; resend SYNC with the same t_us;
a duplicate SYNC is answered again without stepping; absolute deadlines
t0 + k*dt/factor in real-time mode).  Expected counts are exact bookkeeping:
every dropped SYNC or TICK_ACK costs the plant exactly one failed attempt.
"""
import threading

import can
import numpy as np
import pytest

from protocols.can_codec import CanCodec
from protocols.lockstep import LockstepClient, LockstepServer, LossyBus
from protocols.traffic import due_at, random_raw
from protocols.transport import FramePipe, open_bus

CODEC = CanCodec()
TICK_US = 100_000


def command_frames(codec, ti, rng):
    return [codec.encode(n, {**random_raw(codec, n, rng), "tick_mod": ti.tick_mod % 256})
            for n in due_at(ti.tick_mod, "FSW", codec) if "tick_mod" in codec.signal_names(n)]


def run_pair(channel, n_ticks, loss, seed, timeout_s=0.05):
    ss = np.random.SeedSequence(seed)
    r_plant, r_fsw, r_loss_p, r_loss_f = (np.random.default_rng(s) for s in ss.spawn(4))
    plant_bus = LossyBus(open_bus(f"virtual:{channel}"), [CODEC.ids["SYNC"]], loss, r_loss_p)
    fsw_bus = LossyBus(open_bus(f"virtual:{channel}"), [CODEC.ids["TICK_ACK"]], loss, r_loss_f)
    server = LockstepServer(FramePipe(plant_bus, CODEC.ids_sent_by("PLANT")), CODEC,
                            tick_us=TICK_US, timeout_s=timeout_s, max_retries=8)
    seen = []

    def on_tick(ti):
        seen.append((ti.tick_mod, ti.t_us, [f.name for f in ti.frames], ti.expected_frames))
        return command_frames(CODEC, ti, r_fsw)

    client = LockstepClient(FramePipe(fsw_bus, CODEC.ids_sent_by("FSW")), CODEC, on_tick)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [client.poll(0.01) for _ in iter(stop.is_set, True)], daemon=True)
    th.start()
    results = []
    try:
        for k in range(n_ticks):
            frames = [CODEC.encode(n, random_raw(CODEC, n, r_plant)) for n in due_at(k, "PLANT", CODEC)]
            results.append((server.step(k, k * TICK_US, frames), [CODEC.decode(f).name for f in frames]))
    finally:
        stop.set()
        th.join(5)
        plant_bus.inner.shutdown(); fsw_bus.inner.shutdown()
    return server, client, plant_bus, fsw_bus, seen, results


def test_lossless_lockstep_delivers_every_frame_once():
    """No loss: every tick acked on the first attempt, the fsw steps once per tick and
    sees exactly the sample frames the plant sent for that tick, in order."""
    server, client, _, _, seen, results = run_pair("ls-lossless", 60, 0.0, 1)
    assert server.stats["acked"] == 60 and server.stats["retries"] == 0
    assert [s[0] for s in seen] == list(range(60))
    for (res, sent), (_, t_us, got, expected) in zip(results, seen):
        assert res.acked and res.attempts == 1 and t_us == res.t_us
        extra = ["BENCH_CONFIG", "BENCH_EPOCH"] if res.tick == 0 else []
        assert got == extra + sent and expected == len(got)
        # every command answering this tick carries tick_mod = tick mod 256
        assert {k for k in res.fresh} == {"WHEEL_TORQUE_CMD_0", "WHEEL_TORQUE_CMD_1", ("THRUST_CMD", next(
            f.signals["thruster_id"] for k, f in res.fresh.items() if k[0] == "THRUST_CMD")), "MTQ_CMD"}
        assert all(f.signals["tick_mod"] == res.tick % 256 for f in res.fresh.values())
    assert client.stats["sample_frames_lost"] == 0


def test_lockstep_survives_5pct_sync_and_ack_loss():
    """5 % of SYNC and TICK_ACK frames dropped: every tick still acked, the fsw stepped
    exactly once per tick, each drop shows up as one failed attempt, no deadlock."""
    server, client, pb, fb, seen, results = run_pair("ls-lossy", 300, 0.05, 7, timeout_s=0.03)
    drops = pb.stats["dropped"] + fb.stats["dropped"]
    assert drops > 10   # 5 % of ~640 frames; seeded
    assert server.stats["acked"] == 300 and server.stats["timeouts"] == 0
    assert [s[0] for s in seen] == list(range(300))          # no tick stepped twice
    failed_attempts = server.stats["retries"] + server.stats["timeouts"]
    # each drop costs one attempt; a slow (not lost) answer may add one more and then
    # shows up as a stale ACK
    assert drops <= failed_attempts <= drops + server.stats["stale_acks"]
    assert client.stats["duplicate_syncs"] >= fb.stats["dropped"]
    assert client.stats["answers_resent"] == client.stats["duplicate_syncs"]


class FakeTime:
    """Deterministic clock: sleep and recv advance it; the 'fsw' answers after a latency."""

    def __init__(self, codec, latency_s):
        self.t = 100.0
        self.codec, self.latency_s = codec, latency_s
        self.sleeps, self.inbox = [], []

    def clock(self):
        return self.t

    def sleep(self, dt):
        self.sleeps.append((self.t, dt))
        self.t += dt

    # FramePipe interface
    def send(self, frames):
        for f in frames:
            d = self.codec.decode(f)
            if d.name == "SYNC" and self.latency_s is not None:
                self.inbox.append((self.t + self.latency_s, self.codec.encode(
                    "TICK_ACK", {"t_us": d.signals["t_us"], "fsw_mode": 0, "degraded": 0, "n_cmds": 0})))

    def recv(self, timeout):
        if self.inbox and self.inbox[0][0] <= self.t + timeout:
            at, f = self.inbox.pop(0)
            self.t = max(self.t, at)
            return f
        self.t += timeout
        return None


def test_realtime_absolute_deadlines_fast_fsw():
    """factor 2, dt 0.1 s: tick k starts at t0 + 0.05 k exactly (absolute, no drift)."""
    ft = FakeTime(CODEC, latency_s=0.013)
    srv = LockstepServer(ft, CODEC, tick_us=TICK_US, realtime_factor=2.0, timeout_s=0.02,
                         clock=ft.clock, sleep=ft.sleep)
    t0 = ft.t
    ends = []
    for k in range(20):
        r = srv.step(k, k * TICK_US, [])
        assert r.acked and r.attempts == 1
        ends.append(ft.t)
    assert ends == pytest.approx([t0 + 0.05 * (k + 1) for k in range(20)], abs=1e-9)
    assert srv.stats["timeouts"] == 0 and srv.stats["overruns"] == 0


def test_realtime_never_waits_past_deadline():
    """A silent fsw: each tick retries within its window and returns exactly at its
    deadline t0 + (k+1) dt/factor; every tick counted as a timeout."""
    ft = FakeTime(CODEC, latency_s=None)
    srv = LockstepServer(ft, CODEC, tick_us=TICK_US, realtime_factor=1.0, timeout_s=0.03,
                         max_retries=10, clock=ft.clock, sleep=ft.sleep)
    t0 = ft.t
    for k in range(5):
        r = srv.step(k, k * TICK_US, [])
        assert not r.acked
        assert ft.t == pytest.approx(t0 + 0.1 * (k + 1), abs=1e-9)
        assert r.attempts == 4   # 0.1 s window / 0.03 s per attempt: 3 full waits + the cut one
    assert srv.stats["timeouts"] == 5 and srv.stats["acked"] == 0


def test_non_realtime_gives_up_after_bounded_retries():
    """No answer, not real time: exactly 1 + max_retries SYNC transmissions, then proceed
    with the last commands held."""
    ft = FakeTime(CODEC, latency_s=None)
    srv = LockstepServer(ft, CODEC, tick_us=TICK_US, timeout_s=0.01, max_retries=3,
                         clock=ft.clock, sleep=ft.sleep)
    r = srv.step(0, 0, [])
    assert not r.acked and r.attempts == 4 and srv.stats["sync_sent"] == 4
    assert srv.stats["timeouts"] == 1 and ft.t == pytest.approx(100.04, abs=1e-9)


def test_duplicate_sync_is_answered_without_stepping():
    """The fsw sees SYNC twice for one tick: on_tick runs once, the answer is sent twice."""
    bus_p, bus_f = open_bus("virtual:ls-dup"), open_bus("virtual:ls-dup")
    try:
        calls = []
        client = LockstepClient(FramePipe(bus_f, CODEC.ids_sent_by("FSW")), CODEC,
                                lambda ti: calls.append(ti.tick_mod) or [])
        sync = CODEC.encode("SYNC", {"t_us": 5 * TICK_US, "tick_mod": 5})
        end = CODEC.encode("TICK_END", {"tick_mod": 5, "n_frames": 0, "t_lo_us": 5 * TICK_US})
        for f in (sync, end, sync, end):
            bus_p.send(f)
        while client.poll(0.05):
            pass
        acks = []
        while (m := bus_p.recv(0.05)) is not None:
            acks.append(CODEC.decode(m))
        assert calls == [5]
        assert [a.name for a in acks] == ["TICK_ACK", "TICK_ACK"]
        assert all(a.signals["t_us"] == 5 * TICK_US and a.signals["n_cmds"] == 0 for a in acks)
        assert client.stats["duplicate_syncs"] == 1 and client.stats["orphan_tick_ends"] == 1
    finally:
        bus_p.shutdown(); bus_f.shutdown()


def test_lossy_bus_drop_fraction_is_seeded():
    """Same seed, same drops; the drop fraction is near the requested 20 % (binomial, n=2000)."""
    def drops(seed):
        inner = open_bus("virtual:ls-lossy-frac")
        try:
            lb = LossyBus(inner, [0x010], 0.2, np.random.default_rng(seed))
            m = can.Message(arbitration_id=0x010, data=b"\0" * 8, is_extended_id=False)
            out = [lb._drop(m) for _ in range(2000)]
            return out, lb.stats["dropped"]
        finally:
            inner.shutdown()
    a, na = drops(3)
    b, nb = drops(3)
    assert a == b and na == nb
    assert na == pytest.approx(400, abs=4 * (2000 * 0.2 * 0.8) ** 0.5)


def test_direct_link_gives_the_same_tick_inputs_as_the_wire():
    """Run mode 'direct' must feed the flight software bit-identical inputs (DESIGN.md:
    same scenario and seed give the same outputs in all run modes): the raw integers,
    names and order of every TickInput equal those delivered over the virtual bus,
    and the plant gets the same commands back."""
    from protocols.lockstep import DirectLink

    def make_fsw(seed):
        rng = np.random.default_rng(seed)
        seen = []

        def on_tick(ti):
            seen.append((ti.tick_mod, ti.t_us, [(f.name, dict(f.signals)) for f in ti.frames]))
            return command_frames(CODEC, ti, rng)
        return on_tick, seen

    samples_rng = np.random.default_rng(11)
    plan = [[(n, random_raw(CODEC, n, samples_rng)) for n in due_at(k, "PLANT", CODEC)] for k in range(120)]

    wire_cb, wire_seen = make_fsw(5)
    bus_p, bus_f = open_bus("virtual:direct-vs-wire"), open_bus("virtual:direct-vs-wire")
    client = LockstepClient(FramePipe(bus_f, CODEC.ids_sent_by("FSW")), CODEC, wire_cb)
    server = LockstepServer(FramePipe(bus_p, CODEC.ids_sent_by("PLANT")), CODEC, tick_us=TICK_US,
                            epoch_mjd_day=60676, run_id=3, timeout_s=1.0)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [client.poll(0.01) for _ in iter(stop.is_set, True)], daemon=True)
    th.start()
    try:
        wire_cmds = [dict((k, dict(v.signals)) for k, v in
                          server.step(k, k * TICK_US, [CODEC.encode(n, r) for n, r in plan[k]]).fresh.items())
                     for k in range(120)]
    finally:
        stop.set(); th.join(5); bus_p.shutdown(); bus_f.shutdown()

    direct_cb, direct_seen = make_fsw(5)
    link = DirectLink(CODEC, direct_cb, tick_us=TICK_US, epoch_mjd_day=60676, run_id=3)
    direct_cmds = [dict((k, dict(v.signals)) for k, v in link.step(k, k * TICK_US, plan[k]).fresh.items())
                   for k in range(120)]
    assert direct_seen == wire_seen
    assert direct_cmds == wire_cmds
    # BENCH_CONFIG / BENCH_EPOCH open the burst at t = 0 s and t = 10 s (tick 100) only
    assert [k for k, s in enumerate(direct_seen) if s[2] and s[2][0][0] == "BENCH_CONFIG"] == [0, 100]
    assert dict(direct_seen[100][2][0][1]) == {"tick_us": TICK_US, "epoch_mjd_day": 60676}


def test_client_counts_missed_ticks_and_carries_their_frames():
    """Tick 1's SYNC never arrives: the fsw counts one missed tick (tick_mod gap) and
    hands tick 1's sample frame to the cycle of tick 2."""
    bus_p, bus_f = open_bus("virtual:ls-missed"), open_bus("virtual:ls-missed")
    try:
        got = []
        client = LockstepClient(FramePipe(bus_f, CODEC.ids_sent_by("FSW")), CODEC,
                                lambda ti: got.append((ti.tick_mod, [f.name for f in ti.frames])) or [])
        mag = CODEC.encode("MAG", {"bx": 1, "by": 2, "bz": 3, "epoch_mod": 1, "seq": 1, "valid": 1,
                                   "saturated": 0, "fault": 0})
        def tick(k, with_sync, frames):
            out = [CODEC.encode("SYNC", {"t_us": k * TICK_US, "tick_mod": k})] if with_sync else []
            out += frames + [CODEC.encode("TICK_END", {"tick_mod": k, "n_frames": len(frames),
                                                       "t_lo_us": k * TICK_US})]
            for f in out:
                bus_p.send(f)
        tick(0, True, [])
        tick(1, False, [mag])
        tick(2, True, [])
        while client.poll(0.05):
            pass
        assert got == [(0, []), (2, ["MAG"])]
        assert client.stats["missed_ticks"] == 1
        assert client.stats["frames_carried_over"] == 1 and client.stats["orphan_tick_ends"] == 1
    finally:
        bus_p.shutdown(); bus_f.shutdown()
