"""The flight-software process's ground link under the inputs of issue 13, lockstepped by
the test's plant on a python-can-remote bus (the `Plant` of test_fsw_process) with a
plain pymavlink ground station on UDP loopback.

References: issue 13 (an unsigned BDOT_GAIN = NaN crashed the next cycle; a signed burn
with thrust = inf was ACKed and then crashed the orbit EKF; one 65 KB garbage datagram
swallowed the next signed command; the key was on the command line; the socket was bound
to 0.0.0.0); MAVLink common.xml (COMMAND_ACK results, PARAM_ERROR, STATUSTEXT); the
MAVLink 2 signing specification; MAVProxy's passphrase derivation (SHA-256).
"""
from __future__ import annotations

import math
import os
import secrets
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from pymavlink import mavutil

from firmware_sim.config import MODE_ID
from firmware_sim.process import MAV_CMD_BURN
from protocols.mavlink import cubesat as dialect
from protocols.mavlink_link import key_from_passphrase, write_private_file
from protocols.transport import RemoteServer, open_bus
from tests.integration.test_fsw_process import Plant, _free_udp_port

pytestmark = pytest.mark.bus
ROOT = Path(__file__).resolve().parents[2]
SYSTEM_ID = 7   # not the default 1: the run's own id, as a second run on the machine would have


def _stop(proc) -> str:
    """SIGTERM, then SIGKILL after a timeout; the process's stderr."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.stderr_path.read_text()


@pytest.fixture
def session(tmp_path):
    passphrase = secrets.token_urlsafe(24)
    secret = write_private_file(tmp_path / "signing_passphrase.txt", passphrase + "\n")
    port = _free_udp_port()
    server = RemoteServer().start()
    proc = bus = gcs = None
    try:
        bus = open_bus(server.spec)
        plant = Plant(bus, tmp_path)
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        gcs.mav = dialect.MAVLink(gcs, srcSystem=255, srcComponent=190)
        gcs.mav.robust_parsing = True
        gcs.first_byte = False
        stderr_path = tmp_path / "fsw_stderr.log"
        proc = subprocess.Popen(
            [sys.executable, "-m", "firmware_sim", "--can", server.spec, "--config", str(tmp_path / "fsw_config.json"),
             "--mavlink", f"udpout:127.0.0.1:{port}", "--system-id", str(SYSTEM_ID),
             "--signing-passphrase-file", str(secret), "--out", str(tmp_path)],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=stderr_path.open("w"))
        proc.stderr_path = stderr_path
        plant.wait_for_fsw(proc)
        yield plant, gcs, passphrase, proc
    finally:
        if proc is not None:
            _stop(proc)
        if gcs is not None:
            gcs.close()
        if bus is not None:
            bus.shutdown()
        server.stop()


def _wait(gcs, kind, timeout=5.0, **fields):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = gcs.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is not None and all(getattr(m, k) == v for k, v in fields.items()):
            return m
    raise AssertionError(f"no {kind} {fields}")


def _steps(plant, gcs, n, into=None):
    for _ in range(n):
        assert plant.step().acked
        while (m := gcs.recv_match(blocking=False)) is not None:
            if into is not None:
                into.append(m)


def test_ground_link_of_the_process_survives_issue_13(session):
    plant, gcs, passphrase, proc = session
    key = key_from_passphrase(passphrase)
    # the secret is nowhere on the command line, the MAVLink socket is on loopback only
    assert passphrase not in " ".join(psutil.Process(proc.pid).cmdline())
    udp = [c for c in psutil.Process(proc.pid).net_connections(kind="udp4")]
    assert udp and all(c.laddr.ip == "127.0.0.1" for c in udp)
    hb = _wait(gcs, "HEARTBEAT")
    assert hb.get_srcSystem() == SYSTEM_ID
    _steps(plant, gcs, 25)   # detumbling on real magnetometer frames

    # unsigned, then signed BDOT_GAIN = NaN: both refused, the detumble goes on
    gcs.mav.param_set_send(SYSTEM_ID, 1, b"BDOT_GAIN", math.nan, 9)
    assert _wait(gcs, "PARAM_ERROR").error == mavutil.mavlink.MAV_PARAM_ERROR_PERMISSION_DENIED
    gcs.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True, link_id=1)
    gcs.mav.param_set_send(SYSTEM_ID, 1, b"BDOT_GAIN", math.nan, 9)
    assert _wait(gcs, "PARAM_ERROR").error == mavutil.mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    texts = []
    _steps(plant, gcs, 20, texts)
    assert plant.step().ack.signals["fsw_mode"] == MODE_ID["detumble"] and proc.poll() is None
    assert any(m.get_type() == "STATUSTEXT" and "BDOT_GAIN = nan refused" in m.text for m in texts)

    # a signed command to another system id (a parallel run's vehicle) is not for this one
    gcs.mav.command_long_send(1, 1, 176, 0, 1, MODE_ID["sun_point"], 0, 0, 0, 0, 0)
    _steps(plant, gcs, 3)
    assert plant.step().ack.signals["fsw_mode"] == MODE_ID["detumble"]

    # sun pointing, then a signed burn with thrust = inf: DENIED, nothing planned, the EKF stays finite
    gcs.mav.command_long_send(SYSTEM_ID, 1, 176, 0, 1, MODE_ID["sun_point"], 0, 0, 0, 0, 0)
    assert _wait(gcs, "COMMAND_ACK", command=176).result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    gcs.mav.command_long_send(SYSTEM_ID, 1, MAV_CMD_BURN, 0, 5.0, math.inf, 0, 0, 0, 0, 0)
    assert _wait(gcs, "COMMAND_ACK", command=MAV_CMD_BURN).result == mavutil.mavlink.MAV_RESULT_DENIED
    seen = []
    _steps(plant, gcs, 25, seen)
    assert plant.step().ack.signals["fsw_mode"] == MODE_ID["sun_point"] and proc.poll() is None
    orbit = [m for m in seen if m.get_type() == "CUBESAT_ORBIT_STATE"]
    assert orbit and all(math.isfinite(v) for m in orbit for v in (m.x, m.y, m.z, m.vx, m.vy, m.vz))

    # a 65 KB garbage datagram, then a signed command: the command is executed
    gcs.write(os.urandom(65_000))
    gcs.mav.command_long_send(SYSTEM_ID, 1, 176, 0, 1, MODE_ID["nominal"], 0, 0, 0, 0, 0)
    assert _wait(gcs, "COMMAND_ACK", command=176).result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert plant.step().ack.signals["fsw_mode"] == MODE_ID["nominal"]
    stderr = _stop(proc)
    assert proc.returncode == 0
    assert "from 127.0.0.1:" in stderr and f"system {SYSTEM_ID}" in stderr
    assert "'param_set_range': 1" in stderr and "'param_set_unsigned': 1" in stderr and "'bad_data'" in stderr


def _run_fsw(tmp_path, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "firmware_sim", "--can", "virtual:cubesat-keytest",
                           "--mavlink", "udpout:127.0.0.1:9", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_key_readable_by_others_or_on_the_command_line_is_refused(tmp_path):
    key_file = write_private_file(tmp_path / "key.hex", "ab" * 32 + "\n")
    os.chmod(key_file, 0o644)
    r = _run_fsw(tmp_path, "--signing-key-file", str(key_file))
    assert r.returncode == 2 and "mode 0644" in r.stderr and f"chmod 600 {key_file}" in r.stderr
    assert "Traceback" not in r.stderr
    r = _run_fsw(tmp_path, "--signing-key", "ab" * 32)
    assert r.returncode == 2 and "visible to every user" in r.stderr and "Traceback" not in r.stderr
