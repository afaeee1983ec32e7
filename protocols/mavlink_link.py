"""MAVLink link of the flight software: telemetry, parameters, signed commands, tlog.

It owns opening a MAVLink connection by URL with the project dialect
(``protocols/mavlink/cubesat.py``, generated from ``cubesat.xml``) and the local
address its socket binds (127.0.0.1 unless asked otherwise), the run's signing
secret on disk (written mode 0600, refused when others can read it, a passphrase
derived as MAVProxy's ``signing setup``), the ``MavlinkEndpoint`` the flight
software polls once per cycle (HEARTBEAT as MAV_TYPE_SPACECRAFT_ORBITER,
SYS_STATUS, ATTITUDE_QUATERNION with ATTITUDE, GPS_RAW_INT and GLOBAL_POSITION_INT
of a receiver fix in the units and frames of common.xml (geodetic WGS-84 through
ERFA's gc2gd, NED velocities), the dialect messages, STATUSTEXT; the modes by name
(the dialect's CUBESAT_MODE as AVAILABLE_MODES and CURRENT_MODE of the standard
modes protocol, and as pymavlink's custom_mode_map.json, which stock MAVProxy
reads); MAV_CMD_REQUEST_MESSAGE; the PARAM_* protocol against a ``ParamTable``
whose every value has a range; COMMAND_LONG and COMMAND_INT with one truthful
COMMAND_ACK; SET_MODE; MISSION_* refused), and the tlog writer (8-byte big-endian
microsecond timestamp + raw message, pymavlink's format) on the clock it is given.

Every message addressed to this system that is not a read-only request
(``READ_ONLY_MESSAGES``) writes, and is acted on only when MAVLink 2 signed with
the run's key; every refusal is answered as its protocol allows and counted in
``MavlinkEndpoint.stats`` by reason.  Signature checking is done here rather than
by pymavlink's parser because the parser's replay window is advanced before the
signature is verified, so one wrongly signed packet with a large timestamp could
lock out the real key; here a stream's timestamp only moves on a good signature.
UDP datagrams are message-aligned, so each is parsed on its own: garbage is
counted and dropped with its datagram and never delays the next one.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import stat
import struct
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import erfa
from pymavlink import mavutil

from protocols.mavlink import cubesat as mavlink

DEFAULT_URL = "udpout:127.0.0.1:14550"   # like PX4 SITL's telemetry to a ground station
DEFAULT_BIND = "127.0.0.1"               # nothing leaves the machine unless a scenario asks
SIGNING_EPOCH_UNIX_S = 1420070400        # MAVLink 2 signing timestamps: 10 us since 2015-01-01
NEW_STREAM_WINDOW = 6_000_000            # 60 s in 10 us units (MAVLink signing spec)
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


class SigningKeyError(ValueError):
    """A signing key file that must not be used; the message says why and the fix."""


def signing_timestamp(unix_s: float | None = None) -> int:
    """MAVLink 2 signing timestamp (10 us units since 2015-01-01) for a Unix time."""
    t = time.time() if unix_s is None else unix_s
    return int(max(0.0, t - SIGNING_EPOCH_UNIX_S) * 100_000)


def key_from_passphrase(passphrase: str) -> bytes:
    """32-byte signing key as MAVProxy derives it (``signing setup`` / ``signing key``:
    SHA-256 of the ASCII passphrase, mavproxy_signing.passphrase_to_key)."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def write_private_file(path: str | Path, text: str) -> Path:
    """Create ``path`` with mode 0600 from the start (never readable by others, not even
    for the moment a chmod after the write would leave) and write ``text``; an existing
    file is refused, so a stale or planted key is never reused."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(text)
    return path


def load_signing_key(path: str | Path, *, passphrase: bool = False) -> bytes:
    """The 32-byte key from a private file: 64 hex digits, or (``passphrase``) a
    passphrase derived as MAVProxy derives it.  Raises SigningKeyError naming the
    file, the problem and the fix."""
    path = Path(path)
    what = "passphrase" if passphrase else "key"
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError as e:
        raise SigningKeyError(f"signing {what} file {path}: cannot open ({e.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())   # of the file opened, not of whatever the path names later
        if not stat.S_ISREG(st.st_mode):
            raise SigningKeyError(f"signing {what} file {path}: not a regular file")
        if st.st_mode & 0o077:
            raise SigningKeyError(f"signing {what} file {path} has mode {stat.S_IMODE(st.st_mode):04o}: "
                                  f"group or others may read it — chmod 600 {path}")
        if hasattr(os, "getuid") and st.st_uid != os.getuid():
            raise SigningKeyError(f"signing {what} file {path} belongs to another user (uid {st.st_uid})")
        raw = f.read(4097)
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise SigningKeyError(f"signing {what} file {path}: not ASCII text — expected "
                              + ("a passphrase (MAVProxy: signing key PASSPHRASE)" if passphrase
                                 else "64 hex digits")) from None
    if passphrase:
        if not text or len(text) > 4096 or any(c.isspace() for c in text):
            raise SigningKeyError(f"signing passphrase file {path}: expected one word of 1 to 4096 ASCII "
                                  "characters without spaces (MAVProxy's signing key takes one word)")
        return key_from_passphrase(text)
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise SigningKeyError(f"signing key file {path}: expected 64 hex digits (a 32-byte key), "
                              f"got {len(text)} characters")
    return key


_SCHEMES = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout", "udpbcast": "udpbcast",
            "tcp": "tcp", "tcpin": "tcpin"}


@dataclass(frozen=True)
class MavlinkUrl:
    scheme: str      # udpin, udpout, udpbcast, tcp, tcpin, serial
    host: str
    port: int


def parse_mavlink_url(url: str) -> MavlinkUrl:
    """Check a pymavlink connection string; ValueError says what is wrong and the fix.
    ``udp:`` is pymavlink's udpin; a serial device is ``/dev/...`` or ``COMn``
    (``host`` = the device, ``port`` = 0)."""
    if not isinstance(url, str) or not url:
        raise ValueError(f"MAVLink URL {url!r}: expected e.g. \"udpout:127.0.0.1:14550\"")
    if url.startswith(("/dev/", "COM")):
        return MavlinkUrl("serial", url.split(",")[0], 0)
    scheme, _, rest = url.partition(":")
    schemes = _SCHEMES
    if scheme not in schemes:
        raise ValueError(f"MAVLink URL {url!r}: unknown scheme {scheme!r} — expected one of "
                         "udp, udpin, udpout, udpbcast, tcp, tcpin or a serial device")
    host, _, port_text = rest.rpartition(":")
    if not host or not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise ValueError(f"MAVLink URL {url!r}: expected {scheme}:HOST:PORT with PORT in 1..65535, "
                         "e.g. \"udpout:127.0.0.1:14550\"")
    return MavlinkUrl(schemes[scheme], host, int(port_text))


def open_mavlink(url: str = DEFAULT_URL, *, system_id: int = 1, component_id: int = 1,
                 bind_address: str | None = None):
    """A pymavlink connection on ``url`` speaking the project dialect (MAVLink 2).

    ``bind_address``: the local address of an outgoing UDP socket (``udpout``),
    bound before anything is sent; pymavlink otherwise leaves it unbound, and the
    first send binds it to every interface (0.0.0.0).  A listening URL binds the
    address it names."""
    # a network URL is checked; anything else (a tlog file) goes to pymavlink as given
    parsed = parse_mavlink_url(url) if url.partition(":")[0] in _SCHEMES else None
    # No dialect= here: mavutil.set_dialect changes process-wide state; the
    # connection's parser is replaced by the project dialect instead.
    conn = mavutil.mavlink_connection(url, source_system=system_id, source_component=component_id)
    if bind_address is not None and parsed is not None and parsed.scheme in ("udpout", "udpbcast"):
        try:
            conn.port.bind((bind_address, 0))
        except OSError as e:
            conn.close()
            raise ValueError(f"MAVLink bind address {bind_address!r}: {e.strerror} — expected a local "
                             "address such as 127.0.0.1") from None
    conn.mav = mavlink.MAVLink(conn, srcSystem=system_id, srcComponent=component_id)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


MAX_HELD_TLOG_MESSAGES = 10_000   # held while the clock is unknown (a start-up's worth)


class TlogWriter:
    """Appends MAVLink messages to a .tlog file readable by mavutil.mavlink_connection.

    ``clock`` gives the stamp in Unix seconds: wall time by default (a live ground
    station's log), or a mission clock (the flight software's: scenario epoch + sim
    time), which may answer None while it is not known yet (before the epoch frames):
    messages are then held, up to MAX_HELD_TLOG_MESSAGES, and written with the first
    instant the clock gives; at ``close`` with the clock still unknown they are written
    with the wall time they were sent at, the only clock there was.  Stamps never go
    back: a log viewer plots the messages in the order they were sent."""

    def __init__(self, path: str | Path, clock: Callable[[], float | None] = time.time):
        self.path = Path(path)
        self._f = open(self.path, "ab")
        self.clock = clock
        self.count = 0
        self.dropped = 0          # held messages beyond MAX_HELD_TLOG_MESSAGES
        self._held: list[tuple[float, bytes]] = []
        self._last_us = 0

    def write(self, msg_or_buf, unix_s: float | None = None) -> None:
        buf = bytes(msg_or_buf if isinstance(msg_or_buf, (bytes, bytearray)) else msg_or_buf.get_msgbuf())
        t = self.clock() if unix_s is None else unix_s
        if t is None or not math.isfinite(t):
            if len(self._held) < MAX_HELD_TLOG_MESSAGES:
                self._held.append((time.time(), buf))
            else:
                self.dropped += 1
            return
        if self._held:
            self._write_held(lambda wall_s: t)
        self._write(t, buf)

    def _write(self, unix_s: float, buf: bytes) -> None:
        t_us = max(self._last_us, int(round(unix_s * 1e6)))
        self._last_us = t_us
        # pymavlink's tlog: big-endian uint64 Unix microseconds, then the packet.
        self._f.write(struct.pack(">Q", t_us) + buf)
        self._f.flush()  # a crashed run still leaves a readable log
        self.count += 1

    def _write_held(self, stamp: Callable[[float], float]) -> None:
        held, self._held = self._held, []
        for wall_s, buf in held:
            self._write(stamp(wall_s), buf)

    def close(self) -> None:
        if not self._f.closed:
            if self._held:
                self._write_held(lambda wall_s: wall_s)
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


_F32_MAX = 3.4028234663852886e38


def as_real32(x: float) -> float:
    """``x`` rounded to the wire's REAL32 (beyond its range: ±inf, as a sender's float would be)."""
    x = float(x)
    if math.isfinite(x) and abs(x) > _F32_MAX:
        return math.copysign(math.inf, x)
    return struct.unpack("<f", struct.pack("<f", x))[0]


def range_refusal(label: str, value: float, lo: float, hi: float) -> str | None:
    """Why ``value`` may not be used for ``label`` (NaN, ±inf or outside [lo, hi]), or None."""
    value = float(value)
    if math.isfinite(value) and lo <= value <= hi:
        return None
    return f"{label} = {value:.4g} refused: outside [{lo:.4g}, {hi:.4g}]"


# ------------------------------------------------------------ standard telemetry
# The values a stock ground station reads, in the units and frames of common.xml.
INT16_MAX, UINT16_MAX, INT32_MAX = 32767, 65535, 2**31 - 1
MODE_PREFIX = "CUBESAT_MODE_"
CUSTOM_MODE_MAP_FILE = Path(__file__).resolve().parent / "mavlink" / "custom_mode_map.json"


def mode_names() -> dict[int, str]:
    """custom_mode -> the name a ground station shows, from the dialect's CUBESAT_MODE."""
    return {int(v): e.name[len(MODE_PREFIX):] for v, e in mavlink.enums["CUBESAT_MODE"].items()
            if e.name.startswith(MODE_PREFIX) and not e.name.endswith("ENUM_END")}


def custom_mode_map() -> dict[str, dict[str, str]]:
    """pymavlink's ``~/.pymavlink/custom_mode_map.json`` content naming the modes of
    MAV_TYPE_SPACECRAFT_ORBITER: what stock pymavlink and MAVProxy (``mode_string_v10``)
    read to show a heartbeat's custom_mode by name (they do not read AVAILABLE_MODES)."""
    return {str(mavlink.MAV_TYPE_SPACECRAFT_ORBITER): {str(k): v for k, v in mode_names().items()}}


def custom_mode_map_text() -> str:
    """The shipped protocols/mavlink/custom_mode_map.json, byte for byte."""
    return json.dumps(custom_mode_map(), indent=1) + "\n"


def _saturate(x: float, lo: int, hi: int) -> int:
    """``x`` rounded into an integer field's [lo, hi] (a value beyond it reads as the limit)."""
    return int(min(max(round(x), lo), hi))


def geodetic_of_ecef(r_ecef_m) -> tuple[float, float, float]:
    """(geodetic latitude [rad], longitude [rad], height above the WGS-84 ellipsoid [m])
    of an ECEF (ITRF) position: ERFA's gc2gd (SOFA iauGc2gd) on WGS-84."""
    lon, lat, h = erfa.gc2gd(erfa.WGS84, [float(r_ecef_m[0]), float(r_ecef_m[1]), float(r_ecef_m[2])])
    return float(lat), float(lon), float(h)


def ned_of_ecef(lat_rad: float, lon_rad: float, v_ecef) -> tuple[float, float, float]:
    """An ECEF vector's north, east and down components at a geodetic latitude and longitude."""
    sl, cl, so, co = math.sin(lat_rad), math.cos(lat_rad), math.sin(lon_rad), math.cos(lon_rad)
    x, y, z = float(v_ecef[0]), float(v_ecef[1]), float(v_ecef[2])
    return (-sl * co * x - sl * so * y + cl * z, -so * x + co * y, -cl * co * x - cl * so * y - sl * z)


def euler_of_quaternion(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of q = [w, x, y, z] (body to reference, Hamilton) in
    ATTITUDE's convention: the aeronautical Z-Y-X intrinsic sequence (yaw, then pitch,
    then roll), as pymavlink's Quaternion.euler gives it."""
    w, x, y, z = (float(q[i]) for i in range(4))
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


@dataclass(frozen=True)
class ModeInfo:
    """One mode as the standard modes protocol announces it (AVAILABLE_MODES)."""

    custom_mode: int
    name: str
    properties: int = 0   # MAV_MODE_PROPERTY bits (e.g. NOT_USER_SELECTABLE)


@dataclass
class Param:
    value: float
    on_set: Callable[[str, float], None] | None = None
    lo: float = -_F32_MAX   # every parameter is finite; a range narrows that
    hi: float = _F32_MAX
    param_type: int = mavlink.MAV_PARAM_TYPE_REAL32


class ParamTable:
    """Flight-software parameters: name (<= 16 chars) -> float in [lo, hi], with set callbacks.

    ``check(name, value)`` (optional) refuses values that depend on other parameters
    (e.g. a minimum above its maximum) with a reason text, or returns None."""

    def __init__(self, values: Mapping[str, float] | None = None,
                 check: Callable[[str, float], str | None] | None = None):
        self._p: dict[str, Param] = {}
        self._index: dict[str, int] = {}
        self.check = check
        for k, v in (values or {}).items():
            self.add(k, v)

    def add(self, name: str, value: float, on_set: Callable[[str, float], None] | None = None, *,
            lo: float = -_F32_MAX, hi: float = _F32_MAX) -> None:
        if not 0 < len(name) <= 16 or not name.isascii():
            raise ValueError(f"MAVLink parameter ids are 1 to 16 ASCII characters: {name!r}")
        if not (lo <= float(value) <= hi):
            raise ValueError(f"parameter {name} = {value!r} lies outside its own range [{lo}, {hi}]")
        self._index[name] = len(self._p)
        self._p[name] = Param(as_real32(value), on_set, float(lo), float(hi))

    def names(self) -> list[str]:
        return list(self._p)

    def get(self, name: str) -> float:
        return self._p[name].value

    def range(self, name: str) -> tuple[float, float]:
        p = self._p[name]
        return p.lo, p.hi

    def index(self, name: str) -> int:
        return self._index[name]

    def __contains__(self, name) -> bool:
        return name in self._p

    def __len__(self) -> int:
        return len(self._p)

    def refusal(self, name: str, value: float) -> str | None:
        """Why ``value`` may not be set (not finite, outside the range as REAL32, refused
        by ``check``), or None."""
        p = self._p[name]
        # compared as the wire's REAL32, so the range's own ends can be sent
        v = as_real32(value)
        why = range_refusal(name, v, as_real32(p.lo), as_real32(p.hi))
        if why is None and self.check is not None:
            why = self.check(name, v)
        return why

    def set(self, name: str, value: float) -> float:
        """Set a parameter (stored as REAL32 like the wire value, so a read-back equals
        what was sent); ValueError with the reason if ``refusal`` refuses it."""
        why = self.refusal(name, value)
        if why is not None:
            raise ValueError(why)
        p = self._p[name]
        p.value = as_real32(value)
        if p.on_set is not None:
            p.on_set(name, p.value)
        return p.value


@dataclass(frozen=True)
class CommandArgs:
    """A COMMAND_LONG, COMMAND_INT or SET_MODE as a handler sees it: param1..param7
    (COMMAND_INT's x, y are param5, param6 as plain integers, z is param7; SET_MODE is
    MAV_CMD_DO_SET_MODE with param1 = base_mode, param2 = custom_mode)."""

    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    param5: float
    param6: float
    param7: float
    source: str   # the message it came in: COMMAND_LONG, COMMAND_INT or SET_MODE

    @classmethod
    def of(cls, msg) -> "CommandArgs":
        kind = msg.get_type()
        if kind == "COMMAND_INT":
            return cls(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y),
                       msg.z, kind)
        if kind == "SET_MODE":
            return cls(mavlink.MAV_CMD_DO_SET_MODE, float(msg.base_mode), float(msg.custom_mode),
                       0.0, 0.0, 0.0, 0.0, 0.0, kind)
        return cls(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                   msg.param7, kind)


# CommandArgs -> MAV_RESULT, or (MAV_RESULT, reason text sent as STATUSTEXT with the ACK).
# A handler validates everything before it answers ACCEPTED: the ACK is the only answer.
CommandHandler = Callable[[CommandArgs], "int | tuple[int, str]"]


@dataclass
class _Command:
    handler: CommandHandler
    changes_spacecraft: bool


# the reason a handler's non-accepting MAV_RESULT is counted under
_RESULT_REASON = {mavlink.MAV_RESULT_DENIED: "invalid", mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "state",
                  mavlink.MAV_RESULT_FAILED: "failed", mavlink.MAV_RESULT_UNSUPPORTED: "unsupported"}
_SIGNATURE_TEXT = {"unsigned": "not signed with the run key", "bad_signature": "bad signature",
                   "replay": "replayed or stale signature"}


class MavlinkEndpoint:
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
        self._commands: dict[int, _Command] = {}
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

    def time_boot_ms(self) -> int:
        return int((self._clock() - self._t_boot) * 1000) & 0xFFFFFFFF

    def _heartbeat(self):
        return self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_SPACECRAFT_ORBITER, mavlink.MAV_AUTOPILOT_GENERIC,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, self.custom_mode, self.system_status)

    def send_heartbeat(self) -> None:
        self.send(self._heartbeat())

    def _current_mode(self):
        # the spacecraft's own mode logic moves it on purpose: the mode it is in is the
        # mode it intends (no standard mode fits a spacecraft's: NON_STANDARD)
        return self.mav.current_mode_encode(mavlink.MAV_STANDARD_MODE_NON_STANDARD, self.custom_mode,
                                            self.custom_mode)

    def send_current_mode(self) -> None:
        """CURRENT_MODE (standard modes protocol): on every mode change and at a low rate."""
        self.send(self._current_mode())

    def _available_modes(self, index: float) -> list | None:
        """AVAILABLE_MODES for param2 = 0 (every mode) or one 1-based index; None otherwise."""
        n = len(self.available_modes)
        if index == 0:
            chosen = range(1, n + 1)
        elif math.isfinite(index) and index == int(index) and 1 <= index <= n:
            chosen = [int(index)]
        else:
            return None
        return [self.mav.available_modes_encode(n, i, mavlink.MAV_STANDARD_MODE_NON_STANDARD,
                                                self.available_modes[i - 1].custom_mode,
                                                self.available_modes[i - 1].properties,
                                                self.available_modes[i - 1].name.encode("ascii"))
                for i in chosen]

    def _request_message(self, cmd: CommandArgs):
        """MAV_CMD_REQUEST_MESSAGE: ACK, then the message (a read: no signature needed)."""
        msg_id = cmd.param1
        if not (math.isfinite(msg_id) and msg_id == int(msg_id)):
            return mavlink.MAV_RESULT_DENIED, f"request of message {msg_id:.4g} refused: not a message id"
        provider = self.message_providers.get(int(msg_id))
        if provider is None:
            return mavlink.MAV_RESULT_UNSUPPORTED
        replies = provider(cmd.param2)
        if replies is None:
            return mavlink.MAV_RESULT_DENIED, f"request of message {int(msg_id)}: no entry {cmd.param2:.4g}"
        self._after_ack.extend(replies)
        return mavlink.MAV_RESULT_ACCEPTED

    def send_sys_status(self, *, load_permille: int = 0, voltage_mV: int = 0xFFFF,
                        current_cA: int = -1, battery_pct: int = -1, drop_rate_comm: int = 0,
                        errors_comm: int = 0, sensors_present: int = 0,
                        sensors_enabled: int = 0, sensors_health: int = 0) -> None:
        self.send(self.mav.sys_status_encode(sensors_present, sensors_enabled, sensors_health,
                                             load_permille, voltage_mV, current_cA, battery_pct,
                                             drop_rate_comm, errors_comm, 0, 0, 0, 0))

    def send_attitude(self, q_ib, w_body_radps, time_boot_ms: int | None = None) -> None:
        """ATTITUDE_QUATERNION from q_ib = [w, x, y, z] (body to inertial) and body rates,
        and beside it ATTITUDE: the same attitude as roll, pitch, yaw (Z-Y-X, against
        the same inertial frame), so a ground station that reads either shows one attitude."""
        t = self.time_boot_ms() if time_boot_ms is None else time_boot_ms
        wx, wy, wz = float(w_body_radps[0]), float(w_body_radps[1]), float(w_body_radps[2])
        self.send(self.mav.attitude_quaternion_encode(
            t, float(q_ib[0]), float(q_ib[1]), float(q_ib[2]), float(q_ib[3]), wx, wy, wz,
            [0.0, 0.0, 0.0, 0.0]))
        roll, pitch, yaw = euler_of_quaternion(q_ib)
        self.send(self.mav.attitude_encode(t, roll, pitch, yaw, wx, wy, wz))

    def send_gps(self, r_ecef_m, v_ecef_mps, *, time_usec: int, time_boot_ms: int,
                 sigma_r_m: float = math.nan, sigma_v_mps: float = math.nan) -> None:
        """GPS_RAW_INT and GLOBAL_POSITION_INT of a receiver fix (ECEF position and
        velocity); ``r_ecef_m`` None: GPS_RAW_INT without a fix, and no position.

        Latitude and longitude are geodetic (WGS-84) in degE7.  Altitude: the height
        above the WGS-84 ellipsoid, in ``alt_ellipsoid`` and, for want of a geoid model
        onboard, in the fields that ask for MSL (``alt``; EGM96's undulation is -106 to
        +85 m, under 0.03 % of a LEO altitude); ``relative_alt`` is the same height, as
        above a home on the ellipsoid (a spacecraft has no home: no HOME_POSITION is
        sent).  Velocities are relative to the Earth in the local NED frame (vx north,
        vy east, vz down, GLOBAL_POSITION_INT) and as speed and course over ground
        (GPS_RAW_INT); orbital speed is beyond those fields (327.67 m/s in int16 cm/s,
        655.34 m/s in uint16 cm/s): they saturate at their limits, and the exact
        velocity is in CUBESAT_ORBIT_STATE (source GPS, frame ECEF).  ``sigma_*``: the
        receiver's 1-sigma accuracy per axis (h_acc, v_acc, vel_acc); NaN: unknown."""
        m = self.mav
        if r_ecef_m is None:
            self.send(m.gps_raw_int_encode(time_usec, mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, UINT16_MAX,
                                           UINT16_MAX, UINT16_MAX, UINT16_MAX, 255, 0, 0, 0, 0, 0, 0))
            return
        lat, lon, h_m = geodetic_of_ecef(r_ecef_m)
        v_n, v_e, v_d = ned_of_ecef(lat, lon, v_ecef_mps)
        lat_e7 = _saturate(math.degrees(lat) * 1e7, -900_000_000, 900_000_000)
        lon_e7 = _saturate(math.degrees(lon) * 1e7, -1_800_000_000, 1_800_000_000)
        h_mm = _saturate(h_m * 1e3, -INT32_MAX, INT32_MAX)
        ground_cmps = math.hypot(v_n, v_e) * 100.0
        cog_cdeg = _saturate(math.degrees(math.atan2(v_e, v_n)) * 100.0, -36_000, 36_000) % 36_000

        def acc(sigma, scale):   # 0 in an accuracy field means unknown too
            return _saturate(sigma * scale, 0, 2**32 - 1) if math.isfinite(sigma) else 0
        self.send(m.gps_raw_int_encode(time_usec, mavlink.GPS_FIX_TYPE_3D_FIX, lat_e7, lon_e7, h_mm, UINT16_MAX,
                                       UINT16_MAX, _saturate(ground_cmps, 0, UINT16_MAX - 1), cog_cdeg, 255,
                                       h_mm, acc(sigma_r_m, 1e3), acc(sigma_r_m, 1e3), acc(sigma_v_mps, 1e3), 0, 0))
        self.send(m.global_position_int_encode(time_boot_ms, lat_e7, lon_e7, h_mm, h_mm,
                                               _saturate(v_n * 100.0, -INT16_MAX, INT16_MAX),
                                               _saturate(v_e * 100.0, -INT16_MAX, INT16_MAX),
                                               _saturate(v_d * 100.0, -INT16_MAX, INT16_MAX), UINT16_MAX))

    def send_statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT; a text longer than one message's 50 characters goes in chunks
        (MAVLink 2 ``id`` / ``chunk_seq``, reassembled by MAVProxy and QGroundControl)."""
        raw = text.encode("ascii", "replace")[:200]
        if len(raw) <= 50:
            self.send(self.mav.statustext_encode(severity, raw))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)]
        if len(chunks[-1]) == 50:
            chunks.append(b"")   # a full last chunk would not say that the text ends
        for seq, chunk in enumerate(chunks):
            self.send(self.mav.statustext_encode(severity, chunk, self._statustext_id, seq))

    def register_command(self, command: int, handler: CommandHandler,
                         changes_spacecraft: bool = True) -> None:
        """Serve ``command`` (COMMAND_LONG and COMMAND_INT; MAV_CMD_DO_SET_MODE also
        serves SET_MODE); the handler returns a MAV_RESULT, or (MAV_RESULT, reason)."""
        self._commands[command] = _Command(handler, changes_spacecraft)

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
                self._refuse_write(kind, msg, verdict, f"{kind} refused: {_SIGNATURE_TEXT[verdict]}")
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
            self.send(self.mav.param_error_encode(src, comp, _param_id_bytes(msg.param_id), -1, error))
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
            self.send(self.mav.param_ext_ack_encode(_param_id_bytes(msg.param_id), b"", msg.param_type,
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

    def _param_set(self, msg) -> None:
        name = self._param_name(msg)
        if name is None:
            self._refuse_write("PARAM_SET", msg, "unknown",
                               f"PARAM_SET {_param_text(msg.param_id)!r}: no such parameter")
            return
        why = self.params.refusal(name, msg.param_value)
        if why is not None:
            self._refuse_write("PARAM_SET", msg, "range", why)
            return
        try:
            self.params.set(name, msg.param_value)
        except Exception:
            self.stats["handler_error"] += 1
            self._refuse_write("PARAM_SET", msg, "failed", f"PARAM_SET {name} failed")
            return
        self.stats["param_set"] += 1
        self._send_param(name)   # the PARAM_SET reply is the new value

    def _param_name(self, msg) -> str | None:
        pid = _param_text(msg.param_id)
        return pid if pid in self.params else None

    def _send_param(self, name: str) -> None:
        self.send(self.mav.param_value_encode(name.encode("ascii"), self.params.get(name),
                                              mavlink.MAV_PARAM_TYPE_REAL32, len(self.params),
                                              self.params.index(name)))

    def _handle_command(self, msg, args: CommandArgs, prefix: str, signed: bool = False) -> None:
        cmd = self._commands.get(args.command)
        result, text = mavlink.MAV_RESULT_UNSUPPORTED, ""
        verdict = "ok" if signed or (cmd is not None and not cmd.changes_spacecraft) else self.check_signature(msg)
        if cmd is None:
            self._count_refusal(prefix, "unsupported")
        elif verdict != "ok":
            result, text = mavlink.MAV_RESULT_DENIED, f"command {args.command} refused: {_SIGNATURE_TEXT[verdict]}"
            self._count_refusal(prefix, verdict)
        else:
            try:
                outcome = cmd.handler(args)
                result, text = (outcome if isinstance(outcome, tuple) else (outcome, ""))
                result = int(result)
            except Exception:   # a bad handler must not kill the flight software
                result, text = mavlink.MAV_RESULT_FAILED, f"command {args.command} failed"
                self.stats["handler_error"] += 1
            if result == mavlink.MAV_RESULT_ACCEPTED:
                self.stats[f"{prefix}_accepted"] += 1
            else:
                self._count_refusal(prefix, _RESULT_REASON.get(result, "failed"))
        if prefix == "cmd" and result not in (mavlink.MAV_RESULT_ACCEPTED,):
            self.stats["cmd_refused"] += 1
        ack_for = mavlink.MAVLINK_MSG_ID_SET_MODE if args.source == "SET_MODE" else args.command
        self.send(self.mav.command_ack_encode(ack_for, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        replies, self._after_ack = self._after_ack, []
        for reply in replies:
            self.send(reply)
        if text:
            self.send_statustext(text, mavlink.MAV_SEVERITY_WARNING)

    def check_signature(self, msg) -> str:
        """'ok', 'unsigned', 'bad_signature' or 'replay' for a received message.

        MAVLink 2 signing: signature = first 6 bytes of SHA-256(key + packet
        without the signature); a stream (link id, system, component) must
        present strictly increasing timestamps, and a new stream must be no
        more than 60 s behind local time (MAVLink 2 message signing spec).
        """
        buf = bytes(msg.get_msgbuf())
        signed = len(buf) > 13 and buf[0] == 0xFD and bool(buf[2] & 0x01)
        if not signed:
            return "unsigned"
        if self.secret_key is None:
            return "bad_signature"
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


def _param_text(pid) -> str:
    if isinstance(pid, (bytes, bytearray)):
        pid = pid.decode("ascii", "replace")
    return str(pid).rstrip("\x00")


def _param_id_bytes(pid) -> bytes:
    return (pid if isinstance(pid, (bytes, bytearray)) else str(pid).encode("ascii", "replace"))[:16]
