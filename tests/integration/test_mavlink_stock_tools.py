"""The project dialect as stock tools take it: pymavlink's ``mavgen.py`` on
protocols/mavlink/cubesat.xml where it ships, and ``mavlogdump.py --dialect cubesat``
decoding every project message of a tlog (no UNKNOWN_540xx) once the generated module
sits among pymavlink's dialects, as docs/interface.md "Stock tools" tells a user to do.

The installed pymavlink is never written to: the test lays a copy of its package (files
linked, not copied) with the generated dialect added in front of it on PYTHONPATH.

References: pymavlink 2.4.50 (mavgen.py: --lang, --wire-protocol, --output; mavutil's
set_dialect imports pymavlink.dialects.v20.NAME when MAVLINK20 is set; mavlogdump.py's
--dialect; tools print UNKNOWN_<id> for a message their dialect lacks), issue 16
(2 100 of 3 004 tlog messages shown as UNKNOWN_54000-54005; mavgen failing on the
shipped XML for want of its include).
"""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pymavlink
import pytest

from protocols.mavlink import cubesat as D
from protocols.mavlink.generate import XML
from protocols.mavlink_link import TlogWriter

BIN = Path(sys.executable).parent
PROJECT_IDS = range(54000, 54006)


def _tool(name: str) -> Path:
    path = BIN / name
    if not path.exists():
        pytest.skip(f"{name} is not installed beside {sys.executable} (pymavlink installs it)")
    return path


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("MAVLINK_DIALECT", "MAVLINK20", "PYTHONPATH")}
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """mavgen.py run as a user runs it, on the XML as shipped."""
    out = tmp_path_factory.mktemp("mavgen") / "cubesat.py"
    r = subprocess.run([sys.executable, str(_tool("mavgen.py")), "--lang", "Python3", "--wire-protocol", "2.0",
                        "--output", str(out), str(XML)], capture_output=True, text=True, timeout=300,
                       cwd=out.parent, env=_env())
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return out


def test_mavgen_runs_on_the_shipped_xml(generated):
    spec = importlib.util.spec_from_file_location("cubesat_generated", generated)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for msg_id in (*PROJECT_IDS, 0, 33, 24, 30, 435, 436):   # ours, common's, development's
        assert mod.mavlink_map[msg_id].crc_extra == D.mavlink_map[msg_id].crc_extra, msg_id
    assert mod.CUBESAT_MODE_SUN_ACQ == 2


@pytest.fixture(scope="module")
def pymavlink_with_dialect(generated, tmp_path_factory) -> Path:
    """A site directory whose pymavlink is the installed one plus dialects/v20/cubesat.py."""
    site = tmp_path_factory.mktemp("site")
    src = Path(pymavlink.__file__).resolve().parent
    dst = site / "pymavlink"
    dst.mkdir()
    for entry in src.iterdir():
        if entry.name != "dialects":
            (dst / entry.name).symlink_to(entry)
    (dst / "dialects").mkdir()
    for entry in (src / "dialects").iterdir():
        if entry.name != "v20":
            (dst / "dialects" / entry.name).symlink_to(entry)
    (dst / "dialects" / "v20").mkdir()
    for entry in (src / "dialects" / "v20").iterdir():
        if entry.suffix in (".py", ".xml"):
            (dst / "dialects" / "v20" / entry.name).symlink_to(entry)
    (dst / "dialects" / "v20" / "cubesat.py").symlink_to(generated)
    return site


@pytest.fixture
def tlog(tmp_path) -> Path:
    mav = D.MAVLink(None, srcSystem=1, srcComponent=1)
    msgs = [mav.heartbeat_encode(45, 0, 1, 1, 4),
            mav.cubesat_orbit_state_encode(1_000_000, 6778137.0, 0, 0, 0, 7668.5, 0, 0, 2),
            mav.cubesat_wheels_encode(1_000_000, [1.5] * 6, [0.0] * 6, [1e-4] * 6, [1] * 6, 3),
            mav.cubesat_thrust_encode(1_000_000, 1e-4, 1e-4, 1e-6, 0.01, 0, 1),
            mav.cubesat_attitude_est_encode(1_000_000, [1, 0, 0, 0], [0.01] * 3, [0.0] * 3, 1e-6, 3),
            mav.cubesat_orbit_ekf_encode(1_000_000, 6778137.0, 0, 0, 0, 7668.5, 0, [1.0] * 3, [1e-4] * 3,
                                         [0.0] * 3, [0.0] * 3, 2.5, 0),
            mav.cubesat_energy_encode(1_000_000, -2.94e7, 12.5, -4.2e-7, 2),
            mav.current_mode_encode(0, 1, 1)]
    path = tmp_path / "mavlink.tlog"
    with TlogWriter(path) as w:
        for i, m in enumerate(msgs):
            m.pack(mav)
            w.write(m, unix_s=1_893_456_000.0 + i)
    return path


def _dump(tlog: Path, site: Path | None, dialect: str) -> str:
    env = _env(MAVLINK20="1", **({"PYTHONPATH": str(site)} if site else {}))
    r = subprocess.run([sys.executable, str(_tool("mavlogdump.py")), "--dialect", dialect, str(tlog)],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_mavlogdump_decodes_every_project_message(tlog, pymavlink_with_dialect):
    out = _dump(tlog, pymavlink_with_dialect, "cubesat")
    assert "UNKNOWN" not in out
    for kind in ("CUBESAT_ORBIT_STATE", "CUBESAT_WHEELS", "CUBESAT_THRUST", "CUBESAT_ATTITUDE_EST",
                 "CUBESAT_ORBIT_EKF", "CUBESAT_ENERGY", "CURRENT_MODE", "HEARTBEAT"):
        assert f"{kind} {{" in out, kind
    assert "vy : 7668.5" in out and "count : 3" in out


def test_without_the_dialect_mavlogdump_shows_unknown(tlog):
    """What a user saw before (issue 16): the same log through the stock default dialect."""
    out = _dump(tlog, None, "ardupilotmega")
    assert all(f"UNKNOWN_{i}" in out for i in PROJECT_IDS)
