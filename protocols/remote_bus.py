"""The python-can-remote client the bench uses: batched writes, buffered reads, bounded waits.

Owns `FastRemoteBus`, registered in `protocols.transport` as the back-end of the
"remote" transport: the same server and wire protocol as python-can-remote's own
`can_remote.RemoteBus` (RFC 6455 frames of its binary encoding), with one `sendall`
per batch of frames, one `recv` per burst, and a time limit on opening, on each write
and on the closing handshake, so that a relay that stops answering fails the bus
instead of blocking its clients (see `protocols.transport`'s opening paragraph).
Kept apart from the transport table and the frame pipe: it is one back-end among the
table's, like python-can's own interface modules.
"""
from __future__ import annotations

import collections
import contextlib
import os
import select
import socket
import threading
import time
from typing import Sequence

import can

_DEFAULT_TIMEOUT_LOCK = threading.Lock()


@contextlib.contextmanager
def _socket_default_timeout(timeout_s: float):
    """python-can-remote's client connects through http.client without a timeout: the
    process-wide default is the only way to give its handshake one."""
    with _DEFAULT_TIMEOUT_LOCK:
        old = socket.getdefaulttimeout()
        socket.setdefaulttimeout(timeout_s)
        try:
            yield
        finally:
            socket.setdefaulttimeout(old)


# --------------------------------------------------------------- remote bus
def _ws_frame(payload: bytes, mask: bool = True, opcode: int = 0x2, key: bytes | None = None) -> bytes:
    # RFC 6455 section 5.2 frame with FIN set (0x2 binary, 0xA pong); payloads
    # here are < 126 bytes (one CAN or CAN FD frame in python-can-remote's
    # binary encoding: type byte, >dIBB header, data).  A client masks (section
    # 5.3) with ``key`` (4 bytes; fresh random ones when not given); the XOR runs
    # on the payload as one integer, not byte by byte.
    n = len(payload)
    if n > 125:
        raise ValueError("websocket payload too long for a one-byte length")
    if not mask:
        return bytes((0x80 | opcode, n)) + payload
    if key is None:
        key = os.urandom(4)
    stream = int.from_bytes((key * ((n + 3) // 4))[:n], "big")
    return bytes((0x80 | opcode, 0x80 | n)) + key + (int.from_bytes(payload, "big") ^ stream).to_bytes(n, "big")


class FastRemoteBus(can.BusABC):
    """python-can-remote client with batched writes and buffered reads.

    Same server and wire protocol as ``can_remote.RemoteBus`` (which opens the
    connection and does the bus request), but: ``send_batch`` writes a whole
    tick's frames with one ``sendall`` instead of one per frame (the masking
    keys of the batch drawn with one ``os.urandom``); ``recv_batch`` takes
    everything the socket holds with one ``recv`` and returns every frame
    complete in it (one syscall per burst instead of three per frame, parsed
    from a buffer in one pass); Nagle's algorithm is off so a short batch is
    never held back.  Opening, each write and the close are bounded in time
    (module docstring): a relay that stops answering raises
    ``can.CanOperationError`` instead of blocking.
    """

    def __init__(self, channel: str, open_timeout_s: float = 10.0, send_timeout_s: float = 5.0,
                 close_timeout_s: float = 1.0, **config):
        from can_remote import protocol as P
        from can_remote.client import RemoteBus

        self.send_timeout_s, self.close_timeout_s = float(send_timeout_s), float(close_timeout_s)
        try:
            with _socket_default_timeout(open_timeout_s):
                self._inner = RemoteBus(channel, **config)
        except (socket.timeout, TimeoutError) as err:
            raise can.CanOperationError(f"python-can-remote server at {channel} did not answer within "
                                        f"{open_timeout_s:g} s") from err
        self._sock = self._inner.socket
        self._sock.settimeout(None)   # reads wait in select; writes go through _send_all
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._ws = self._inner.remote_protocol._ws
        self._head = P.BINARY_MSG_STRUCT           # >dIBB: timestamp, id, dlc, flags
        self._type = P.BINARY_MESSAGE_TYPE
        self._flag = (P.IS_EXTENDED_ID, P.IS_REMOTE_FRAME, P.IS_ERROR_FRAME, P.IS_FD, P.IS_BRS, P.IS_ESI)
        self._remote_error = P.RemoteError
        self._buf = bytearray()
        self._rx: collections.deque[can.Message] = collections.deque()
        self.channel_info = self._inner.channel_info
        super().__init__(channel)

    def fileno(self):
        return self._sock.fileno()

    def _encode(self, msg: can.Message, key: bytes) -> bytes:
        ext, rtr, err, fd, brs, esi = self._flag
        flags = ((ext if msg.is_extended_id else 0) | (rtr if msg.is_remote_frame else 0)
                 | (err if msg.is_error_frame else 0) | (fd if msg.is_fd else 0)
                 | (brs if msg.bitrate_switch else 0) | (esi if msg.error_state_indicator else 0))
        data = bytes(msg.data)
        head = self._head.pack(msg.timestamp or 0.0, msg.arbitration_id, len(data), flags)
        return _ws_frame(bytes((self._type,)) + head + data, mask=True, key=key)

    def send(self, msg: can.Message, timeout=None) -> None:
        self.send_batch((msg,))

    def send_batch(self, msgs: Sequence[can.Message]) -> None:
        keys = os.urandom(4 * len(msgs))
        blob = b"".join([self._encode(m, keys[4 * i:4 * i + 4]) for i, m in enumerate(msgs)])
        ws = self._ws
        with ws._send_lock:
            if ws.closed:
                raise can.CanOperationError("python-can-remote connection is closed")
            self._send_all(blob, self.send_timeout_s)

    def _send_all(self, blob: bytes, timeout_s: float) -> None:
        """sendall with a deadline: one non-blocking send when the socket takes it all
        (every burst on a live relay), else wait for room until ``timeout_s``."""
        sock = self._sock
        view = memoryview(blob)
        deadline = None
        while view:
            try:
                n = sock.send(view, socket.MSG_DONTWAIT)
            except BlockingIOError:
                n = 0
            except InterruptedError:
                continue
            view = view[n:]
            if not view:
                return
            if deadline is None:
                deadline = time.monotonic() + timeout_s
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([], [sock], [], remaining)[1]:
                raise can.CanOperationError(f"python-can-remote relay took no data for {timeout_s:g} s "
                                            "(stopped or not reading)")

    def _parse(self) -> None:
        """Move every complete websocket frame of the buffer into ``_rx`` (CAN frames)
        or act on it (error event, ping, close)."""
        buf, rx = self._buf, self._rx
        ext, rtr, err, fd, brs, esi = self._flag
        unpack_head, binary = self._head.unpack_from, self._type
        at, end = 0, len(buf)
        while end - at >= 2:
            b0, b1 = buf[at], buf[at + 1]
            opcode, n, hdr = b0 & 0x0F, b1 & 0x7F, 2
            if n == 126:
                if end - at < 4:
                    break
                n, hdr = int.from_bytes(buf[at + 2:at + 4], "big"), 4
            elif n == 127:
                if end - at < 10:
                    break
                n, hdr = int.from_bytes(buf[at + 2:at + 10], "big"), 10
            if b1 & 0x80:
                hdr += 4  # the server does not mask; tolerate it anyway below
            if end - at < hdr + n:
                break
            payload = bytes(buf[at + hdr:at + hdr + n])
            if b1 & 0x80:
                key = buf[at + hdr - 4:at + hdr]
                payload = bytes(b ^ key[i % 4] for i, b in enumerate(payload))
            at += hdr + n
            if opcode == 0x2 and payload and payload[0] == binary:
                ts, arb, dlc, flags = unpack_head(payload, 1)
                rx.append(can.Message(timestamp=ts, arbitration_id=arb, dlc=dlc,
                                      is_extended_id=bool(flags & ext), is_remote_frame=bool(flags & rtr),
                                      is_error_frame=bool(flags & err), is_fd=bool(flags & fd),
                                      bitrate_switch=bool(flags & brs), error_state_indicator=bool(flags & esi),
                                      data=payload[15:], is_rx=True))
            elif opcode == 0x1:
                import json
                event = json.loads(payload.decode("utf-8"))
                if isinstance(event, dict) and event.get("type") == "error":
                    del buf[:at]
                    raise self._remote_error(event.get("payload"))
            elif opcode == 0x9:  # ping
                with self._ws._send_lock:
                    self._send_all(_ws_frame(payload, True, opcode=0xA), self.send_timeout_s)
            elif opcode == 0x8:
                del buf[:at]
                raise can.CanOperationError("python-can-remote server closed the connection")
        del buf[:at]

    def recv_batch(self, timeout: float | None) -> list[can.Message]:
        """Every frame already received, or, if there is none, those of the first burst
        that arrives within ``timeout`` s (None: wait for one); [] on timeout."""
        if not self._rx:
            sock = self._sock
            try:   # bytes already there (the answer came while we were busy): no select
                chunk = sock.recv(65536, socket.MSG_DONTWAIT)
            except BlockingIOError:
                chunk = None
            if chunk is not None:
                if not chunk:
                    raise can.CanOperationError("python-can-remote connection lost")
                self._buf += chunk
                self._parse()
            deadline = None if timeout is None else time.monotonic() + timeout
            while not self._rx:
                remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
                ready, _, _ = select.select([sock], [], [], remaining)
                if not ready:
                    return []
                chunk = sock.recv(65536)
                if not chunk:
                    raise can.CanOperationError("python-can-remote connection lost")
                self._buf += chunk
                self._parse()
                if deadline is not None and time.monotonic() >= deadline:
                    break
        out = list(self._rx)
        self._rx.clear()
        if self._filters is not None:
            out = [m for m in out if self._matches_filters(m)]
        return out

    def _recv_internal(self, timeout):
        if not self._rx:
            got = self.recv_batch(timeout)
            if not got:
                return None, False
            self._rx.extend(got)
        return self._rx.popleft(), True   # filtered in recv_batch already

    def shutdown(self) -> None:
        """The websocket closing handshake, bounded by ``close_timeout_s`` (a stopped
        relay never answers it), then the socket is closed whatever the relay did."""
        if self._is_shutdown:
            return
        sock, ws = self._sock, self._ws
        try:
            with ws._send_lock:
                if not ws.closed:
                    ws.closed = True
                    self._send_all(_ws_frame(b"", True, opcode=0x8), self.close_timeout_s)
                    sock.shutdown(socket.SHUT_WR)
            deadline = time.monotonic() + self.close_timeout_s
            while True:   # until the relay closes its side (its close frame, then EOF)
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not select.select([sock], [], [], remaining)[0]:
                    break
                if not sock.recv(65536):
                    break
        except (OSError, can.CanError):
            pass
        finally:
            with contextlib.suppress(OSError):
                sock.close()
            can.BusABC.shutdown(self._inner)   # its own shutdown would wait for the relay again
            super().shutdown()
