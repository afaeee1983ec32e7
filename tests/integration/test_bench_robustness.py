"""A run that goes wrong ends within seconds, says why, leaves readable files and no processes.

`cubesat-bench run` is started as a subprocess on a long quickstart (hil, python-can-remote
protocol on loopback, unless a test says another mode); once the tick loop is past 30 s of
sim time (read from can.log, stamped epoch + sim time: records.can_log_sim_time_s) the test kills, stops or
interrupts a process and checks the summary's end_reason against the list in
bench/run/runner.py, the files against their readers (pandas, python-can's log reader),
and /proc for leftover processes. Time is bounded only by a hang guard (HANG_GUARD_S)
that a working run never meets whatever the machine's load; the times to exit themselves
are figures of `benchmarks/bench_reliability.py` (docs/reliability.md). A bench killed with
SIGKILL is recovered by `cubesat-bench recover`.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pandas as pd
import pytest

from bench.outputs.records import can_log_sim_time_s
from bench.run.processes import children_of, group_members
from bench.scenario import REPO_ROOT

pytestmark = [pytest.mark.bus, pytest.mark.timeout(150),
              pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc for process checks")]

QUICKSTART = REPO_ROOT / "scenarios" / "quickstart.toml"

def _gone(pid: int, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return True
        if state == "Z":  # exited, waiting to be reaped by its new parent
            return True
        time.sleep(0.05)
    return False


@pytest.fixture
def start_run(tmp_path):
    """start_run(min_sim_s, own_group=False) -> (proc, out, fsw pid, relay pid): a
    `cubesat-bench run` subprocess past min_sim_s of sim; always ended with a timeout."""
    procs = []

    def start(min_sim_s: float, own_group: bool = False, mode: str = "hil", extra=(), prefix=None):
        out = tmp_path / "run"
        cmd = [sys.executable, "-m", "bench", "run", str(QUICKSTART), "--duration", "5000", "--out", str(out),
               "--quiet", "--mode", mode, "--set", "output.plots=false", "--set", "output.fsw_rate_hz=10.0",
               *extra]
        if prefix is not None:   # the bench's entry point behind a few lines of Python (a patched plant)
            cmd = [sys.executable, "-c", prefix + "\nfrom bench.cli.main import main\nraise SystemExit(main())",
                   *cmd[3:]]
        proc = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=own_group)
        procs.append(proc)
        deadline = time.monotonic() + 120
        while can_log_sim_time_s(out / "can.log") < min_sim_s:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, f"the run did not reach {min_sim_s} s of sim time"
            time.sleep(0.1)
        kids = children_of(proc.pid)
        fsw = [p for p, c in kids.items() if "firmware_sim" in c]
        relay = [p for p, c in kids.items() if "can_hub" in c or "can_remote" in c]
        if mode == "hil":
            assert len(fsw) == 1 and len(relay) == 1, kids
            return proc, out, fsw[0], relay[0]
        assert not kids, kids
        return proc, out, None, None
    try:
        yield start
    finally:
        for proc in procs:
            kids = children_of(proc.pid)
            if proc.poll() is None:
                proc.kill()
            proc.communicate(timeout=30)
            for pid in kids:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGCONT)   # a stopped process is reaped only once it runs
                    os.kill(pid, signal.SIGKILL)


# A hang guard, not a speed target (the machine is shared; the times to exit are
# figures in docs/reliability.md): the bench's own limits are 3 s without an
# acknowledged tick, 5 s to stop each process, 5 s for the tick loop to reach a tick
# boundary after a signal, so 30 s only fails on a run that does not end by itself.
HANG_GUARD_S = 30.0


def _end(proc, out: Path, t_event: float) -> tuple[dict, float]:
    proc.wait(timeout=60)
    elapsed = time.monotonic() - t_event
    return json.loads((out / "summary.json").read_text()), elapsed


def _files_readable(out: Path, summary: dict) -> pd.DataFrame:
    truth = pd.read_parquet(out / "truth.parquet")
    fsw = pd.read_parquet(out / "fsw.parquet")
    assert len(truth) >= 24  # at least the 12 s of sim at 2 Hz reached before the event
    assert truth["t_s"].iloc[-1] <= summary["sim_time_s"] + 1e-9
    frames = sum(1 for _ in can.LogReader(str(out / "can.log")))
    assert frames == summary["can_frames"] > 0
    assert not (out / "fsw.arrows").exists() and not (out / "truth.arrows").exists()
    return fsw


def test_killed_flight_software_ends_run_as_fsw_crashed(start_run):
    proc, out, fsw_pid, relay_pid = start_run(30.0)  # past the first batch of fsw.arrows at 10 Hz
    os.kill(fsw_pid, signal.SIGKILL)
    summary, elapsed = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "fsw_crashed", summary["end_detail"]
    assert "-9" in summary["end_detail"]  # the exit code of a SIGKILL
    assert elapsed < HANG_GUARD_S
    assert proc.returncode == 1
    fsw = _files_readable(out, summary)
    # the killed process's Arrow stream, finished by the bench: every batch it wrote (one per
    # 256 rows or per second of wall time, firmware_sim.log.RowLog, whichever comes first: on
    # a loaded machine the wall-time flush comes first), from tick 0 in order with no gap
    assert len(fsw) >= 24
    assert (fsw["tick"].to_numpy() == np.arange(len(fsw))).all()
    assert _gone(relay_pid)


def test_stopped_flight_software_ends_run_as_fsw_hung(start_run):
    proc, out, fsw_pid, relay_pid = start_run(12.0)
    os.kill(fsw_pid, signal.SIGSTOP)
    summary, elapsed = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "fsw_hung", summary["end_detail"]
    assert elapsed < HANG_GUARD_S
    _files_readable(out, summary)
    assert _gone(fsw_pid) and _gone(relay_pid)


def test_killed_bus_relay_ends_run_as_bus_failed(start_run):
    proc, out, fsw_pid, relay_pid = start_run(12.0)
    os.kill(relay_pid, signal.SIGKILL)
    summary, elapsed = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "bus_failed", summary["end_detail"]
    assert elapsed < HANG_GUARD_S
    _files_readable(out, summary)
    assert _gone(fsw_pid)


@pytest.mark.parametrize("target", ["bench", "process group"])
def test_sigint_ends_run_as_interrupted_with_readable_files(start_run, target):
    """SIGINT to the bench, or to its whole process group as a Ctrl-C at a terminal does
    (the bus relay gets it too and quits: still `interrupted`, not `bus_failed`)."""
    proc, out, fsw_pid, relay_pid = start_run(12.0, own_group=target == "process group")
    if target == "bench":
        proc.send_signal(signal.SIGINT)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    summary, elapsed = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "interrupted", summary["end_detail"]
    assert elapsed < HANG_GUARD_S
    fsw = _files_readable(out, summary)
    # the flight software got SIGTERM and closed its own log: every cycle up to the end, at 10 Hz
    assert len(fsw) >= 120
    assert _gone(fsw_pid) and _gone(relay_pid)


def _no_processes_left(*pids) -> None:
    for pid in pids:
        if pid is not None:
            assert _gone(pid), f"process {pid} outlived the run"
            assert not group_members(pid), f"process group {pid} outlived the run"


@pytest.mark.parametrize("mode,sig", [("hil", signal.SIGINT), ("inprocess", signal.SIGINT),
                                      ("direct", signal.SIGINT), ("hil", signal.SIGTERM),
                                      ("direct", signal.SIGTERM)],
                         ids=lambda v: v.name if isinstance(v, signal.Signals) else v)
def test_signal_ends_run_in_every_mode_with_summary(start_run, mode, sig):
    proc, out, fsw_pid, relay_pid = start_run(12.0, mode=mode)
    proc.send_signal(sig)
    summary, _ = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "interrupted", summary["end_detail"]
    assert sig.name in summary["end_detail"]
    assert proc.returncode == 1
    _files_readable(out, summary)
    _no_processes_left(fsw_pid, relay_pid)


@pytest.mark.parametrize("relay", ["hub", "can_remote"])
def test_stopped_relay_ends_run_as_bus_failed(start_run, relay):
    """SIGSTOP on the relay: the plant's ticks go unanswered, the bench names the stopped
    relay, and its own close of the connection (which python-can-remote's client would wait
    on for ever) is bounded; the stopped relay is still ended."""
    proc, out, fsw_pid, relay_pid = start_run(12.0, extra=("--relay", relay))
    os.kill(relay_pid, signal.SIGSTOP)
    summary, _ = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "bus_failed", summary["end_detail"]
    assert "stopped" in summary["end_detail"] and str(relay_pid) in summary["end_detail"]
    _files_readable(out, summary)
    _no_processes_left(fsw_pid, relay_pid)


def test_sigint_while_relay_is_stopped_ends_run_as_interrupted(start_run):
    proc, out, fsw_pid, relay_pid = start_run(12.0, extra=("--relay", "can_remote"))
    os.kill(relay_pid, signal.SIGSTOP)
    proc.send_signal(signal.SIGINT)
    summary, _ = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "interrupted", summary["end_detail"]
    _files_readable(out, summary)
    _no_processes_left(fsw_pid, relay_pid)


# a plant step that never returns and never reaches the tick loop's signal check (a pure
# Python loop, as the unbounded cache refresh of a diverged plant was)
_STUCK_PLANT = """
import pathlib
import plant.plant as pp
_step = pp.Plant.step
def step(self):
    if self.tick >= 300:
        pathlib.Path({marker!r}).touch()
        while True:
            pass
    _step(self)
pp.Plant.step = step
"""


def test_sigint_ends_a_tick_loop_stuck_in_python(start_run, tmp_path):
    """The signal is noted at once; the loop does not come back to a tick boundary, so
    after bench.run.processes.INTERRUPT_GRACE_S (5 s) it is interrupted where it is."""
    marker = tmp_path / "stuck"
    proc, out, _, _ = start_run(12.0, mode="direct", prefix=_STUCK_PLANT.format(marker=str(marker)))
    deadline = time.monotonic() + 60
    while not marker.exists():   # tick 300 (30 s) reached: stuck from now on
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    summary, _ = _end(proc, out, time.monotonic())
    assert summary["end_reason"] == "interrupted", summary["end_detail"]
    assert "stuck" in summary["end_detail"]
    assert summary["ticks"] == 300
    pd.read_parquet(out / "truth.parquet")
    pd.read_parquet(out / "fsw.parquet")


@pytest.mark.parametrize("mode,command", [("hil", "recover"), ("direct", "report")])
def test_killed_bench_is_recovered(start_run, mode, command):
    """SIGKILL to the bench: no clean-up runs; `cubesat-bench recover` (or `report`, which
    recovers first) turns the streams left (truth.arrows; fsw.arrows in direct, the hil
    flight software finishes its own log when its parent dies) into Parquet with every
    complete batch, and writes the summary."""
    proc, out, fsw_pid, relay_pid = start_run(70.0, mode=mode, extra=("--set", "output.truth_rate_hz=10.0"))
    proc.kill()
    proc.wait(timeout=30)
    _no_processes_left(fsw_pid, relay_pid)   # PR_SET_PDEATHSIG: they get SIGTERM when the bench dies
    assert (out / "truth.arrows").exists() and not (out / "summary.json").exists()
    killed_at = can_log_sim_time_s(out / "can.log")
    done = subprocess.run([sys.executable, "-m", "bench", command, str(out)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "end_reason killed" in done.stdout
    assert command != "report" or (out / "report.html").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "killed"
    assert "truth.arrows" in summary["end_detail"]
    truth = pd.read_parquet(out / "truth.parquet")
    fsw = pd.read_parquet(out / "fsw.parquet")
    # truth at 10 Hz, batches of 256 rows or one second of wall time: every complete batch up
    # to the kill (t >= 70 s: at least two full batches)
    assert len(truth) >= 512 and truth["tick"].is_monotonic_increasing
    # less than one 25.6 s batch lost; can.log (buffered) may lag the last batch by a few ticks
    assert killed_at - 25.6 - 1.0 < truth["t_s"].iloc[-1] < killed_at + 2.0
    assert len(fsw) >= 256
    assert summary["truth_rows"] == len(truth)
    assert summary["sim_time_s"] == pytest.approx(max(truth["t_s"].iloc[-1], fsw["t_s"].iloc[-1]))
    assert not (out / "truth.arrows").exists() and not (out / "fsw.arrows").exists()
    assert sum(1 for _ in can.LogReader(str(out / "can.log"))) == summary["can_frames"] > 0


# NaN written into the body rate at tick 2000 (200 s), as a plant diverging mid-run does (the
# scenario loader refuses such values at the start, so the corruption comes mid-run)
_DIVERGING_PLANT = """
import numpy as np
import plant.plant as pp
_step = pp.Plant.step
def step(self):
    if self.tick == 2000:
        self._qvel[3] = np.nan
    _step(self)
pp.Plant.step = step
"""


def test_diverged_plant_ends_a_bench_process_with_its_summary(start_run):
    """The whole command, not just the run function: exit code 1, end_reason
    plant_diverged naming tick 2000 and the body rate, readable files, nothing left."""
    proc, out, fsw_pid, relay_pid = start_run(12.0, prefix=_DIVERGING_PLANT)
    proc.wait(timeout=120)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "plant_diverged", summary["end_detail"]
    assert summary["diverged"]["tick"] == 2000 and "w_body_radps" in summary["diverged"]["state"]
    assert proc.returncode == 1
    _files_readable(out, summary)
    _no_processes_left(fsw_pid, relay_pid)
