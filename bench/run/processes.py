"""The processes and threads a run starts, and the signal handling around them.

Owns launching the flight software (the bundled `python -m firmware_sim` or a foreign
command) and stopping it in order (SIGTERM, then SIGKILL, to its whole process group:
a foreign flight software's own children go with it), the `inprocess` flight
software thread, and turning SIGINT/SIGTERM into an orderly end of the run, with a
time limit: a tick loop that does not reach its next tick boundary within
`INTERRUPT_GRACE_S` of the signal is interrupted where it is.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import os
import secrets
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench.scenario import Scenario
from bench.run.options import RunOptions
from firmware_sim import nvm
from firmware_sim.log import finish_stream
from firmware_sim.process import FswRunner, warm_up
from protocols.can_codec import DBC_PATH
from protocols.lockstep import LockstepClient
from protocols.transport import FramePipe, die_with_parent, echoes_own_frames, open_bus

# ------------------------------------------------------------------------------ process control

INTERRUPT_GRACE_S = 5.0   # a signalled tick loop stuck longer than this is interrupted where it is


def children_of(pid: int) -> dict[int, str]:
    """Live direct children of `pid` and their command lines, from /proc (empty without it):
    what a run started, for the checks that it left nothing behind."""
    out = {}
    proc = Path("/proc")
    for entry in (proc.iterdir() if proc.is_dir() else ()):
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            if fields[0] != "Z" and int(fields[1]) == pid:
                out[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError, IndexError):
            continue
    return out


def kill_children(pid: int, words: tuple[str, ...]) -> list[int]:
    """SIGCONT then SIGKILL every live child of `pid` whose command line holds one of
    `words`: what a test starts its finally with, so that no process outlives it."""
    killed = []
    for child, cmd in children_of(pid).items():
        if any(w in cmd for w in words):
            for sig in (signal.SIGCONT, signal.SIGKILL):
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(child, sig)
            killed.append(child)
    return killed


def group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group `pgid`, from /proc; without /proc,
    [pgid] while the group exists."""
    proc = Path("/proc")
    if not proc.is_dir():
        try:
            os.killpg(pgid, 0)
        except (ProcessLookupError, PermissionError):
            return []
        return [pgid]
    out = []
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if len(fields) > 2 and fields[0] != "Z" and int(fields[2]) == pgid:
            out.append(int(entry.name))
    return out


def _leads_own_group(p: subprocess.Popen) -> bool:
    """True if p was started as its own process group (start_new_session), so that the
    group id is its pid and the group is not the bench's."""
    try:
        return os.getpgid(p.pid) == p.pid != os.getpgrp()
    except ProcessLookupError:   # exited and reaped: its group, if any is left, still has its id
        return p.pid != os.getpgrp() and bool(group_members(p.pid))


def stop_process(p: subprocess.Popen, timeout_s: float = 5.0) -> None:
    """Stop p and, when it leads its own process group, everything in that group:
    SIGTERM (and SIGCONT, so that a stopped process acts on it), then SIGKILL to what is
    left after `timeout_s`. Returns within about 2 x timeout_s whatever the processes do."""
    group = _leads_own_group(p)
    if p.poll() is not None and not group:
        return

    def send(sig):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            if group:
                os.killpg(p.pid, sig)
            elif p.poll() is None:
                p.send_signal(sig)

    def settled(deadline: float) -> bool:
        while True:
            if p.poll() is None:
                try:
                    p.wait(max(0.0, min(0.05, deadline - time.monotonic())))
                except subprocess.TimeoutExpired:
                    pass
            if p.poll() is not None:
                if not (group and group_members(p.pid)):
                    return True
                time.sleep(0.05)   # the leader is gone, some of its group not yet
            if time.monotonic() >= deadline:
                return False

    send(signal.SIGTERM)
    send(signal.SIGCONT)  # a stopped (hung) process acts on SIGTERM only once resumed
    if settled(time.monotonic() + timeout_s):
        return
    send(signal.SIGKILL)
    settled(time.monotonic() + timeout_s)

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
        if len(received) == 1 and hasattr(signal, "setitimer"):
            signal.setitimer(signal.ITIMER_REAL, INTERRUPT_GRACE_S)

    def on_grace_over(signum, frame):
        # the loop did not reach a tick boundary in time: it is stuck, interrupt it there
        raise KeyboardInterrupt(f"{received[0]}, tick loop stuck for {INTERRUPT_GRACE_S:.0f} s")
    watched = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGALRM] if hasattr(signal, "setitimer") else [])
    old = {s: signal.getsignal(s) for s in watched}
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    if hasattr(signal, "setitimer"):
        signal.signal(signal.SIGALRM, on_grace_over)
    try:
        yield
    finally:
        _disarm_grace()
        for s, h in old.items():
            if h is not None:   # None: a handler not installed from Python, left as it is
                signal.signal(s, h)


def _disarm_grace() -> None:
    if hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread():
        signal.setitimer(signal.ITIMER_REAL, 0)

@contextlib.contextmanager
def shielded():
    """No SIGINT / SIGTERM while the run cleans up: a second Ctrl-C must not leave a
    server running or a Parquet file half written."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _disarm_grace()   # the run is ending already: the clean-up is not to be cut short
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)

MAVLINK_PORT_STRIDE = 10   # PX4 SITL's instance offset
_INSTANCE_OF_RUN: dict[str, int] = {}   # output directory -> the MAVLink instance its flight software took
MAVLINK_INSTANCES = 100    # instances tried before a run gives up
SIGNING_PASSPHRASE_FILE = "signing_passphrase.txt"


@dataclasses.dataclass(frozen=True)
class MavlinkPlan:
    """What the flight software of one run uses on MAVLink, and the lock that keeps
    another run from using it too (an open file descriptor, inherited by the flight
    software, so the instance stays taken exactly as long as the process lives)."""

    url: str            # as the flight software opens it (udp: becomes udpout:)
    ground_url: str     # what a ground station opens to talk to this run
    system_id: int
    bind: str
    instance: int
    lock_fd: int | None


def instance_lock(instance: int) -> int | None:
    """An fd holding the lock of MAVLink instance ``instance``, or None if another run has it.
    The lock files live in the shared temporary directory so that every user's runs see
    each other's (opened read-only: a lock file another user created still locks)."""
    path = Path(tempfile.gettempdir()) / f"cubesat-bench-mavlink-{instance}.lock"
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _with_port(url: str, port: int) -> str:
    head, _, _ = url.rpartition(":")
    return f"{head}:{port}"


def plan_mavlink(scn: Scenario, instance: int | None = None) -> MavlinkPlan:
    """Instance, port, system id and bind address of this run's MAVLink link
    (docs/interface.md, "MAVLink"): instance i = `instance`, the scenario's, or the
    first one no other run holds; port = the URL's port + 10 i; system id = 1 + i
    unless given."""
    from protocols.mavlink_link import parse_mavlink_url
    fs = scn.fsw
    parsed = parse_mavlink_url(fs.mavlink_url)
    fixed = instance is not None or fs.mavlink_instance != "auto"
    candidates = [instance if instance is not None else fs.mavlink_instance] if fixed else range(MAVLINK_INSTANCES)
    instance, fd = candidates[0], None
    for i in candidates:
        if parsed.port and parsed.port + MAVLINK_PORT_STRIDE * i > 65535:
            raise RuntimeError(f"fsw.mavlink_url: port {parsed.port} + {MAVLINK_PORT_STRIDE} x instance {i} "
                               "exceeds 65535 — choose a lower port or fsw.mavlink_instance")
        fd = instance_lock(i)
        if fd is not None or fixed:   # a pinned instance is used even when another run holds it
            instance = i
            break
    else:
        raise RuntimeError(f"fsw.mavlink_instance: all {MAVLINK_INSTANCES} MAVLink instances are taken by "
                           "other runs — end some, or set fsw.mavlink_instance")
    url = fs.mavlink_url
    if parsed.port:
        url = _with_port(url, parsed.port + MAVLINK_PORT_STRIDE * instance)
    ground = url
    if url.startswith("udp:"):
        url = "udpout:" + url[4:]   # the flight software sends to the ground station's port
    if url.startswith("udpout:"):
        ground = "udpin:" + url[len("udpout:"):]
    system_id = fs.mavlink_system_id if fs.mavlink_system_id is not None else min(1 + instance, 255)
    return MavlinkPlan(url, ground, system_id, fs.mavlink_bind, instance, fd)


def start_fsw(scn: Scenario, opts: RunOptions, tspec: str, out: Path, fsw_every: int,
              summary: dict | None = None, restart: int = 0) -> subprocess.Popen:
    """Start the flight software: the bundled one with this run's MAVLink plan and its
    signing passphrase in a file only this user can read (never on a command line,
    which every user sees in ps), or the scenario's command with the same facts as
    placeholders and environment variables. `restart` > 0: the watchdog's restart
    number (the bundled one resumes from its persisted state, a foreign one is told
    by CUBESAT_BENCH_RESTART); the signing passphrase stays the one the ground has."""
    from protocols.mavlink_link import write_private_file
    # a restarted flight software keeps its instance: the ground station's port and system id
    plan = plan_mavlink(scn, _INSTANCE_OF_RUN.get(str(out)) if restart else None)
    _INSTANCE_OF_RUN[str(out)] = plan.instance
    secret = out / SIGNING_PASSPHRASE_FILE
    if not (restart and secret.exists()):
        with contextlib.suppress(FileNotFoundError):
            secret.unlink()   # created anew, mode 0600 from the first byte
        # one word, so that MAVProxy's "signing key PASSPHRASE" takes it as it is
        write_private_file(secret, secrets.token_urlsafe(32) + "\n")
    env = dict(os.environ, CUBESAT_BENCH_RESTART=str(restart), CUBESAT_BENCH_CONFIG=str(out / "fsw_config.json"),
               CUBESAT_BENCH_CAN=tspec,
               CUBESAT_BENCH_OUT=str(out), CUBESAT_BENCH_DBC=str(DBC_PATH), CUBESAT_BENCH_MAVLINK=plan.url,
               CUBESAT_BENCH_MAVLINK_SYSTEM_ID=str(plan.system_id), CUBESAT_BENCH_SIGNING_PASSPHRASE_FILE=str(secret))
    command = opts.fsw_command or scn.fsw.command
    if command:
        argv = shlex.split(command.format(can=tspec, config=out / "fsw_config.json", out=out, mavlink=plan.url,
                                          system_id=plan.system_id, signing_passphrase_file=secret))
    else:
        argv = [sys.executable, "-m", "firmware_sim", "--can", tspec, "--config", str(out / "fsw_config.json"),
                "--out", str(out), "--log-every", str(fsw_every), "--mavlink", plan.url,
                "--mavlink-bind", plan.bind, "--system-id", str(plan.system_id),
                "--signing-passphrase-file", str(secret)] + (["--restart", str(restart)] if restart else [])
    if summary is not None:   # where a ground station finds this run, in its summary too
        summary["mavlink"] = {"url": plan.url, "ground_url": plan.ground_url, "system_id": plan.system_id,
                              "bind": plan.bind, "instance": plan.instance, "signing_passphrase_file": str(secret)}
    if not opts.quiet:
        print(f"MAVLink: flight software system {plan.system_id} on {plan.url} (bound to {plan.bind}, "
              f"instance {plan.instance}); a ground station opens {plan.ground_url}, signing passphrase in "
              f"{secret}", file=sys.stderr, flush=True)
    try:
        with (out / "fsw_stderr.log").open("a" if restart else "w") as stderr:
            # its own session: a Ctrl-C at the terminal reaches the bench only, which then
            # stops the flight software in order (SIGTERM: it finishes its logs)
            return subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL, stdout=stderr,
                                    stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=die_with_parent,
                                    pass_fds=() if plan.lock_fd is None else (plan.lock_fd,))
    finally:
        if plan.lock_fd is not None:
            os.close(plan.lock_fd)   # the flight software holds the instance from here on

def fsw_thread_of(cfg, codec, tspec: str, runner: FswRunner, stop: threading.Event, failure: list):
    """`inprocess`: the bundled flight software answering the lockstep in a thread;
    returns the thread and its end of the lockstep's counters (for the summary)."""
    fbus = open_bus(tspec)
    client = LockstepClient(FramePipe(fbus, ignore_ids=codec.ids_sent_by("FSW")), codec, runner.on_tick,
                            runner.status, transport_echoes=echoes_own_frames(tspec))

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
    return threading.Thread(target=serve, name="fsw", daemon=True), client.stats


class Watchdog:
    """The flight computer's watchdog, kept by the bench: a flight software that died or
    stopped acknowledging ticks is stopped (SIGKILL after `STOP_GRACE_S`: a hung one
    does not answer SIGTERM) and started again with `start(restart_number)`, which
    resumes from its persisted state; the run goes on where it was (lockstep: the
    plant waits for the flight computer's reboot, as the tick it was on stays
    unacknowledged). `period_s` is the watchdog period in wall time: the longest a
    silent flight software is left before the restart. Each restart is a record
    (`restarts`: sim time, why, wall seconds to the new one's first heartbeat); after
    `max_restarts` the run ends as it would without a watchdog."""

    STOP_GRACE_S = 1.0

    def __init__(self, start, proc: subprocess.Popen, period_s: float, procs: list, out: Path,
                 max_restarts: int = 10):
        self.start, self.proc, self.period_s, self.out = start, proc, float(period_s), Path(out)
        self.procs = procs   # the run's list of processes to stop at its end: the live one in it
        self.max_restarts = max_restarts
        self.restarts: list[dict] = []

    def alive(self) -> bool:
        return self.proc.poll() is None

    def recover(self, link, t_s: float, why: str) -> bool:
        """Restart the flight software (True), or not any more (False: the caller ends the run)."""
        if len(self.restarts) >= self.max_restarts:
            return False
        t0 = time.monotonic()
        stop_process(self.proc, timeout_s=self.STOP_GRACE_S)
        if self.proc in self.procs:
            self.procs.remove(self.proc)
        n = len(self.restarts)
        life = f"fsw.restart-{n}" if n else "fsw"
        # the log of the life that ended (a killed process leaves its stream)
        finish_stream(self.out / f"{life}.arrows", self.out / f"{life}.parquet")
        # the state the new life resumes from, kept as it was read (the new life overwrites it)
        state, resumed_from = self.out / nvm.STATE_FILE, None
        with contextlib.suppress(OSError, ValueError, KeyError):
            text = state.read_text()
            resumed_from = float(json.loads(text)["t_s"])
            (self.out / f"fsw_state.restart-{n + 1}.json").write_text(text)
        self.proc = self.start(n + 1)
        self.procs.append(self.proc)
        link.wait_for_peer(max(self.period_s, 60.0))
        self.restarts.append({"t_s": t_s, "why": why, "resumed_from_t_s": resumed_from,
                              "restart_wall_s": time.monotonic() - t0, "pid": self.proc.pid})
        return True

