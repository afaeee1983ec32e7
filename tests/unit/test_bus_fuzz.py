"""Fuzzers of the bus: the CAN decoders, the lockstep handshake, the flight software flooded.

Property tests (hypothesis, derandomised, reduced example counts here; the
benchmark benchmarks/fuzz_can.py runs 10^5 inputs per class).  The properties:
nothing raises out of a decoder, a lockstep end or `FlightSoftware.cycle`; every
frame received is booked exactly once (the fate counters of
test_bus_lockstep_contract); honest traffic with losses and duplicates counts no
contract violation; a foreign frame either changes nothing delivered or shows as a
violation; the flight software's estimates stay finite and no input causes a
software error.  References for values: the DBC limits (protocols/cubesat.dbc) and
the physical bands of firmware_sim.core.
"""
from __future__ import annotations

import math
import random

import can
import numpy as np
from hypothesis import given, settings, strategies as st

from firmware_sim.core import FlightSoftware
from protocols.can_codec import CanCodec, iter_decoded
from protocols.lockstep import LockstepClient, LockstepServer
from test_bus_lockstep_contract import (CLIENT_FATES, SERVER_FATES, ScriptedPipe, ack, speed_cmd, tick_frames,
                                        torque_cmd)
from test_fsw_input_guard import recorded_run

CODEC = CanCodec()
TICK_US = 100_000
IDS = sorted(CODEC.names_by_id)
PLANT_IDS = sorted(CODEC.ids_sent_by("PLANT") - {CODEC.ids["SYNC"], CODEC.ids["TICK_END"]})
LIMITS = {n: {s.name: (s.raw_min, s.raw_max) for s in m.signals} for n, m in CODEC.messages.items()}
REASONS = {"tick_period_out_of_range", "epoch_outside_onboard_time_table", "time_of_day_beyond_day",
           "disagrees_with_config_in_force", "disagrees_with_epoch_in_force", "field_magnitude_not_geomagnetic",
           "sun_angle_beyond_sensor_horizon", "wheel_speed_beyond_rating", "time_of_week_beyond_week",
           "gps_time_outside_onboard_time_table", "position_outside_leo_band", "speed_outside_orbit_band",
           "gps_time_disagrees_with_bench_clock"}
FUZZ = settings(max_examples=40, deadline=None, derandomize=True)

frames_st = st.builds(
    lambda arb, ext, data, remote, fd: can.Message(arbitration_id=arb if ext else arb & 0x7FF, data=data,
                                                   is_extended_id=ext, is_remote_frame=remote and not fd,
                                                   is_fd=fd),
    st.one_of(st.sampled_from(IDS), st.integers(0, 0x7FF), st.integers(0, 0x1FFFFFFF)),
    st.booleans(), st.one_of(st.binary(min_size=8, max_size=8), st.binary(max_size=64)),
    st.booleans(), st.booleans())


@FUZZ
@given(st.lists(frames_st, min_size=1, max_size=200))
def test_decoder_never_raises_and_books_every_frame(frames):
    codec = CanCodec()
    for f in frames:
        before = sum(codec.stats.values())
        d = codec.decode(f)
        assert sum(codec.stats.values()) == before + 1       # decoded, or dropped for one reason
        if d is None:
            continue
        assert d.arbitration_id == f.arbitration_id and len(f.data) == 8
        for k, v in d.signals.items():
            lo, hi = LIMITS[d.name][k]
            assert lo <= v <= hi
        assert codec.decode(codec.encode(d.name, d.signals)).signals == d.signals
    list(iter_decoded(codec, frames))     # the FD unpacking path too


# ------------------------------------------------------------------ lockstep, flight-software end

def _client_events(draw_ops, rng_seed):
    rng = random.Random(rng_seed)
    out, honest = [], True
    k = 0
    for op in draw_ops:
        if op == "tick":
            out += tick_frames(k)
            k += 1
        elif op == "drop_sync":
            out += tick_frames(k)[1:]
            k += 1
        elif op == "drop_end":
            out += tick_frames(k)[:1]
            k += 1
        elif op == "dup_sync":
            out += tick_frames(max(k - 1, 0))[:1]
        elif op == "sample":
            out.append(CODEC.encode("MAG", {"bx": 1, "by": 2, "bz": 3, "epoch_mod": k % 256, "seq": 1, "valid": 1,
                                            "saturated": 0, "fault": 0}))
        else:   # a foreign frame: a random SYNC or TICK_END, a frame on the fsw's ids, garbage
            honest = False
            tick = rng.randrange(65536)
            t_us = rng.choice([tick * TICK_US, rng.randrange(1 << 48)])
            choice = rng.randrange(4)
            if choice == 0:
                out += tick_frames(tick, t_us)[: rng.randrange(1, 3)]
            elif choice == 1:
                out.append(ack(t_us, rng.randrange(256)))
            elif choice == 2:
                out.append(torque_cmd(rng.randrange(256)))
            else:
                out.append(can.Message(arbitration_id=rng.choice(IDS), data=rng.randbytes(rng.randrange(9)),
                                       is_extended_id=False))
    return out, honest


@FUZZ
@given(st.lists(st.sampled_from(["tick"] * 6 + ["drop_sync", "drop_end", "dup_sync", "sample", "foreign"]),
                max_size=120), st.integers(0, 2 ** 32))
def test_client_handshake_fuzz(ops, seed):
    frames, honest = _client_events(ops, seed)
    pipe = ScriptedPipe()
    ticks = []
    client = LockstepClient(pipe, CODEC, lambda ti: ticks.append((ti.tick_mod, ti.t_us)) or [])
    pipe.inject(*frames)
    while pipe.inbox:
        client.poll(0.0)
    s = client.stats
    assert sum(s[k] for k in CLIENT_FATES) == pipe.received == len(frames)
    assert all(b[1] > a[1] for a, b in zip(ticks, ticks[1:]))      # never out of order
    if honest:
        assert s["contract_violations"] == 0
        assert [t for t, _ in ticks] == sorted(set(t for t, _ in ticks))


# ------------------------------------------------------------------ lockstep, plant end

class FuzzFsw:
    """The flight software's side, scripted per tick from a seed: an honest answer
    (0-3 torque and MTQ commands, then TICK_ACK), which the bus may lose or the fsw may
    send late (after the plant's next SYNC), plus foreign frames when `foreign`."""

    def __init__(self, seed: int, loss: float, late: float, foreign: float):
        self.rng = random.Random(seed)
        self.loss, self.late, self.foreign = loss, late, foreign
        self.answers: dict[int, list] = {}
        self.honest_keys: dict[int, set] = {}
        self.delayed: list = []
        self.injected = 0

    def __call__(self, d):
        if d.name != "SYNC":
            return []
        rng = self.rng
        t8, t_us = d.signals["tick_mod"] % 256, d.signals["t_us"]
        if t_us not in self.answers:
            n = rng.randrange(4)
            cmds = [torque_cmd(t8, rng.randrange(-1000, 1000))][:n] + [
                CODEC.encode("MTQ_CMD", {"dipole_x": rng.randrange(-100, 100), "dipole_y": 0, "dipole_z": 0,
                                         "tick_mod": t8, "enable": 1})][: max(0, n - 1)]
            self.answers[t_us] = cmds + [ack(t_us, len(cmds))]
        out, self.delayed = self.delayed, []
        answer = [f for f in self.answers[t_us] if rng.random() >= self.loss]
        if rng.random() < self.late:
            self.delayed = answer
        else:
            out += answer
        if rng.random() < self.foreign:
            spoof = [speed_cmd(rng.choice([t8, rng.randrange(256)])),
                     ack(rng.choice([t_us, rng.randrange(1 << 48)]), rng.randrange(3)),
                     CODEC.encode("SYNC", {"t_us": t_us, "tick_mod": rng.randrange(65536)}),
                     can.Message(arbitration_id=rng.choice(IDS), data=rng.randbytes(8), is_extended_id=False)]
            for f in rng.sample(spoof, rng.randrange(1, 5)):
                out.insert(rng.randrange(len(out) + 1), f)
                self.injected += 1
        return out


@FUZZ
@given(st.integers(0, 2 ** 32), st.sampled_from([0.0, 0.1]), st.sampled_from([0.0, 0.2]),
       st.sampled_from([0.0, 0.0, 0.3]))
def test_server_handshake_fuzz(seed, loss, late, foreign):
    fsw = FuzzFsw(seed, loss, late, foreign)
    pipe = ScriptedPipe(fsw)
    server = LockstepServer(pipe, CODEC, tick_us=TICK_US, timeout_s=0.01, max_retries=3)
    delivered_speed = False
    for k in range(60):
        r = server.step(k, k * TICK_US)
        delivered_speed |= "WHEEL_SPEED_CMD_0" in r.fresh
        if r.acked and not fsw.injected:
            honest = {(d.name, d.signals["tick_mod"]) for d in (CODEC.decode(f) for f in fsw.answers[k * TICK_US])
                      if d.name != "TICK_ACK"}
            assert {(d.name, d.signals["tick_mod"]) for d in r.fresh.values()} == honest
    s = server.stats
    assert sum(s[k] for k in SERVER_FATES) == pipe.received
    if not fsw.injected:
        assert s["contract_violations"] == 0
        assert s["acked"] + s["timeouts"] == 60
    if delivered_speed:      # a foreign command got through only by mimicking a whole answer: seen
        assert s["contract_violations"] > 0


# ------------------------------------------------------------------ the flight software flooded

@settings(max_examples=6, deadline=None, derandomize=True)
@given(st.integers(0, 2 ** 32), st.sampled_from([0.2, 1.0]))
def test_flight_software_flooded_with_random_frames_on_valid_ids(seed, p_cycle):
    """Issue 13: random frames on valid ids drove the orbit EKF to NaN and crashed QUEST.
    The recorded clean run replayed with random payloads (decoded by the codec as a
    receiver would) on the plant's ids, single frames and whole groups: no exception,
    finite estimates, every frame received counted, refusals only for known reasons and
    no software error (an input may be refused, it may not hit a defect)."""
    cfg, ticks, _ = recorded_run()
    rng = np.random.default_rng(seed)
    fsw = FlightSoftware(cfg, CODEC)
    fed = 0
    groups = (("GPS_TIME", "GPS_POS_XY", "GPS_POS_Z_VX", "GPS_VEL_YZ"), ("GYRO", "ACCEL"), ("CSS_A", "CSS_B"))
    for t_us, tick_mod, frames in ticks[:200]:
        frames = list(frames)
        if rng.random() < p_cycle:
            for _ in range(int(rng.integers(1, 8))):
                if rng.random() < 0.5:
                    names = [CODEC.names_by_id[int(rng.choice(PLANT_IDS))]]
                else:
                    names = groups[int(rng.integers(len(groups)))]
                pos = int(rng.integers(len(frames) + 1))
                for name in names:
                    d = CODEC.decode_payload(CODEC.ids[name], rng.bytes(8))
                    if d is not None:
                        frames.insert(pos, d)
                        pos += 1
        fed += len(frames)
        fsw.cycle(t_us, tick_mod, frames)
        for state in (fsw.ekf.x if fsw.ekf else [], fsw.ekf.P if fsw.ekf else [],
                      fsw.att.q_ib if fsw.att else [], fsw.att.P if fsw.att else []):
            assert np.isfinite(state).all()
    assert fsw.counters["frames"] == fed and fsw.counters["cycles"] == 200
    assert fsw.counters["software_errors"] == 0, fsw.last_error
    assert {tag.split(":")[1] for tag in fsw.rejected} <= REASONS
    assert fsw.counters["frames_rejected"] > 0
    assert fsw.ekf is not None and math.isfinite(fsw.telemetry["r_est_eci_m_x"])
