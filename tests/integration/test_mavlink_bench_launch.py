"""The bench's side of the ground link: the MAVLink instance of a run (port, system id,
lock) and the launch of the bundled flight software with its signing secret in a
private file.

References: PX4 SITL's instance offsets (each instance i on its own ports, system id
1 + i), docs/interface.md "MAVLink" (port = the URL's port + 10 i), the MAVLink 2
signing key derivation of MAVProxy (SHA-256 of the passphrase), POSIX file modes.
"""
from __future__ import annotations

import os
import stat
import time
from pathlib import Path

import psutil
import pytest

from bench.run.build import build_sensors, fsw_config, spacecraft_of
from bench.run.options import RunOptions
from bench.run.processes import SIGNING_PASSPHRASE_FILE, instance_lock, plan_mavlink, start_fsw, stop_process
from bench.scenario import load_scenario
from protocols.mavlink_link import load_signing_key

pytestmark = pytest.mark.bus
ROOT = Path(__file__).resolve().parents[2]
QUICKSTART = ROOT / "scenarios" / "quickstart.toml"


def _close(*plans):
    for p in plans:
        if p.lock_fd is not None:
            os.close(p.lock_fd)


def test_two_runs_take_distinct_instances():
    scn = load_scenario(QUICKSTART)
    a = plan_mavlink(scn)
    b = plan_mavlink(scn)
    try:
        assert a.lock_fd is not None and b.lock_fd is not None and a.instance != b.instance
        for p in (a, b):
            assert p.url == f"udpout:127.0.0.1:{14550 + 10 * p.instance}" and p.system_id == 1 + p.instance
            assert p.ground_url == f"udpin:127.0.0.1:{14550 + 10 * p.instance}" and p.bind == "127.0.0.1"
        assert instance_lock(a.instance) is None          # held while the run lives
    finally:
        _close(a, b)
    c = plan_mavlink(scn)
    try:
        assert c.instance <= max(a.instance, b.instance)   # a freed instance is taken again
    finally:
        _close(c)


def test_pinned_instance_system_id_and_bind():
    scn = load_scenario(QUICKSTART, ["fsw.mavlink_instance=3", "fsw.mavlink_system_id=42",
                                     'fsw.mavlink_bind="0.0.0.0"'])
    p = plan_mavlink(scn)
    try:
        assert (p.url, p.system_id, p.bind, p.instance) == ("udpout:127.0.0.1:14580", 42, "0.0.0.0", 3)
    finally:
        _close(p)


def test_bad_bind_address_is_a_scenario_error():
    from bench.scenario import ScenarioError
    with pytest.raises(ScenarioError, match="fsw.mavlink_bind"):
        load_scenario(QUICKSTART, ['fsw.mavlink_bind="everywhere"'])
    with pytest.raises(ScenarioError, match="fsw.mavlink_url"):
        load_scenario(QUICKSTART, ['fsw.mavlink_url="udp:127.0.0.1:99999"'])


def test_bundled_flight_software_gets_its_secret_privately(tmp_path, capsys):
    """The passphrase file is 0600 from creation, the command line names only its path,
    the socket is on loopback, and the instance stays locked while the process lives."""
    scn = load_scenario(QUICKSTART, ['run.mode="hil"'])
    spec = spacecraft_of(scn)
    (tmp_path / "fsw_config.json").write_text(fsw_config(scn, spec, build_sensors(scn, spec)).to_json())
    proc = start_fsw(scn, RunOptions(out_dir=tmp_path), "virtual:cubesat-launch-test", tmp_path, 1)
    try:
        said = capsys.readouterr().err
        assert "MAVLink: flight software system" in said and "bound to 127.0.0.1" in said
        instance = int(said.split("instance ")[1].split(")")[0])
        secret = tmp_path / SIGNING_PASSPHRASE_FILE
        assert stat.S_IMODE(secret.stat().st_mode) == 0o600
        passphrase = secret.read_text().strip()
        assert len(load_signing_key(secret, passphrase=True)) == 32
        cmdline = " ".join(psutil.Process(proc.pid).cmdline())
        assert passphrase not in cmdline and str(secret) in cmdline
        assert instance_lock(instance) is None
        deadline = time.monotonic() + 60
        udp = []
        while not udp and time.monotonic() < deadline and proc.poll() is None:
            udp = psutil.Process(proc.pid).net_connections(kind="udp4")
            time.sleep(0.2)
        assert udp and all(c.laddr.ip == "127.0.0.1" for c in udp)
    finally:
        stop_process(proc, timeout_s=10)
    fd = instance_lock(instance)   # released with the process
    assert fd is not None
    os.close(fd)
