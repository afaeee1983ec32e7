"""MAVLink link of the flight software: telemetry, parameters, signed commands, tlog.

It owns opening a MAVLink connection by URL with the project dialect
(``protocols/mavlink/cubesat.py``, generated from ``cubesat.xml``), the
``MavlinkEndpoint`` the flight software polls once per cycle (HEARTBEAT as
MAV_TYPE_SPACECRAFT_ORBITER, SYS_STATUS, ATTITUDE_QUATERNION, the dialect
messages, STATUSTEXT; the PARAM_* protocol against a ``ParamTable``;
COMMAND_LONG with COMMAND_ACK, where commands that change the spacecraft are
accepted only when MAVLink 2 signed with the run's key), and the tlog writer
(8-byte big-endian microsecond timestamp + raw message, pymavlink's format).

Signature checking is done here rather than by pymavlink's parser because the
parser's replay window is advanced before the signature is verified, so one
wrongly signed packet with a large timestamp could lock out the real key; here a
stream's timestamp only moves on a good signature.  Every refusal is counted.
"""
from __future__ import annotations

import hashlib
import struct
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

from pymavlink import mavutil

from protocols.mavlink import cubesat as mavlink

DEFAULT_URL = "udpout:127.0.0.1:14550"   # like PX4 SITL's telemetry to a ground station
SIGNING_EPOCH_UNIX_S = 1420070400        # MAVLink 2 signing timestamps: 10 us since 2015-01-01
NEW_STREAM_WINDOW = 6_000_000            # 60 s in 10 us units (MAVLink signing spec)

# Commands that only read: accepted unsigned.
READ_ONLY_COMMANDS = frozenset({
    mavlink.MAV_CMD_REQUEST_MESSAGE,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION,
})


def signing_timestamp(unix_s: float | None = None) -> int:
    """MAVLink 2 signing timestamp (10 us units since 2015-01-01) for a Unix time."""
    t = time.time() if unix_s is None else unix_s
    return int(max(0.0, t - SIGNING_EPOCH_UNIX_S) * 100_000)


def key_from_passphrase(passphrase: str) -> bytes:
    """32-byte signing key as MAVProxy derives it (SHA-256 of the passphrase)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def open_mavlink(url: str = DEFAULT_URL, *, system_id: int = 1, component_id: int = 1):
    """A pymavlink connection on ``url`` speaking the project dialect (MAVLink 2)."""
    # No dialect= here: mavutil.set_dialect changes process-wide state; the
    # connection's parser is replaced by the project dialect instead.
    conn = mavutil.mavlink_connection(url, source_system=system_id, source_component=component_id)
    conn.mav = mavlink.MAVLink(conn, srcSystem=system_id, srcComponent=component_id)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


class TlogWriter:
    """Appends MAVLink messages to a .tlog file readable by mavutil.mavlink_connection."""

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.time):
        self.path = Path(path)
        self._f = open(self.path, "ab")
        self._clock = clock
        self.count = 0

    def write(self, msg_or_buf, unix_s: float | None = None) -> None:
        buf = msg_or_buf if isinstance(msg_or_buf, (bytes, bytearray)) else msg_or_buf.get_msgbuf()
        t = self._clock() if unix_s is None else unix_s
        # pymavlink's tlog: big-endian uint64 Unix microseconds, then the packet.
        self._f.write(struct.pack(">Q", int(t * 1e6)) + bytes(buf))
        self._f.flush()  # a crashed run still leaves a readable log
        self.count += 1

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class Param:
    value: float
    on_set: Callable[[str, float], None] | None = None
    param_type: int = mavlink.MAV_PARAM_TYPE_REAL32


class ParamTable:
    """Flight-software parameters: name (<= 16 chars) -> float, with set callbacks."""

    def __init__(self, values: Mapping[str, float] | None = None):
        self._p: dict[str, Param] = {}
        for k, v in (values or {}).items():
            self.add(k, v)

    def add(self, name: str, value: float, on_set: Callable[[str, float], None] | None = None) -> None:
        if len(name) > 16:
            raise ValueError(f"MAVLink parameter ids are at most 16 characters: {name!r}")
        self._p[name] = Param(float(value), on_set)

    def names(self) -> list[str]:
        return list(self._p)

    def get(self, name: str) -> float:
        return self._p[name].value

    def index(self, name: str) -> int:
        return list(self._p).index(name)

    def __contains__(self, name) -> bool:
        return name in self._p

    def __len__(self) -> int:
        return len(self._p)

    def set(self, name: str, value: float) -> float:
        p = self._p[name]
        # Stored as float32 like the wire value, so a read-back equals what was sent.
        p.value = struct.unpack("<f", struct.pack("<f", float(value)))[0]
        if p.on_set is not None:
            p.on_set(name, p.value)
        return p.value


CommandHandler = Callable[[object], int]   # COMMAND_LONG message -> MAV_RESULT


@dataclass
class _Command:
    handler: CommandHandler
    changes_spacecraft: bool


class MavlinkEndpoint:
    """The flight software's MAVLink endpoint; call ``poll()`` once per cycle.

    ``secret_key`` (32 bytes) is the run's signing key; without one every
    spacecraft-changing command is refused.  ``stats`` counts messages in and
    out and every refusal: ``cmd_unsigned``, ``cmd_bad_signature``,
    ``cmd_replay``, ``cmd_unsupported``, ``cmd_accepted``, ``param_set``,
    ``param_set_refused``, ``bad_data``.
    """

    def __init__(self, url: str = DEFAULT_URL, *, system_id: int = 1, component_id: int = 1,
                 secret_key: bytes | None = None, params: ParamTable | None = None,
                 tlog: TlogWriter | None = None, heartbeat_period_s: float = 1.0,
                 param_set_requires_signing: bool = False, sign_outgoing: bool = False,
                 clock: Callable[[], float] = time.monotonic, link_id: int = 0,
                 params_per_poll: int = 10):
        self.conn = open_mavlink(url, system_id=system_id, component_id=component_id)
        self.mav = self.conn.mav
        self.system_id, self.component_id = system_id, component_id
        self.secret_key = secret_key
        if secret_key is not None:
            if len(secret_key) != 32:
                raise ValueError("MAVLink 2 signing keys are 32 bytes")
            # pymavlink signs outgoing packets with this; incoming checks are ours.
            self.mav.signing.secret_key = secret_key
            self.mav.signing.sign_outgoing = sign_outgoing
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = signing_timestamp()
            self.mav.signing.allow_unsigned_callback = lambda mav, msg_id: True
        self.params = params if params is not None else ParamTable()
        self.param_set_requires_signing = param_set_requires_signing
        self.tlog = tlog
        self.heartbeat_period_s = heartbeat_period_s
        self._clock = clock
        self._t_boot = clock()
        self._next_heartbeat = self._t_boot
        self._commands: dict[int, _Command] = {}
        self._streams: dict[tuple[int, int, int], int] = {}
        self._param_queue: list[str] = []
        self.params_per_poll = params_per_poll
        self.custom_mode = 0
        self.system_status = mavlink.MAV_STATE_ACTIVE
        self.stats = Counter()

    # ------------------------------------------------------------ sending
    def send(self, msg) -> None:
        """Send any message object of the dialect (e.g. ``mav.cubesat_wheels_encode(...)``)."""
        self.mav.send(msg)
        self.stats["sent"] += 1
        if self.tlog is not None:
            self.tlog.write(msg)

    def time_boot_ms(self) -> int:
        return int((self._clock() - self._t_boot) * 1000) & 0xFFFFFFFF

    def send_heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_SPACECRAFT_ORBITER, mavlink.MAV_AUTOPILOT_GENERIC,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, self.custom_mode, self.system_status))

    def send_sys_status(self, *, load_permille: int = 0, voltage_mV: int = 0xFFFF,
                        current_cA: int = -1, battery_pct: int = -1, drop_rate_comm: int = 0,
                        errors_comm: int = 0, sensors_present: int = 0,
                        sensors_enabled: int = 0, sensors_health: int = 0) -> None:
        self.send(self.mav.sys_status_encode(sensors_present, sensors_enabled, sensors_health,
                                             load_permille, voltage_mV, current_cA, battery_pct,
                                             drop_rate_comm, errors_comm, 0, 0, 0, 0))

    def send_attitude(self, q_ib, w_body_radps, time_boot_ms: int | None = None) -> None:
        """ATTITUDE_QUATERNION from q_ib = [w, x, y, z] (body to inertial) and body rates."""
        t = self.time_boot_ms() if time_boot_ms is None else time_boot_ms
        self.send(self.mav.attitude_quaternion_encode(
            t, float(q_ib[0]), float(q_ib[1]), float(q_ib[2]), float(q_ib[3]),
            float(w_body_radps[0]), float(w_body_radps[1]), float(w_body_radps[2]),
            [0.0, 0.0, 0.0, 0.0]))

    def send_statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.send(self.mav.statustext_encode(severity, text[:50].encode("ascii", "replace")))

    def register_command(self, command: int, handler: CommandHandler,
                         changes_spacecraft: bool = True) -> None:
        """Serve COMMAND_LONG ``command``; the handler returns a MAV_RESULT."""
        self._commands[command] = _Command(handler, changes_spacecraft)

    # ------------------------------------------------------------ receiving
    def poll(self, max_messages: int = 50) -> int:
        """Non-blocking: handle at most ``max_messages`` received messages,
        stream up to ``params_per_poll`` queued PARAM_VALUEs, send HEARTBEAT when due.  Returns the
        number of messages handled."""
        now = self._clock()
        if self.heartbeat_period_s and now >= self._next_heartbeat:
            self.send_heartbeat()
            # Absolute schedule so the rate does not drift with poll jitter.
            self._next_heartbeat += self.heartbeat_period_s
            if self._next_heartbeat < now:
                self._next_heartbeat = now + self.heartbeat_period_s
        n = 0
        for _ in range(max_messages):
            msg = self.conn.recv_msg()
            if msg is None:
                break
            n += 1
            self._handle(msg)
        for _ in range(min(self.params_per_poll, len(self._param_queue))):
            self._send_param(self._param_queue.pop(0))
        return n

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        self.stats["received"] += 1
        if self.tlog is not None and kind != "BAD_DATA":
            self.tlog.write(msg)
        if kind == "BAD_DATA":
            self.stats["bad_data"] += 1
            return
        target = getattr(msg, "target_system", None)
        if target not in (None, 0, self.system_id):
            return
        if kind == "PARAM_REQUEST_LIST":
            self._param_queue = self.params.names()
        elif kind == "PARAM_REQUEST_READ":
            name = self._param_name(msg)
            if name is None and 0 <= msg.param_index < len(self.params):
                name = self.params.names()[msg.param_index]
            if name is not None:
                self._send_param(name)
        elif kind == "PARAM_SET":
            name = self._param_name(msg)
            if name is None:
                self.stats["param_set_unknown"] += 1
                return
            if self.param_set_requires_signing and self.check_signature(msg) != "ok":
                self.stats["param_set_refused"] += 1
            else:
                self.params.set(name, msg.param_value)
                self.stats["param_set"] += 1
            self._send_param(name)   # the current value is the PARAM_SET reply either way
        elif kind == "COMMAND_LONG":
            self._handle_command(msg)

    def _param_name(self, msg) -> str | None:
        pid = msg.param_id
        if isinstance(pid, bytes):
            pid = pid.decode("ascii", "replace")
        pid = pid.rstrip("\x00")
        return pid if pid in self.params else None

    def _send_param(self, name: str) -> None:
        self.send(self.mav.param_value_encode(name.encode("ascii"), self.params.get(name),
                                              mavlink.MAV_PARAM_TYPE_REAL32, len(self.params),
                                              self.params.index(name)))

    def _handle_command(self, msg) -> None:
        cmd = self._commands.get(msg.command)
        result = mavlink.MAV_RESULT_UNSUPPORTED
        if cmd is None:
            self.stats["cmd_unsupported"] += 1
        else:
            verdict = self.check_signature(msg) if cmd.changes_spacecraft else "ok"
            if verdict != "ok":
                self.stats[f"cmd_{verdict}"] += 1
                self.stats["cmd_refused"] += 1
                result = mavlink.MAV_RESULT_DENIED
                self.send_statustext(f"command {msg.command} refused: {verdict.replace('_', ' ')}",
                                     mavlink.MAV_SEVERITY_WARNING)
            else:
                try:
                    result = int(cmd.handler(msg))
                except Exception:  # a bad handler must not kill the flight software
                    result = mavlink.MAV_RESULT_FAILED
                    self.stats["cmd_handler_error"] += 1
                self.stats["cmd_accepted" if result == mavlink.MAV_RESULT_ACCEPTED else "cmd_not_accepted"] += 1
        self.send(self.mav.command_ack_encode(msg.command, result, 0, 0,
                                              msg.get_srcSystem(), msg.get_srcComponent()))

    def check_signature(self, msg) -> str:
        """'ok', 'unsigned', 'bad_signature' or 'replay' for a received message.

        MAVLink 2 signing: signature = first 6 bytes of SHA-256(key + packet
        without the signature); a stream (link id, system, component) must
        present strictly increasing timestamps, and a new stream must be no
        more than 60 s behind local time (MAVLink 2 message signing spec).
        """
        buf = bytes(msg.get_msgbuf())
        if self.secret_key is None:
            return "unsigned" if not (len(buf) > 13 and buf[0] == 0xFD and buf[2] & 0x01) else "bad_signature"
        if len(buf) < 13 or buf[0] != 0xFD or not (buf[2] & 0x01):
            return "unsigned"
        if hashlib.sha256(self.secret_key + buf[:-6]).digest()[:6] != buf[-6:]:
            return "bad_signature"
        link_id = buf[-13]
        ts = int.from_bytes(buf[-12:-6], "little")
        key = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        last = self._streams.get(key)
        if last is not None and ts <= last:
            return "replay"
        if last is None and ts + NEW_STREAM_WINDOW < signing_timestamp():
            return "replay"
        self._streams[key] = ts
        return "ok"

    def close(self) -> None:
        self.conn.close()
        if self.tlog is not None:
            self.tlog.close()
