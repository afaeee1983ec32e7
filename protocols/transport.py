"""CAN transports: opening a python-can bus from a configuration string, and the frame pipe.

It owns the mapping from a transport spec ("virtual:NAME", "remote:HOST:PORT",
"socketcan:vcan0", "udp_multicast:GROUP", "pcan:PCAN_USBBUS1", or a python-can
config dict) to a ``can.BusABC``, through a table of the project's own back-ends
(``BUS_BACKENDS``: ``remote`` is ``protocols.remote_bus.FastRemoteBus``) and python-can's
own interfaces otherwise; the python-can-remote server lifecycle
(``RemoteServer``, a subprocess on 127.0.0.1 serving a ``virtual`` bus); the
choice of the best transport on this machine; and ``FramePipe``, the one way
the lockstep ends send and receive frames: batched writes and burst reads where
the bus allows it, optional CAN FD packing (always, or answering in the framing
the peer uses), and dropping of the node's own echoed frames.

Measured python-can-remote behaviour (tests/integration/test_bus_remote.py; the
same holds for ``protocols.can_hub``, the faster relay speaking its protocol):
frames arrive in send order and none are lost over loopback; a client does not
receive its own frames (the server gives each client its own ``virtual`` bus
with ``receive_own_messages=False``).  Echo filtering in ``FramePipe`` is kept
for transports that do echo (``udp_multicast``).

Every wait on a relay has a time limit, so that a relay that stops answering (a
stopped or wedged server) fails the bus instead of blocking its clients: opening
(``open_timeout_s``), each write (``send_timeout_s``: a relay that no longer reads
fills the socket buffer) and the closing handshake (``close_timeout_s``;
python-can-remote's own ``RemoteBus.shutdown`` waits for the server's close frame
without end).  ``RemoteServer.problem()`` says when the relay process has exited or
is stopped.
"""
from __future__ import annotations

import collections
import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from typing import Callable, Iterable, Mapping, Sequence

import can

from protocols.can_codec import FD_PACK_ID, fd_pack, fd_unpack
from protocols.remote_bus import FastRemoteBus

DEFAULT_VIRTUAL_CHANNEL = "cubesat"
DEFAULT_REMOTE_HOST = "127.0.0.1"
DEFAULT_REMOTE_PORT = 54701  # python-can-remote's default
# --------------------------------------------------------------- open a bus
def parse_spec(spec: str | Mapping) -> dict:
    """Turn a transport spec into python-can ``Bus`` keyword arguments."""
    if isinstance(spec, Mapping):
        cfg = dict(spec)
        if "spec" in cfg:
            base = parse_spec(cfg.pop("spec"))
            base.update(cfg)
            return base
        if "bustype" in cfg and "interface" not in cfg:
            cfg["interface"] = cfg.pop("bustype")
        if "interface" not in cfg:
            raise ValueError(f"transport config needs an 'interface': {spec!r}")
        return cfg
    text = str(spec).strip()
    iface, _, rest = text.partition(":")
    iface = iface.strip().lower()
    if iface == "virtual":
        return {"interface": "virtual", "channel": rest or DEFAULT_VIRTUAL_CHANNEL}
    if iface == "remote":
        if "://" in rest:
            url = rest
        else:
            host, _, port = rest.rpartition(":")
            if not port.isdigit():  # "remote:HOST" or "remote:"
                host, port = rest, ""
            url = f"ws://{host or DEFAULT_REMOTE_HOST}:{int(port or DEFAULT_REMOTE_PORT)}/"
        return {"interface": "remote", "channel": url}
    if not rest:
        raise ValueError(f"transport spec {spec!r} needs a channel: 'interface:channel'")
    return {"interface": iface, "channel": rest}


# The project's own bus back-ends, by interface name, as python-can keeps its own
# (`can.interfaces.BACKENDS` and the `can.interface` entry points, through which
# python-can-remote registers `remote`): an interface named here opens with its
# class, any other through `can.Bus`. Callers never branch on which they got.
BUS_BACKENDS: dict[str, Callable[..., can.BusABC]] = {}


def register_transport(interface: str, bus_class: Callable[..., can.BusABC]) -> None:
    """Make `interface` open with `bus_class(channel, **config)` (it takes precedence
    over a python-can interface of the same name)."""
    if not interface or interface != interface.strip().lower():
        raise ValueError(f"transport interface {interface!r}: expected a lower-case name such as 'remote'")
    BUS_BACKENDS[interface] = bus_class


register_transport("remote", FastRemoteBus)   # python-can-remote with batched writes and bounded waits


def open_bus(spec: str | Mapping, **kw) -> can.BusABC:
    """Open a python-can bus from configuration only.

    ``kw`` are passed to the python-can interface (e.g. ``fd=True``,
    ``bitrate=1_000_000``, ``receive_own_messages``). The interface is looked up in
    ``BUS_BACKENDS`` first (``remote``: ``FastRemoteBus``), then in python-can's own.
    """
    cfg = parse_spec(spec)
    cfg.update(kw)
    iface = cfg.pop("interface")
    channel = cfg.pop("channel", None)
    backend = BUS_BACKENDS.get(iface)
    if backend is not None:
        return backend(channel, **cfg)
    return can.Bus(interface=iface, channel=channel, **cfg)


def echoes_own_frames(spec: str | Mapping) -> bool:
    """Whether a node on this transport receives its own frames back (python-can's
    udp_multicast does; SocketCAN only with receive_own_messages): there a frame on a
    node's own id cannot be told from its echo, so the lockstep does not count it as a
    contract violation (protocols.lockstep, ``transport_echoes``)."""
    cfg = parse_spec(spec)
    return cfg.get("interface") == "udp_multicast" or bool(cfg.get("receive_own_messages", False))


def vcan_available(name: str = "vcan0") -> bool:
    """True if a SocketCAN interface ``name`` can be opened on this kernel."""
    af_can = getattr(socket, "AF_CAN", None)
    if af_can is None or not sys.platform.startswith("linux"):
        return False
    if not os.path.exists(f"/sys/class/net/{name}"):
        return False
    try:
        s = socket.socket(af_can, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError:
        return False
    try:
        s.bind((name,))
        return True
    except OSError:
        return False
    finally:
        s.close()


def _no_socketcan_reason(vcan: str) -> str:
    af_can = getattr(socket, "AF_CAN", None)
    if af_can is None:
        return "This Python has no socket.AF_CAN (not Linux, or built without SocketCAN)"
    try:
        socket.socket(af_can, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as exc:
        return f"This kernel has no SocketCAN support (opening an AF_CAN socket fails: {exc.strerror})"
    return f"SocketCAN works but {vcan} does not exist (create it with `make vcan`)"


def best_transport(vcan: str = "vcan0") -> tuple[str, str]:
    """(spec, reason): socketcan on ``vcan`` when present, else python-can-remote."""
    if vcan_available(vcan):
        return f"socketcan:{vcan}", f"SocketCAN interface {vcan} is up, so frames go through the kernel CAN stack."
    return (f"remote:{DEFAULT_REMOTE_HOST}:{DEFAULT_REMOTE_PORT}",
            f"{_no_socketcan_reason(vcan)}, so the bench serves a virtual bus to both processes "
            f"with python-can-remote on {DEFAULT_REMOTE_HOST} (loopback TCP, ordered and lossless).")


def die_with_parent() -> None:
    """Child side of Popen (preexec_fn): get SIGTERM when the parent dies, even by
    SIGKILL (Linux prctl PR_SET_PDEATHSIG), so that no server or flight software
    outlives the bench that started it."""
    try:
        import ctypes
        import signal
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def free_tcp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class RemoteServer:
    """python-can-remote server subprocess on 127.0.0.1 serving a virtual bus.

    ``impl="can_remote"`` runs python-can-remote's own server; ``impl="hub"``
    runs ``protocols.can_hub`` (same protocol and clients, single-threaded
    relay, several times less CPU per frame).  Use as a context manager;
    ``spec`` is the transport spec clients open.
    Start waits until the port accepts connections; exit always stops the
    process (terminate, then kill after ``stop_timeout_s``).
    """

    def __init__(self, port: int | None = None, channel: str = DEFAULT_VIRTUAL_CHANNEL,
                 start_timeout_s: float = 10.0, stop_timeout_s: float = 3.0,
                 fd: bool = False, impl: str = "can_remote"):
        self.host = "127.0.0.1"
        self.port = port
        self.channel = channel
        self.start_timeout_s = start_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self.fd = fd
        if impl not in ("can_remote", "hub"):
            raise ValueError("impl is 'can_remote' (python -m can_remote) or 'hub' (protocols.can_hub)")
        self.impl = impl
        self.proc: subprocess.Popen | None = None

    @property
    def spec(self) -> str:
        return f"remote:{self.host}:{self.port}"

    def start(self) -> "RemoteServer":
        if self.port is None:
            self.port = free_tcp_port(self.host)
        if self.impl == "hub":
            cmd = [sys.executable, "-m", "protocols.can_hub", "--host", self.host, "--port", str(self.port)]
        else:
            cmd = [sys.executable, "-m", "can_remote", "-i", "virtual", "-c", self.channel,
                   "-H", self.host, "-p", str(self.port)]
            if self.fd:
                cmd.append("--fd")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=die_with_parent)
        deadline = time.monotonic() + self.start_timeout_s
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"python-can-remote server exited with {self.proc.returncode}")
            try:
                with socket.create_connection((self.host, self.port), timeout=0.2):
                    return self
            except OSError:
                if time.monotonic() > deadline:
                    self.stop()
                    raise TimeoutError(f"python-can-remote server not listening on {self.port}")
                time.sleep(0.05)

    def problem(self) -> str | None:
        """Why the relay cannot be relaying (exited, or stopped by a signal), or None."""
        proc = self.proc
        if proc is None:
            return None
        if proc.poll() is not None:
            return f"the bus relay (pid {proc.pid}) exited with code {proc.returncode}"
        try:
            state = open(f"/proc/{proc.pid}/stat").read().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            return None
        if state in ("T", "t"):
            return f"the bus relay (pid {proc.pid}) is stopped (SIGSTOP or a debugger)"
        return None

    def stop(self) -> None:
        proc, self.proc = self.proc, None
        if proc is None or proc.poll() is not None:
            return
        proc.terminate()
        with contextlib.suppress(OSError):
            proc.send_signal(signal.SIGCONT)  # a stopped relay acts on SIGTERM only once resumed
        try:
            proc.wait(self.stop_timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(self.stop_timeout_s)

    def __enter__(self) -> "RemoteServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def open_pipe(spec: str | Mapping, ignore_ids: Iterable[int] = (), **kw) -> "FramePipe":
    """Open a bus by configuration and wrap it in a ``FramePipe``.

    A dict spec may carry ``"fd_pack": true`` to select the CAN FD packing
    mode (SocketCAN buses are then opened with ``fd=True``); everything else
    goes to ``open_bus``.
    """
    cfg = dict(spec) if isinstance(spec, Mapping) else {"spec": spec}
    fd = bool(cfg.pop("fd_pack", False))
    if fd and parse_spec(cfg).get("interface") == "socketcan":
        cfg.setdefault("fd", True)
    return FramePipe(open_bus(cfg, **kw), ignore_ids, fd_pack=fd)


# --------------------------------------------------------------- frame pipe
class FramePipe:
    """Send and receive frames on a bus: batching, FD packing, own-echo filter.

    ``ignore_ids`` are arbitration ids this node transmits (for example
    ``codec.ids_sent_by("PLANT")``); received frames with those ids are the
    node's own echo on transports that reflect it and are dropped (counted in
    ``stats['own_echo']``).  With ``fd_pack=True`` a batch goes out as CAN FD
    frames packing up to six classic frames each; packed frames are unpacked on
    receive whatever the local setting, so the two ends may differ.  With
    ``fd_pack_like_peer=True`` a batch of several frames goes out packed once the
    peer has been seen sending packed frames (``peer_packs``): an answer takes the
    framing its question came in, so a peer that never packs never gets a packed
    frame.  Buses with ``send_batch`` / ``recv_batch`` (``FastRemoteBus``) are
    written and read a burst at a time.
    """

    def __init__(self, bus: can.BusABC, ignore_ids: Iterable[int] = (), fd_pack: bool = False,
                 fd_pack_like_peer: bool = False):
        self.bus = bus
        self.ignore_ids = frozenset(ignore_ids)
        self.fd_pack = fd_pack
        self.fd_pack_like_peer = fd_pack_like_peer
        self.peer_packs = False
        self._pending: collections.deque[can.Message] = collections.deque()
        self._batch = getattr(bus, "send_batch", None)
        self._recv_batch = getattr(bus, "recv_batch", None)
        self.stats = collections.Counter()

    def send(self, frames: Sequence[can.Message]) -> None:
        if not frames:
            return
        pack = self.fd_pack or (self.fd_pack_like_peer and self.peer_packs and len(frames) > 1)
        out = fd_pack(frames) if pack else frames
        if self._batch is not None:
            self._batch(out)
        else:
            for f in out:
                self.bus.send(f)
        st = self.stats
        st["sent"] += len(frames)
        st["bus_writes"] += len(out)

    def recv(self, timeout: float | None = 0.0) -> can.Message | None:
        """Next received frame, or None when none arrives within ``timeout`` s."""
        pending = self._pending
        if not pending:
            self._fill(timeout)
            if not pending:
                return None
        self.stats["received"] += 1
        return pending.popleft()

    def _fill(self, timeout: float | None) -> None:
        """Read from the bus until a frame for this node is pending or ``timeout`` ends."""
        pending, ignore = self._pending, self.ignore_ids
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            if self._recv_batch is not None:
                msgs = self._recv_batch(remaining)
            else:
                msg = self.bus.recv(remaining)
                msgs = () if msg is None else (msg,)
            if not msgs:
                return
            for msg in msgs:
                if msg.arbitration_id == FD_PACK_ID:
                    frames = fd_unpack(msg)
                    self.peer_packs = self.peer_packs or (msg.is_fd and not msg.is_extended_id)
                else:
                    frames = (msg,)
                for f in frames:
                    if f.arbitration_id in ignore:
                        self.stats["own_echo"] += 1
                        continue
                    pending.append(f)
            if pending or (deadline is not None and time.monotonic() >= deadline):
                return
