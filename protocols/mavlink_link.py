"""MAVLink link of the flight software: the endpoint it polls once per cycle.

It owns ``MavlinkEndpoint``: its construction (the connection, the signing key,
the parameter table, the tlog, the modes and the messages a ground station may
request), the receiving path and the refusals.  Every message addressed to this
system that is not a read-only request (``READ_ONLY_MESSAGES``) writes, and is
acted on only when MAVLink 2 signed with the run's key; every refusal is answered
as its protocol allows (PARAM_ERROR and the unchanged value, a COMMAND_ACK for
SET_MODE, MISSION_ACK, PARAM_EXT_ACK) and counted in ``MavlinkEndpoint.stats`` by
reason.  UDP datagrams are message-aligned, so each is parsed on its own: garbage
is counted and dropped with its datagram and never delays the next one.

The endpoint is composed of the modules beside this one, whose names all stay
importable from here: ``protocols.mavlink_connection`` (URLs, the project
dialect, the local bind address), ``protocols.mavlink_signing`` (the key on disk,
the signature check and why it is not pymavlink's), ``protocols.mavlink_tlog``
(the tlog writer), ``protocols.mavlink_telemetry`` (HEARTBEAT, SYS_STATUS,
attitude, GPS, STATUSTEXT and the modes by name: ``TelemetrySender``),
``protocols.mavlink_params`` (``ParamTable`` and the PARAM_* protocol:
``ParamService``) and ``protocols.mavlink_commands`` (COMMAND_LONG, COMMAND_INT,
SET_MODE and MAV_CMD_REQUEST_MESSAGE with one truthful COMMAND_ACK:
``CommandService``).
"""
from __future__ import annotations

import socket
import time
from collections import Counter
from typing import Callable

from pymavlink import mavutil

from protocols.mavlink import cubesat as mavlink
from protocols.mavlink_commands import CommandArgs, CommandHandler, CommandService, ServedCommand
from protocols.mavlink_connection import DEFAULT_BIND, DEFAULT_URL, MavlinkUrl, open_mavlink, parse_mavlink_url
from protocols.mavlink_params import Param, ParamService, ParamTable, as_real32, param_id_bytes, range_refusal
from protocols.mavlink_signing import (NEW_STREAM_WINDOW, SIGNATURE_TEXT, SIGNING_EPOCH_UNIX_S, SigningKeyError,
                                       key_from_passphrase, load_signing_key, signature_verdict, signing_timestamp,
                                       write_private_file)
from protocols.mavlink_telemetry import (CUSTOM_MODE_MAP_FILE, MODE_PREFIX, ModeInfo, TelemetrySender,
                                         custom_mode_map, custom_mode_map_text, euler_of_quaternion,
                                         geodetic_of_ecef, mode_names, ned_of_ecef)
from protocols.mavlink_tlog import MAX_HELD_TLOG_MESSAGES, TlogWriter

__all__ = [
    "MAX_DATAGRAM_BYTES", "MAX_MESSAGES_PER_DATAGRAM", "MISSION_WRITES", "READ_ONLY_MESSAGES", "MavlinkEndpoint",
    "mavlink",
    # from the modules beside this one, importable from here as they always were
    "CommandArgs", "CommandHandler", "DEFAULT_BIND", "DEFAULT_URL", "MavlinkUrl", "open_mavlink",
    "parse_mavlink_url", "Param", "ParamTable", "as_real32", "range_refusal", "NEW_STREAM_WINDOW",
    "SIGNING_EPOCH_UNIX_S", "SigningKeyError", "key_from_passphrase", "load_signing_key", "signing_timestamp",
    "write_private_file", "CUSTOM_MODE_MAP_FILE", "MODE_PREFIX", "ModeInfo", "custom_mode_map",
    "custom_mode_map_text", "euler_of_quaternion", "geodetic_of_ecef", "mode_names", "ned_of_ecef",
    "MAX_HELD_TLOG_MESSAGES", "TlogWriter",
]

MAX_MESSAGES_PER_DATAGRAM = 64           # packets handled from one datagram (senders put one)
MAX_DATAGRAM_BYTES = MAX_MESSAGES_PER_DATAGRAM * 280   # 280: the longest signed MAVLink 2 packet

# Addressed messages that only read (or acknowledge a read): accepted unsigned.  Any
# other message carrying a target_system aimed at this system writes.
READ_ONLY_MESSAGES = frozenset({
    "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_EXT_REQUEST_LIST", "PARAM_EXT_REQUEST_READ",
    "MISSION_REQUEST_LIST", "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_REQUEST_PARTIAL_LIST",
    "MISSION_ACK", "LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "PING", "REQUEST_DATA_STREAM",
    "COMMAND_ACK", "PARAM_ERROR", "LOGGING_ACK",
})
MISSION_WRITES = frozenset({"MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_CLEAR_ALL",
                            "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST"})


class MavlinkEndpoint(TelemetrySender, ParamService, CommandService):
    """The flight software's MAVLink endpoint; call ``poll()`` once per cycle.

    ``secret_key`` (32 bytes) is the run's signing key; without one every message
    that writes is refused.  ``bind_address`` is the local address of an outgoing
    UDP socket (127.0.0.1 unless a scenario asks otherwise); on ``udpout`` only
    datagrams from the ground station's address are read (others: ``foreign_source``).

    ``stats`` counts messages and datagrams in and out, and every refusal three
    ways: ``refused`` (all), ``refused_<reason>`` and ``<kind>_<reason>`` with kind
    ``cmd`` (COMMAND_LONG/INT), ``param_set``, ``set_mode``, ``mission``,
    ``param_ext_set`` or the message name in lower case, and reason ``unsigned``,
    ``bad_signature``, ``replay``, ``range`` (a value out of its range), ``unknown``
    (no such parameter), ``invalid``, ``state`` or ``failed`` (a command handler's
    DENIED, TEMPORARILY_REJECTED or FAILED), ``unsupported``.  Accepted:
    ``cmd_accepted``, ``param_set``.  Input dropped: ``bad_data`` (garbage, the rest
    of its datagram dropped with it), ``truncated`` (a datagram ending inside a
    packet), ``excess_messages`` (more than 64 packets in a datagram), ``not_for_us`` (another target system), ``handler_error`` (an exception
    caught: a bug, never a crash).
    """

    def __init__(self, url: str = DEFAULT_URL, *, system_id: int = 1, component_id: int = 1,
                 secret_key: bytes | None = None, params: ParamTable | None = None,
                 tlog: TlogWriter | None = None, heartbeat_period_s: float = 1.0,
                 sign_outgoing: bool = False, clock: Callable[[], float] = time.monotonic, link_id: int = 0,
                 params_per_poll: int = 10, bind_address: str | None = DEFAULT_BIND):
        if not (isinstance(system_id, int) and 1 <= system_id <= 255):
            raise ValueError(f"MAVLink system id {system_id!r}: expected an integer in 1..255")
        if secret_key is not None and len(secret_key) != 32:
            raise ValueError("MAVLink 2 signing keys are 32 bytes")
        self.url = parse_mavlink_url(url)
        self.conn = open_mavlink(url, system_id=system_id, component_id=component_id, bind_address=bind_address)
        self.mav = self.conn.mav
        self.system_id, self.component_id = system_id, component_id
        self.secret_key = secret_key
        if secret_key is not None:
            # pymavlink signs outgoing packets with this; incoming checks are ours
            # (received messages go through a parser of their own without the key)
            self.mav.signing.secret_key = secret_key
            self.mav.signing.sign_outgoing = sign_outgoing
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = signing_timestamp()
        # udp is message-aligned: a fresh parser per datagram; a stream keeps one
        self._datagrams = isinstance(self.conn, mavutil.mavudp)
        self._stream_parser = None if self._datagrams else self._parser()
        self._peer = None
        if self.url.scheme == "udpout":
            self._peer = (socket.gethostbyname(self.url.host), self.url.port)
        self.params = params if params is not None else ParamTable()
        self.tlog = tlog
        self.heartbeat_period_s = heartbeat_period_s
        self._clock = clock
        self._t_boot = clock()
        self._next_heartbeat = self._t_boot
        self._commands: dict[int, ServedCommand] = {}
        self._streams: dict[tuple[int, int, int], int] = {}
        self._param_queue: list[str] = []
        self._statustext_id = 0
        self.params_per_poll = params_per_poll
        self.custom_mode = 0
        self.system_status = mavlink.MAV_STATE_ACTIVE
        self.stats = Counter()
        # the standard modes protocol: every mode of the dialect, by name
        self.available_modes = [ModeInfo(k, name) for k, name in sorted(mode_names().items())]
        # messages a ground station may ask for once (MAV_CMD_REQUEST_MESSAGE): id ->
        # (param2 -> the messages, or None for a param2 that names none)
        self.message_providers: dict[int, Callable[[float], list | None]] = {
            mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES: self._available_modes,
            mavlink.MAVLINK_MSG_ID_CURRENT_MODE: lambda p2: [self._current_mode()],
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: lambda p2: [self._heartbeat()],
        }
        self._after_ack: list = []   # replies that follow a command's ACK
        self.register_command(mavlink.MAV_CMD_REQUEST_MESSAGE, self._request_message, changes_spacecraft=False)

    def local_address(self) -> tuple[str, int] | None:
        """(address, port) the socket is bound to, for the start-up line and tests."""
        sock = getattr(self.conn, "port", None)
        try:
            return sock.getsockname()[:2] if isinstance(sock, socket.socket) else None
        except OSError:
            return None

    def describe(self) -> str:
        """One line for a start-up log: where telemetry goes, from which address, which system."""
        local = self.local_address()
        frm = f" from {local[0]}:{local[1]}" if local else ""
        signing = "signed writes only" if self.secret_key is not None else "no signing key: every write refused"
        return (f"MAVLink {self.url.scheme} {self.url.host}:{self.url.port}{frm}, system {self.system_id} "
                f"component {self.component_id}, {signing}")

    # ------------------------------------------------------------ sending
    def send(self, msg) -> None:
        """Send any message object of the dialect (e.g. ``mav.cubesat_wheels_encode(...)``)."""
        self.mav.send(msg)
        self.stats["sent"] += 1
        if self.tlog is not None:
            self.tlog.write(msg)

    # ------------------------------------------------------------ receiving
    def poll(self, max_messages: int = 50) -> int:
        """Non-blocking: handle at most ``max_messages`` received datagrams (or stream
        reads), stream up to ``params_per_poll`` queued PARAM_VALUEs, send HEARTBEAT
        when due.  Returns the number of messages handled."""
        now = self._clock()
        if self.heartbeat_period_s and now >= self._next_heartbeat:
            self.send_heartbeat()
            # Absolute schedule so the rate does not drift with poll jitter.
            self._next_heartbeat += self.heartbeat_period_s
            if self._next_heartbeat < now:
                self._next_heartbeat = now + self.heartbeat_period_s
        n = 0
        for _ in range(max_messages):
            data = self._read()
            if data is None:
                break
            if data:
                n += self.handle_datagram(data)
        for _ in range(min(self.params_per_poll, len(self._param_queue))):
            self._send_param(self._param_queue.pop(0))
        return n

    def _read(self) -> bytes | None:
        """The next datagram (or stream chunk); b"" for one dropped unread, None when
        nothing is waiting."""
        try:
            if self._peer is None:
                return bytes(self.conn.recv() or b"") or None
            data, addr = self.conn.port.recvfrom(65535)
            if addr != self._peer:   # not the ground station this run talks to
                self.stats["foreign_source"] += 1
                return b""
            return data
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:   # e.g. ECONNREFUSED while no ground station listens, a reset TCP peer
            self.stats["recv_error"] += 1
            return None

    @staticmethod
    def _parser():
        p = mavlink.MAVLink(None)
        p.robust_parsing = True   # garbage comes back as BAD_DATA instead of raising
        return p

    def handle_datagram(self, data: bytes) -> int:
        """Parse and handle one received UDP datagram (or a chunk of a stream); returns
        the messages handled.  Never raises: what cannot be parsed is counted and dropped."""
        self.stats["datagrams"] += 1
        if self._datagrams and (not data or data[0] not in (0xFD, 0xFE) or len(data) > MAX_DATAGRAM_BYTES):
            # a datagram is message-aligned: one that does not start with a packet, or is
            # longer than the packets it may hold, is garbage, dropped without a scan
            self.stats["bad_data"] += 1
            return 0
        parser = self._stream_parser or self._parser()
        n = 0
        try:
            m = parser.parse_char(bytes(data))
            while m is not None and n < MAX_MESSAGES_PER_DATAGRAM:
                if m.get_type() == "BAD_DATA":
                    self.stats["bad_data"] += 1
                    if self._datagrams:
                        return n   # what follows garbage in a datagram is not trusted either
                else:
                    n += 1
                    self._handle_safely(m)
                m = parser.parse_char(b"")
            if m is not None:
                self.stats["excess_messages"] += 1   # more packets than one datagram may carry
            elif self._datagrams and parser.buf_len() > 0:
                self.stats["truncated"] += 1
        except Exception:   # the parser must never take the flight software down
            self.stats["bad_data"] += 1
            if self._stream_parser is not None:
                self._stream_parser = self._parser()
        return n

    def _handle_safely(self, msg) -> None:
        try:
            self._handle(msg)
        except Exception:   # a bug in a handler is counted; the flight software goes on
            self.stats["handler_error"] += 1

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        self.stats["received"] += 1
        if self.tlog is not None:
            self.tlog.write(msg)
        target = getattr(msg, "target_system", None)
        if target is None:
            return   # another node's telemetry (HEARTBEAT, ...): nothing to act on
        component = getattr(msg, "target_component", 0)
        if target not in (0, self.system_id) or component not in (0, self.component_id):
            self.stats["not_for_us"] += 1
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._handle_command(msg, CommandArgs.of(msg), "cmd")
        elif kind in READ_ONLY_MESSAGES:
            self._handle_read(kind, msg)
        else:
            verdict = self.check_signature(msg)
            if verdict != "ok":
                self._refuse_write(kind, msg, verdict, f"{kind} refused: {SIGNATURE_TEXT[verdict]}")
            elif kind == "PARAM_SET":
                self._param_set(msg)
            elif kind == "SET_MODE" and mavlink.MAV_CMD_DO_SET_MODE in self._commands:
                self._handle_command(msg, CommandArgs.of(msg), "set_mode", signed=True)
            else:
                self._refuse_write(kind, msg, "unsupported", f"{kind} not served")

    def _count_refusal(self, prefix: str, reason: str) -> None:
        self.stats["refused"] += 1
        self.stats[f"refused_{reason}"] += 1
        self.stats[f"{prefix}_{reason}"] += 1

    def _refuse_write(self, kind: str, msg, reason: str, text: str) -> None:
        """Refuse a writing message other than a command, answered as its protocol has it."""
        prefix = {"PARAM_SET": "param_set", "SET_MODE": "set_mode", "PARAM_EXT_SET": "param_ext_set"}.get(
            kind, "mission" if kind in MISSION_WRITES else kind.lower())
        self._count_refusal(prefix, reason)
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if kind == "PARAM_SET":
            name = self._param_name(msg)
            error = (mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST if reason == "unknown" else
                     mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE if reason == "range" else
                     mavlink.MAV_PARAM_ERROR_PERMISSION_DENIED)
            self.send(self.mav.param_error_encode(src, comp, param_id_bytes(msg.param_id), -1, error))
            if name is not None:
                self._send_param(name)   # the unchanged value: a ground station waiting for it sees the truth
        elif kind == "SET_MODE":
            # as ArduPilot answers SET_MODE: a COMMAND_ACK for the message id
            self.send(self.mav.command_ack_encode(mavlink.MAVLINK_MSG_ID_SET_MODE, mavlink.MAV_RESULT_DENIED,
                                                  0, 0, src, comp))
        elif kind in MISSION_WRITES:
            result = mavlink.MAV_MISSION_UNSUPPORTED if reason == "unsupported" else mavlink.MAV_MISSION_DENIED
            self.send(self.mav.mission_ack_encode(src, comp, result, getattr(msg, "mission_type", 0)))
        elif kind == "PARAM_EXT_SET":
            self.send(self.mav.param_ext_ack_encode(param_id_bytes(msg.param_id), b"", msg.param_type,
                                                    mavlink.PARAM_ACK_FAILED))
        else:
            return   # no answer in its protocol (and e.g. a stream of RC overrides must not flood the link)
        self.send_statustext(text, mavlink.MAV_SEVERITY_WARNING)

    def _handle_read(self, kind: str, msg) -> None:
        if kind == "PARAM_REQUEST_LIST":
            self._param_queue = self.params.names()
        elif kind == "PARAM_REQUEST_READ":
            name = self._param_name(msg)
            if name is None and 0 <= msg.param_index < len(self.params):
                name = self.params.names()[msg.param_index]
            if name is not None:
                self._send_param(name)
        elif kind == "MISSION_REQUEST_LIST":
            # no mission storage: an empty list, so a ground station's download ends at once
            self.send(self.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                    getattr(msg, "mission_type", 0)))

    def check_signature(self, msg) -> str:
        """'ok', 'unsigned', 'bad_signature' or 'replay' for a received message
        (``protocols.mavlink_signing.signature_verdict`` against this run's key and
        the streams seen so far)."""
        return signature_verdict(bytes(msg.get_msgbuf()), self.secret_key, self._streams,
                                 msg.get_srcSystem(), msg.get_srcComponent())

    def close(self) -> None:
        self.conn.close()
        if self.tlog is not None:
            self.tlog.close()
