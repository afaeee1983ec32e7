"""The wire contract between plant, bench and flight software: CAN database and codec
(``can_codec``, ``cubesat.dbc``), default traffic (``traffic``), transports
(``transport``), the lockstep handshake (``lockstep``), the MAVLink dialect and
link (``mavlink/``, ``mavlink_link``) and reference peers (``loopback``).
Imports nothing else from the project; see docs/interface.md.
"""
