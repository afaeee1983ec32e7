"""A foreign flight software's own children end with the run: its whole process group is stopped.

The foreign command is a shell script that starts two children of its own (`sleep 300`,
and one that ignores SIGTERM) and then becomes the minimal B-dot flight software
(examples/minimal_fsw/bdot.py) with `exec`. The bench starts it in its own session, so
its process group is its pid; `bench.run.processes.stop_process` sends the group SIGTERM,
then SIGKILL to what is left after its timeout. Reference: /proc, read for every live
(non-zombie) process whose process group is the flight software's.
"""

import contextlib
import os
import signal
import sys
import time

import pytest

from bench.run.processes import group_members, stop_process
from bench.scenario import REPO_ROOT
from bench.testing import run_bench

pytestmark = [pytest.mark.bus, pytest.mark.timeout(300),
              pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc for process checks")]

BDOT = REPO_ROOT / "examples" / "minimal_fsw" / "bdot.py"


def _script(tmp_path):
    pids = tmp_path / "children.pid"
    script = tmp_path / "fsw.sh"
    script.write_text(f"""#!/bin/sh
sleep 300 &
echo $! >> {pids}
sh -c 'trap "" TERM; sleep 300' &
echo $! >> {pids}
echo $$ >> {pids}
exec {sys.executable} {BDOT} --can "$1"
""")
    return script, pids


def _read_pids(path) -> list[int]:
    return [int(x) for x in path.read_text().split()] if path.exists() else []


def test_foreign_flight_software_children_end_with_the_run(tmp_path):
    script, pids = _script(tmp_path)
    try:
        run = run_bench("scenarios/quickstart.toml", tmp_path / "run", fsw_command=f"sh {script} {{can}}",
                        **{"run.duration_s": 20.0, "output.plots": False})
        assert run.summary["end_reason"] == "completed", run.summary["end_detail"]
        child_sleep, child_deaf, leader = _read_pids(pids)
        assert not group_members(leader)
        for pid in (child_sleep, child_deaf):
            state = None
            with contextlib.suppress(OSError):
                state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
            assert state in (None, "Z"), f"child {pid} of the flight software outlived the run"
    finally:
        for pid in _read_pids(pids):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pid, signal.SIGKILL)


def test_stop_process_escalates_to_sigkill_for_the_group(tmp_path):
    """A group whose members ignore SIGTERM is killed after the timeout; a group whose
    leader has already exited is still found and stopped."""
    import subprocess
    started = []
    try:
        leader = subprocess.Popen(["sh", "-c", "trap '' TERM; sleep 300 & sleep 300 & wait"], start_new_session=True)
        started.append(leader)
        deadline = time.monotonic() + 10
        while len(group_members(leader.pid)) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(group_members(leader.pid)) == 3
        stop_process(leader, timeout_s=1.0)
        assert leader.returncode == -signal.SIGKILL   # it ignored SIGTERM
        assert not group_members(leader.pid)

        orphans = subprocess.Popen(["sh", "-c", "sleep 300 & exit 0"], start_new_session=True)
        started.append(orphans)
        orphans.wait(10)
        assert len(group_members(orphans.pid)) == 1   # the sleep, its parent gone
        stop_process(orphans, timeout_s=2.0)
        assert not group_members(orphans.pid)
    finally:
        for p in started:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
