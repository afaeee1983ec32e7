"""Opening a MAVLink connection: URLs, the project dialect, the local bind address.

It owns the default ground-station URL and local address (127.0.0.1: nothing
leaves the machine unless a scenario asks), the check of a pymavlink connection
string (``parse_mavlink_url``, an error naming the fix), and ``open_mavlink``: a
pymavlink connection speaking the project dialect (``protocols/mavlink/cubesat.py``,
generated from ``cubesat.xml``) in MAVLink 2, its outgoing UDP socket bound to the
address asked for before anything is sent.
"""
from __future__ import annotations

from dataclasses import dataclass

from pymavlink import mavutil

from protocols.mavlink import cubesat as mavlink

DEFAULT_URL = "udpout:127.0.0.1:14550"   # like PX4 SITL's telemetry to a ground station
DEFAULT_BIND = "127.0.0.1"               # nothing leaves the machine unless a scenario asks


SCHEMES = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout", "udpbcast": "udpbcast",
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
    schemes = SCHEMES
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
    parsed = parse_mavlink_url(url) if url.partition(":")[0] in SCHEMES else None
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
