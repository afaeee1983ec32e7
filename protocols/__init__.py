"""The wire contract between plant, bench and flight software: CAN database and codec
(``can_codec``, ``cubesat.dbc``, with ``can_packer``, ``can_groups``, ``can_fd``),
default traffic (``traffic``), transports (``transport``, ``can_hub``), the lockstep
handshake (``lockstep``, with ``lockstep_contract``, ``lockstep_server``,
``lockstep_client``, ``lockstep_direct``, ``lossy_bus``), the MAVLink dialect and
link (``mavlink/``, ``mavlink_link``, with ``mavlink_connection``,
``mavlink_signing``, ``mavlink_tlog``, ``mavlink_telemetry``, ``mavlink_params``,
``mavlink_commands``) and reference peers (``loopback``).
Imports nothing else from the project; see docs/interface.md and docs/architecture.md.
"""
