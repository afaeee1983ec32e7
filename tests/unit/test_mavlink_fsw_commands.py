"""The bundled flight software's ground commands and parameters through its MAVLink
endpoint (`firmware_sim.process.attach_mavlink`), datagrams handed in directly: every
write signed, every value range-checked before it is queued, one truthful COMMAND_ACK.

References: issue 13's cases (an unsigned BDOT_GAIN = NaN crashed the next cycle; a
signed burn with thrust = inf was ACKed and then put NaN into the orbit EKF; THR_MAX =
5 N against a 1.75e-4 N part and VEH_MASS = 1e38 were accepted); the ranges and their
reasons in firmware_sim.params; MAVLink common.xml (MAV_RESULT_ACCEPTED = 0,
TEMPORARILY_REJECTED = 1, DENIED = 2; MAV_CMD_DO_SET_MODE = 176; MAV_CMD_USER_1 = 31010).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from firmware_sim import params as fsw_params
from firmware_sim.config import MODE_ID, FswConfig
from firmware_sim.core import FlightSoftware
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.process import MAV_CMD_BURN, MAV_CMD_DO_SET_MODE, attach_mavlink
from protocols.mavlink import cubesat as D
from protocols.mavlink_link import key_from_passphrase, signing_timestamp

KEY = key_from_passphrase("fsw-commands-test")
TICK_US = 100_000


class Station:
    def __init__(self, key=None):
        self.tx = D.MAVLink(None, srcSystem=255, srcComponent=190)
        if key is not None:
            self.tx.signing.secret_key, self.tx.signing.sign_outgoing = key, True
            self.tx.signing.timestamp, self.tx.signing.link_id = signing_timestamp(), 1

    def param_set(self, name: str, value: float) -> bytes:
        return bytes(self.tx.param_set_encode(1, 1, name.encode(), value, 9).pack(self.tx))

    def command(self, command: int, *p: float) -> bytes:
        p = list(p) + [0.0] * (7 - len(p))
        return bytes(self.tx.command_long_encode(1, 1, command, 0, *p).pack(self.tx))


@pytest.fixture
def link():
    """A flight software (cycled once) and its endpoint; replies captured in mav.sent."""
    fsw = FlightSoftware(FswConfig())
    fsw.cycle(0, 0, [])
    mav = attach_mavlink(fsw, "udpout:127.0.0.1:9", None, KEY)
    mav.sent = []
    mav.send = mav.sent.append
    try:
        yield fsw, mav
    finally:
        mav.close()


def _texts(mav) -> str:
    return " | ".join(m.text for m in mav.sent if m.get_type() == "STATUSTEXT")


def _acks(mav) -> list[tuple[int, int]]:
    return [(m.command, m.result) for m in mav.sent if m.get_type() == "COMMAND_ACK"]


def _pointing_with_orbit(fsw) -> None:
    """The state a burn needs: an orbit estimate and a pointing mode (as after GPS fixes
    and sun acquisition), set directly so the test needs no sensor frames."""
    fsw.ekf = orbit_ekf.OrbitEkfState.initial(fsw.t_s, np.array([6.8e6, 1.0e5, 2.0e5]),
                                              np.array([-100.0, 7.5e3, 1.0e3]), 10.0, 0.1)
    fsw.mode = MODE_ID["nominal"]


def _cycles(fsw, n=3):
    k0 = fsw.counters["cycles"]
    for k in range(k0, k0 + n):
        cmds = fsw.cycle(k * TICK_US, k % 256, [])
        assert all(math.isfinite(v) for _, raw in cmds for v in raw.values())


@pytest.mark.parametrize("signed", [False, True])
def test_bdot_gain_nan_is_refused_and_the_next_cycle_runs(link, signed):
    fsw, mav = link
    before = fsw.cfg.bdot_gain_Am2s_per_T
    mav.handle_datagram(Station(KEY if signed else None).param_set("BDOT_GAIN", math.nan))
    assert fsw.pending == []
    _cycles(fsw)
    assert fsw.cfg.bdot_gain_Am2s_per_T == before and fsw.counters["param_sets"] == 0
    if signed:
        assert mav.stats["param_set_range"] == 1 and "BDOT_GAIN = nan refused: outside [0, 1e+09]" in _texts(mav)
    else:
        assert mav.stats["param_set_unsigned"] == 1


@pytest.mark.parametrize("name, value, shown", [
    ("THR_MAX", 5.0, "[1e-09, 0.000525]"),       # 3 x the configured 1.75e-4 N thruster
    ("VEH_MASS", 1e38, "[2, 8]"),                # a factor 2 of the configured 4 kg
    ("ATT_KP", -1e-4, "[0, 1]"),
    ("RW_INERTIA", 0.0, "[1.9e-06, 0.00019]"),   # wheel speed = momentum / inertia
    ("MODE_HOLD_S", math.inf, "[0, 8.64e+04]"),
])
def test_values_of_issue_13_are_refused_with_their_range(link, name, value, shown):
    fsw, mav = link
    cfg = fsw.cfg
    mav.handle_datagram(Station(KEY).param_set(name, value))
    _cycles(fsw, 1)
    assert fsw.cfg == cfg and f"{name} = " in _texts(mav) and shown in _texts(mav)
    pv = [m for m in mav.sent if m.get_type() == "PARAM_VALUE"]
    assert pv[-1].param_value == pytest.approx(getattr(cfg, fsw_params.FIELD_OF[name]), rel=1e-6)


def test_signed_value_in_range_is_applied_at_the_next_cycle(link):
    fsw, mav = link
    mav.handle_datagram(Station(KEY).param_set("BDOT_GAIN", 1.5e5))
    assert fsw.cfg.bdot_gain_Am2s_per_T == 3.0e5          # queued, not yet applied
    _cycles(fsw, 1)
    assert fsw.cfg.bdot_gain_Am2s_per_T == 1.5e5 and mav.stats["param_set"] == 1


def test_thrust_minimum_may_not_pass_the_maximum_even_one_queued(link):
    fsw, mav = link
    st = Station(KEY)
    mav.handle_datagram(st.param_set("THR_MAX", 1.0e-4))   # in range and above THR_MIN: queued
    mav.handle_datagram(st.param_set("THR_MIN", 1.2e-4))   # above the queued maximum: refused
    assert mav.stats["param_set"] == 1 and mav.stats["param_set_range"] == 1
    assert "above THR_MAX" in _texts(mav)
    _cycles(fsw, 1)
    assert (fsw.cfg.thrust_min_N, fsw.cfg.thrust_max_N) == (6.0e-5, pytest.approx(1.0e-4, rel=1e-6))


@pytest.mark.parametrize("fields, named", [
    ((5.0, math.inf, 0, 0, 0), "burn thrust_N = inf"),
    ((5.0, 1e-3, 0, 0, 0), "burn thrust_N = 0.001"),      # above THR_MAX = 1.75e-4 N
    ((5.0, -1e-4, 0, 0, 0), "burn thrust_N"),
    ((math.nan, 1e-4, 0, 0, 0), "burn duration_s = nan"),
    ((1e9, 1e-4, 0, 0, 0), "burn duration_s"),
    ((5.0, 1e-4, 0, 0, math.inf), "burn delay_s = inf"),
    ((5.0, 1e-4, 2.5, 0, 0), "burn direction = 2.5"),
    ((5.0, 1e-4, math.nan, 0, 0), "burn direction = nan"),
    ((5.0, 1e-4, 0, 7, 0), "burn kind = 7"),
])
def test_bad_burn_fields_are_denied_before_anything_is_queued(link, fields, named):
    fsw, mav = link
    _pointing_with_orbit(fsw)
    mav.handle_datagram(Station(KEY).command(MAV_CMD_BURN, *fields))
    assert _acks(mav) == [(MAV_CMD_BURN, D.MAV_RESULT_DENIED)] and fsw.pending == []
    assert named in _texts(mav) and mav.stats["cmd_invalid"] == 1
    _cycles(fsw)
    assert fsw.burn is None and np.all(np.isfinite(fsw.ekf.x))


def test_burn_is_answered_once_and_truthfully(link):
    fsw, mav = link
    st = Station(KEY)
    mav.handle_datagram(st.command(MAV_CMD_BURN, 5.0, 1.5e-4, 2, 1, 0))   # no orbit estimate yet
    assert _acks(mav) == [(MAV_CMD_BURN, D.MAV_RESULT_TEMPORARILY_REJECTED)] and fsw.pending == []
    assert "no orbit estimate" in _texts(mav)
    _pointing_with_orbit(fsw)
    mav.sent.clear()
    mav.handle_datagram(st.command(MAV_CMD_BURN, 5.0, 1.5e-4, 2, 1, 0))
    mav.handle_datagram(st.command(MAV_CMD_BURN, 5.0, 1.5e-4, 2, 1, 0))   # a second one, same cycle
    assert _acks(mav) == [(MAV_CMD_BURN, D.MAV_RESULT_ACCEPTED), (MAV_CMD_BURN, D.MAV_RESULT_TEMPORARILY_REJECTED)]
    assert "already planned" in _texts(mav)
    _cycles(fsw, 1)
    # the accepted one is planned, and nothing rejects it afterwards
    assert fsw.burn is not None and fsw.counters["commands_rejected"] == 0
    assert not any("rejected" in text for _, text in fsw.events)


def test_burn_after_a_queued_safe_mode_is_rejected_now(link):
    fsw, mav = link
    _pointing_with_orbit(fsw)
    st = Station(KEY)
    mav.handle_datagram(st.command(MAV_CMD_DO_SET_MODE, 1, MODE_ID["safe"]))
    mav.handle_datagram(st.command(MAV_CMD_BURN, 5.0, 1.5e-4, 0, 0, 0))
    assert _acks(mav) == [(MAV_CMD_DO_SET_MODE, D.MAV_RESULT_ACCEPTED),
                          (MAV_CMD_BURN, D.MAV_RESULT_TEMPORARILY_REJECTED)]
    assert "mode safe" in _texts(mav)


@pytest.mark.parametrize("mode", [math.nan, math.inf, -1.0, 2.5, 5.0, float(MODE_ID["manoeuvre"])])
def test_bad_mode_ids_are_denied(link, mode):
    fsw, mav = link
    mav.handle_datagram(Station(KEY).command(MAV_CMD_DO_SET_MODE, 1, mode))
    assert _acks(mav) == [(MAV_CMD_DO_SET_MODE, D.MAV_RESULT_DENIED)] and fsw.pending == []


# ------------------------------------------------------------------ the ranges themselves

def test_every_parameter_has_a_range_containing_its_configured_value():
    for cfg in (FswConfig(), FswConfig(mass_kg=120.0, slew_rate_max_radps=2.0, drag_cd=12.0)):
        ranges = fsw_params.ranges(cfg)
        assert set(ranges) == {p for p, _ in fsw_params.PARAMS}
        for name, (lo, hi) in ranges.items():
            value = getattr(cfg, fsw_params.FIELD_OF[name])
            assert math.isfinite(lo) and math.isfinite(hi) and lo <= value <= hi, name
    assert fsw_params.ranges(FswConfig())["THR_MAX"][1] == pytest.approx(3 * 1.75e-4)
    assert fsw_params.ranges(FswConfig())["VEH_MASS"] == (2.0, 8.0)


@pytest.mark.parametrize("end", [0, 1])
def test_each_range_end_flies(end):
    """Every parameter at its minimum, then at its maximum: the flight software rebuilds
    its constants and cycles with finite commands (a bound a cycle cannot take is wrong)."""
    base = FswConfig()
    ranges = fsw_params.ranges(base)
    for name, field in fsw_params.PARAMS:
        value = ranges[name][end]
        if name == "THR_MIN":
            value = min(value, base.thrust_max_N)
        if name == "THR_MAX":
            value = max(value, base.thrust_min_N)
        fsw = FlightSoftware(base)
        _pointing_with_orbit(fsw)
        fsw.queue("param", field, value)
        _cycles(fsw, 2)
        assert getattr(fsw.cfg, field) == value, name
        assert np.all(np.isfinite(fsw.ekf.x)), name
