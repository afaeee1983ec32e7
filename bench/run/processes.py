"""The processes and threads a run starts, and the signal handling around them.

Owns launching the flight software (the bundled `python -m firmware_sim` or a foreign
command) and stopping it in order (SIGTERM, then SIGKILL), the `inprocess` flight
software thread, and turning SIGINT/SIGTERM into an orderly end of the run.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shlex
import signal
import subprocess
import sys
import threading
from pathlib import Path

from bench.scenario import Scenario
from bench.run.options import RunOptions
from firmware_sim.process import FswRunner, warm_up
from protocols.can_codec import DBC_PATH
from protocols.lockstep import LockstepClient
from protocols.transport import FramePipe, die_with_parent, open_bus

# ------------------------------------------------------------------------------ process control

def stop_process(p: subprocess.Popen, timeout_s: float = 5.0) -> None:
    if p.poll() is not None:
        return
    p.terminate()
    with contextlib.suppress(OSError):
        p.send_signal(signal.SIGCONT)  # a stopped (hung) process acts on SIGTERM only once resumed
    try:
        p.wait(timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait(timeout_s)

@contextlib.contextmanager
def signals_as_interrupt(received: list, in_loop: list):
    """SIGINT and SIGTERM end the run as interrupted (so a terminated bench still stops
    its processes and finishes its files), and are noted in `received`: a Ctrl-C at a
    terminal also reaches the bus relay, whose end must not be taken for a bus failure.
    Before the tick loop a signal raises KeyboardInterrupt at once; inside it, the loop
    checks `received` at the next tick boundary, so a signal never lands between a frame
    and its log line (the candump log and the frame count stay equal)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_signal(signum, frame):
        received.append(signal.Signals(signum).name)
        if not in_loop:
            raise KeyboardInterrupt(received[-1])
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)

@contextlib.contextmanager
def shielded():
    """No SIGINT / SIGTERM while the run cleans up: a second Ctrl-C must not leave a
    server running or a Parquet file half written."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)

def start_fsw(scn: Scenario, opts: RunOptions, tspec: str, out: Path, fsw_every: int) -> subprocess.Popen:
    key = secrets.token_hex(32)
    (out / "signing_key.hex").write_text(key + "\n")
    url = scn.fsw.mavlink_url
    if url.startswith("udp:"):
        url = "udpout:" + url[4:]  # the flight software sends to the ground station's port
    env = dict(os.environ, CUBESAT_BENCH_CAN=tspec, CUBESAT_BENCH_CONFIG=str(out / "fsw_config.json"),
               CUBESAT_BENCH_OUT=str(out), CUBESAT_BENCH_DBC=str(DBC_PATH))
    command = opts.fsw_command or scn.fsw.command
    if command:
        argv = shlex.split(command.format(can=tspec, config=out / "fsw_config.json", out=out))
    else:
        argv = [sys.executable, "-m", "firmware_sim", "--can", tspec, "--config", str(out / "fsw_config.json"),
                "--out", str(out), "--log-every", str(fsw_every), "--mavlink", url, "--signing-key", key]
    with (out / "fsw_stderr.log").open("w") as stderr:
        # its own session: a Ctrl-C at the terminal reaches the bench only, which then
        # stops the flight software in order (SIGTERM: it finishes its logs)
        return subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL, stdout=stderr, stderr=subprocess.STDOUT,
                                start_new_session=True, preexec_fn=die_with_parent)

def fsw_thread_of(cfg, codec, tspec: str, runner: FswRunner, stop: threading.Event, failure: list):
    """`inprocess`: the bundled flight software answering the lockstep in a thread."""
    fbus = open_bus(tspec)
    client = LockstepClient(FramePipe(fbus, ignore_ids=codec.ids_sent_by("FSW")), codec, runner.on_tick,
                            runner.status)

    def serve():
        try:
            warm_up(cfg, codec)
            runner.heartbeat(client.pipe, 0.0, 0)
            while not stop.is_set():
                client.poll(timeout_s=0.05)
        except Exception as err:  # noqa: BLE001 - reported as the run's end_reason
            failure.append(f"flight software raised {err!r}")
        finally:
            fbus.shutdown()
    return threading.Thread(target=serve, name="fsw", daemon=True)

