"""A single-threaded relay speaking python-can-remote's protocol: the fast loopback bus.

It owns ``CanHub``, a drop-in replacement for ``python -m can_remote`` serving
one shared bus to several clients over loopback: the same websocket handshake,
the same ``bus_request`` / ``bus_response`` exchange and the same binary frame
encoding (``can.binary+json.v1``), so unmodified ``can_remote.RemoteBus``
clients (``interface='remote'``) and ``FastRemoteBus`` both work.  Where
python-can-remote's server hands every frame through a per-client ``virtual``
bus, a queue and two threads, the hub relays each received frame to every
other client from one ``selectors`` loop and writes each client's pending
frames with one ``send`` per loop turn.  Semantics are those measured on
python-can-remote: order preserved, no loss, no echo to the sender, receive
timestamps set by the hub's wall clock.  Periodic-send requests are refused
with an error event.  The hub never waits on a client: a client that stops
reading (a stopped process) has its frames queued up to ``MAX_BACKLOG_BYTES``
and is then disconnected, so that it can neither block the others nor grow the
hub's memory without bound.

    python -m protocols.can_hub --port 54701       (listens on 127.0.0.1 only)
"""
from __future__ import annotations

import argparse
import base64
import hashlib
import json
import selectors
import socket
import struct
import time

_WS_GUID = b"258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
_BINARY_PROTOCOL = "can.binary+json.v1"
_TS = struct.Struct(">d")
MAX_BACKLOG_BYTES = 64 << 20   # ~2 million frames: minutes of a lockstep run's traffic


def _frame_header(opcode: int, n: int) -> bytes:
    # Server-to-client frames are not masked (RFC 6455 section 5.1).
    if n < 126:
        return bytes((0x80 | opcode, n))
    if n < 65536:
        return bytes((0x80 | opcode, 126)) + n.to_bytes(2, "big")
    return bytes((0x80 | opcode, 127)) + n.to_bytes(8, "big")


class _Client:
    __slots__ = ("sock", "inbuf", "outbuf", "upgraded", "ready", "closing", "writing")

    def __init__(self, sock):
        self.sock = sock
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.upgraded = False
        self.ready = False
        self.closing = False
        self.writing = False   # registered for EVENT_WRITE (the kernel buffer was full)


class CanHub:
    """Relay on ``host:port`` (loopback by default); ``serve_forever()`` runs it."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, channel_info: str = "CubeSat Bench hub"):
        self.listener = socket.create_server((host, port))
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.channel_info = channel_info
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.listener, selectors.EVENT_READ, None)
        self.clients: dict[socket.socket, _Client] = {}
        self._dirty: dict[_Client, None] = {}   # clients with output or closing, in order
        self.frames_relayed = 0

    # ------------------------------------------------------------ loop
    def serve_forever(self, stop=lambda: False) -> None:
        # One loop turn per burst: read every ready client (relaying appends to the
        # others' output), then one send per client that got something.  Only the
        # clients written to are visited, and the selector is touched only when a
        # client's write interest changes: the relay sits between the two lockstep
        # ends twice per tick, so its turn is the latency it adds.
        select, read_event, write_event = self.sel.select, selectors.EVENT_READ, selectors.EVENT_WRITE
        while not stop():
            for key, mask in select(0.5):
                c = key.data
                if c is None:
                    self._accept()
                    continue
                if mask & read_event:
                    self._read(c)
                if mask & write_event:
                    self._dirty[c] = None
            dirty, self._dirty = self._dirty, {}
            for c in dirty:
                if c.sock not in self.clients:   # dropped meanwhile
                    continue
                if c.outbuf:
                    self._flush(c)
                if c.closing and not c.outbuf:
                    self._drop(c)

    def close(self) -> None:
        for c in list(self.clients.values()):
            self._drop(c)
        self.sel.unregister(self.listener)
        self.listener.close()

    def _accept(self) -> None:
        try:
            sock, _ = self.listener.accept()
        except BlockingIOError:
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        c = _Client(sock)
        self.clients[sock] = c
        self.sel.register(sock, selectors.EVENT_READ, c)

    def _drop(self, c: _Client) -> None:
        if self.clients.pop(c.sock, None) is None:
            return
        try:
            self.sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()

    def _flush(self, c: _Client) -> None:
        try:
            n = c.sock.send(c.outbuf)
        except BlockingIOError:
            n = 0
        except OSError:
            self._drop(c)
            return
        del c.outbuf[:n]
        writing = bool(c.outbuf)
        if writing != c.writing and c.sock in self.clients:
            c.writing = writing
            self.sel.modify(c.sock, selectors.EVENT_READ | (selectors.EVENT_WRITE if writing else 0), c)

    # ------------------------------------------------------------ input
    def _read(self, c: _Client) -> None:
        try:
            chunk = c.sock.recv(65536)
        except BlockingIOError:
            return
        except OSError:
            chunk = b""
        if not chunk:
            if c.outbuf:
                self._flush(c)
            self._drop(c)
            return
        c.inbuf += chunk
        if not c.upgraded and not self._handshake(c):
            return
        self._parse(c)

    def _handshake(self, c: _Client) -> bool:
        end = c.inbuf.find(b"\r\n\r\n")
        if end < 0:
            return False
        head = bytes(c.inbuf[:end]).decode("latin-1").split("\r\n")
        del c.inbuf[:end + 4]
        headers = {}
        for line in head[1:]:
            k, _, v = line.partition(":")
            headers[k.strip().lower()] = v.strip()
        if headers.get("upgrade", "").lower() != "websocket" or "sec-websocket-key" not in headers:
            c.outbuf += b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n"
            c.closing = True
            self._dirty[c] = None
            return False
        accept = base64.b64encode(hashlib.sha1(headers["sec-websocket-key"].encode() + _WS_GUID).digest())
        offered = [p.strip() for p in headers.get("sec-websocket-protocol", "").split(",")]
        proto = _BINARY_PROTOCOL if _BINARY_PROTOCOL in offered else "can.json.v1"
        c.outbuf += (b"HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                     b"Sec-WebSocket-Accept: " + accept + b"\r\nSec-WebSocket-Protocol: "
                     + proto.encode() + b"\r\n\r\n")
        self._dirty[c] = None
        c.upgraded = True
        return True

    def _parse(self, c: _Client) -> None:
        buf = c.inbuf
        while len(buf) >= 2:
            opcode, masked, n = buf[0] & 0x0F, buf[1] & 0x80, buf[1] & 0x7F
            hdr = 2
            if n == 126:
                if len(buf) < 4:
                    return
                n, hdr = int.from_bytes(buf[2:4], "big"), 4
            elif n == 127:
                if len(buf) < 10:
                    return
                n, hdr = int.from_bytes(buf[2:10], "big"), 10
            key_at = hdr
            if masked:
                hdr += 4
            if len(buf) < hdr + n:
                return
            payload = bytes(buf[hdr:hdr + n])
            if masked and n:
                key = bytes(buf[key_at:key_at + 4])
                stream = int.from_bytes((key * ((n + 3) // 4))[:n], "big")
                payload = (int.from_bytes(payload, "big") ^ stream).to_bytes(n, "big")
            del buf[:hdr + n]
            self._message(c, opcode, payload)
            if c.sock not in self.clients:
                return

    def _message(self, c: _Client, opcode: int, payload: bytes) -> None:
        if opcode == 0x2:                       # binary CAN frame: relay
            if payload[:1] == b"\x01" and len(payload) >= 15:
                payload = payload[:1] + _TS.pack(time.time()) + payload[9:]
            self._relay(c, 0x2, payload)
        elif opcode == 0x1:
            try:
                event = json.loads(payload.decode("utf-8"))
            except ValueError:
                return
            kind = event.get("type") if isinstance(event, dict) else None
            if kind == "bus_request":
                self._send(c, 0x1, json.dumps({"type": "bus_response",
                                               "payload": {"channel_info": self.channel_info}}).encode())
                c.ready = True
            elif kind == "message":
                event["payload"]["timestamp"] = time.time()
                self._relay(c, 0x1, json.dumps(event).encode())
            elif kind in ("periodic_start", "periodic_stop"):
                self._send(c, 0x1, json.dumps({"type": "error",
                                               "payload": "periodic sending is not supported by the hub"}).encode())
        elif opcode == 0x9:                     # ping
            self._send(c, 0xA, payload)
        elif opcode == 0x8:                     # close: answer and drop after flushing
            self._send(c, 0x8, payload[:2])
            c.closing = True

    def _send(self, c: _Client, opcode: int, payload: bytes) -> None:
        c.outbuf += _frame_header(opcode, len(payload)) + payload
        self._dirty[c] = None

    def _relay(self, sender: _Client, opcode: int, payload: bytes) -> None:
        framed = _frame_header(opcode, len(payload)) + payload
        dirty = self._dirty
        for c in self.clients.values():
            if c is not sender and c.ready and not c.closing:
                c.outbuf += framed
                dirty[c] = None
                if len(c.outbuf) > MAX_BACKLOG_BYTES:   # not reading: let it go
                    c.outbuf.clear()
                    c.closing = True
        self.frames_relayed += 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m protocols.can_hub")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=54701)
    a = ap.parse_args(argv)
    hub = CanHub(a.host, a.port)
    try:
        hub.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        hub.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
