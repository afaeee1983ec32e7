"""The flight-software process (`python -m firmware_sim`) on a python-can-remote bus,
lockstepped by a LockstepServer in the test with real sensor frames, and a plain
pymavlink ground station on UDP loopback.

References: MAVLink common.xml (HEARTBEAT with MAV_TYPE_SPACECRAFT_ORBITER = 45,
ATTITUDE_QUATERNION, PARAM_* protocol, COMMAND_LONG / COMMAND_ACK with
MAV_RESULT_ACCEPTED = 0 and MAV_RESULT_DENIED = 2, MAV_CMD_DO_SET_MODE = 176), the
MAVLink 2 signing specification, the project dialect protocols/mavlink/cubesat.xml,
the DBC (TICK_ACK.fsw_mode, FSW_HEALTH) and the parameter mapping of firmware_sim.params.
"""

from __future__ import annotations

import secrets
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from bench.run.build import build_actuators, build_plant, build_sensors, fsw_config, spacecraft_of
from bench.run.links import epoch_config
from bench.scenario import load_scenario
from firmware_sim import params as fsw_params
from firmware_sim.config import MODE_ID
from protocols.can_codec import CanCodec
from protocols.lockstep import LockstepServer
from protocols.mavlink import cubesat as dialect
from protocols.mavlink_link import write_private_file
from protocols.transport import FramePipe, RemoteServer, open_bus

pytestmark = pytest.mark.bus
ROOT = Path(__file__).resolve().parents[2]
DIALECT_MESSAGES = {"CUBESAT_ORBIT_STATE", "CUBESAT_WHEELS", "CUBESAT_THRUST", "CUBESAT_ATTITUDE_EST",
                    "CUBESAT_ORBIT_EKF", "CUBESAT_ENERGY"}


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Plant:
    """The bench's side of one tick: truth → sensor frames → lockstep → commands → step."""

    def __init__(self, bus, out: Path):
        self.scn = load_scenario(ROOT / "scenarios" / "quickstart.toml", ['run.mode="hil"'])
        spec = spacecraft_of(self.scn)
        self.plant = build_plant(self.scn, spec)
        self.suite = build_sensors(self.scn, spec)
        self.cfg = fsw_config(self.scn, spec, self.suite)
        (out / "fsw_config.json").write_text(self.cfg.to_json())
        self.codec = CanCodec()
        self.actuators = build_actuators(spec, self.plant, self.suite, self.codec)
        self.pipe = FramePipe(bus, ignore_ids=self.codec.ids_sent_by("PLANT"))
        day, tod = epoch_config(self.plant)
        self.server = LockstepServer(self.pipe, self.codec, tick_us=self.plant.tick_us, epoch_mjd_day=day,
                                     epoch_tod_us=tod, timeout_s=2.0, max_retries=3)
        self.tick = 0
        self.health = []

    def wait_for_fsw(self, proc, timeout_s=90.0) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            assert proc.poll() is None, "flight software exited during start-up"
            msg = self.pipe.recv(0.2)
            if msg is not None and (d := self.codec.decode(msg)) is not None and d.name == "FSW_HEARTBEAT":
                return
        raise AssertionError("no FSW_HEARTBEAT")

    def step(self):
        truth = self.plant.truth()
        frames = [self.codec.encode(n, raw) for n, raw in self.suite.step(truth)]
        res = self.server.step(self.tick, self.plant.t_us, frames)
        self.actuators.apply([(d.name, dict(d.signals)) for d in res.commands.values()], self.plant.t_us)
        self.plant.step()
        self.tick += 1
        return res


@pytest.fixture
def session(tmp_path):
    """Remote bus server, the flight-software process, the plant side and a ground
    station; everything is stopped in `finally`, with timeouts, pass or fail."""
    key = secrets.token_hex(32)
    port = _free_udp_port()
    server = RemoteServer().start()
    proc = bus = gcs = None
    try:
        bus = open_bus(server.spec)
        plant = Plant(bus, tmp_path)
        key_file = write_private_file(tmp_path / "signing_key.hex", key + "\n")
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        # the ground station loads the project dialect, as MAVProxy does with --dialect
        gcs.mav = dialect.MAVLink(gcs, srcSystem=255, srcComponent=190)
        gcs.mav.robust_parsing = True
        gcs.first_byte = False   # keep this parser (mavutil swaps in its own on the first MAVLink 2 byte)
        proc = subprocess.Popen(
            [sys.executable, "-m", "firmware_sim", "--can", server.spec, "--config", str(tmp_path / "fsw_config.json"),
             "--mavlink", f"udpout:127.0.0.1:{port}", "--signing-key-file", str(key_file), "--out", str(tmp_path)],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=(tmp_path / "fsw_stderr.log").open("w"))
        plant.wait_for_fsw(proc)
        yield plant, gcs, bytes.fromhex(key), proc, tmp_path
    finally:
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        if gcs is not None:
            gcs.close()
        if bus is not None:
            bus.shutdown()
        server.stop()


def _drain(gcs, into: list, seconds: float = 0.0) -> None:
    deadline = time.monotonic() + seconds
    while True:
        m = gcs.recv_match(blocking=seconds > 0, timeout=0.05)
        if m is not None:
            into.append(m)
        elif time.monotonic() >= deadline:
            return


def _ack(gcs, timeout=5.0):
    m = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout)
    assert m is not None, "no COMMAND_ACK"
    return m


def test_flight_software_process_lockstep_mavlink_session(session):
    plant, gcs, key, proc, out = session
    msgs: list = []
    acks = []
    for _ in range(25):   # 2.5 s of sim time: telemetry at t = 0, 1, 2 s
        res = plant.step()
        acks.append(res.acked)
        _drain(gcs, msgs)
    _drain(gcs, msgs, 0.5)
    assert all(acks)
    kinds = {m.get_type() for m in msgs}
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert hb and hb[0].type == mavutil.mavlink.MAV_TYPE_SPACECRAFT_ORBITER == 45
    assert hb[-1].custom_mode == MODE_ID["detumble"]
    assert "ATTITUDE_QUATERNION" in kinds and "SYS_STATUS" in kinds
    assert DIALECT_MESSAGES <= kinds
    q = [m for m in msgs if m.get_type() == "ATTITUDE_QUATERNION"][-1]
    assert np.linalg.norm([q.q1, q.q2, q.q3, q.q4]) == pytest.approx(1.0, abs=1e-6)
    orbit = [m for m in msgs if m.get_type() == "CUBESAT_ORBIT_STATE"][-1]
    # the EKF's ECI state of a 400 km orbit: |r| = 6778 km within the receiver's noise
    assert np.linalg.norm([orbit.x, orbit.y, orbit.z]) == pytest.approx(6778137.0, abs=100.0)
    assert any(m.get_type() == "STATUSTEXT" for m in msgs)

    # the parameter list: every float gain and limit, in the documented order
    gcs.mav.param_request_list_send(1, 1)
    got = {}
    deadline = time.monotonic() + 10
    while len(got) < len(fsw_params.PARAMS) and time.monotonic() < deadline:
        m = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if m is not None:
            got[m.param_id] = (m.param_value, m.param_index, m.param_count)
    assert set(got) == {p for p, _ in fsw_params.PARAMS}
    assert got["ATT_KP"][0] == pytest.approx(plant.cfg.kp_Nm, rel=1e-6)
    assert got["ATT_KP"][1] == 0 and got["ATT_KP"][2] == len(fsw_params.PARAMS)

    # a signed parameter set changes the running flight software (read back in PARAM_VALUE)
    gcs.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True, link_id=1)
    gcs.mav.param_set_send(1, 1, b"MODE_HOLD_S", 7.5, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    m = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=5, condition="PARAM_VALUE.param_id=='MODE_HOLD_S'")
    assert m is not None and m.param_value == pytest.approx(7.5)
    plant.step()
    msgs.clear()
    _drain(gcs, msgs, 0.3)
    assert any(m.get_type() == "STATUSTEXT" and "hold_s = 7.5" in m.text for m in msgs)

    # unsigned DO_SET_MODE: refused, the mode stays
    gcs.mav.signing.sign_outgoing = False
    target = MODE_ID["sun_point"]
    gcs.mav.command_long_send(1, 1, 176, 0, 1, target, 0, 0, 0, 0, 0)
    assert _ack(gcs).result == mavutil.mavlink.MAV_RESULT_DENIED == 2
    assert plant.step().ack.signals["fsw_mode"] == MODE_ID["detumble"]

    # signed with the run's key: accepted, applied at the next cycle
    gcs.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True, link_id=1)
    gcs.mav.command_long_send(1, 1, 176, 0, 1, target, 0, 0, 0, 0, 0)
    assert _ack(gcs).result == mavutil.mavlink.MAV_RESULT_ACCEPTED == 0
    res = plant.step()
    assert res.ack.signals["fsw_mode"] == target
    msgs.clear()
    for _ in range(12):
        plant.step()
        _drain(gcs, msgs)
    _drain(gcs, msgs, 0.5)
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert hb and hb[-1].custom_mode == target
    assert any(m.get_type() == "STATUSTEXT" and "sun_point" in m.text for m in msgs)

    # a signed burn command (MAV_CMD_USER_1: 5 s, 0.15 mN, along ĥ, RAAN kind) is planned
    gcs.mav.command_long_send(1, 1, 31010, 0, 5.0, 1.5e-4, 2, 1, 0, 0, 0)
    assert _ack(gcs).result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    msgs.clear()
    res = plant.step()
    _drain(gcs, msgs, 0.5)
    assert res.ack.signals["fsw_mode"] == MODE_ID["manoeuvre"]
    assert any(m.get_type() == "STATUSTEXT" and "ground burn" in m.text and "normal" in m.text for m in msgs)

    # a frame of an id the DBC does not know is counted and dropped: FSW_HEARTBEAT.malformed
    import can
    plant.pipe.send([can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False)])
    deadline = time.monotonic() + 5.0
    malformed = 0
    while time.monotonic() < deadline and malformed < 1:
        msg = plant.pipe.recv(0.2)
        if msg is not None and (d := plant.codec.decode(msg)) is not None and d.name == "FSW_HEARTBEAT":
            malformed = d.signals["malformed"]
    assert malformed == 1
    assert plant.step().acked   # and the cycle goes on
