"""The link registry of bench.run.links and the transport table of protocols.transport:
a link or a bus is chosen by name, as python-can chooses its interfaces
(can.interfaces.BACKENDS, the `can.interface` entry points); references: python-can's
`can.Bus(interface=...)` and python-can-remote's `remote` registration."""

import can
import pytest

from bench.run import links
from protocols import transport
from protocols.remote_bus import FastRemoteBus


def test_links_are_registered_by_kind_with_the_same_interface():
    assert links.LINKS == {"direct": links.DirectPlantLink, "bus": links.BusLink}
    for cls in links.LINKS.values():
        for name in ("exchange", "check_peer", "close", "stats"):
            assert hasattr(cls, name), (cls.__name__, name)
    with pytest.raises(ValueError, match="link kind 'udp': expected one of bus, direct"):
        links.open_link("udp")


def test_remote_is_the_projects_backend_and_others_are_python_cans():
    assert transport.BUS_BACKENDS["remote"] is FastRemoteBus
    assert transport.FastRemoteBus is FastRemoteBus        # still importable where it was
    bus = transport.open_bus("virtual:registry_test")
    try:
        assert type(bus).__name__ == "VirtualBus"
    finally:
        bus.shutdown()


def test_a_registered_backend_opens_by_configuration(monkeypatch):
    opened = []

    class LoopBus(can.BusABC):
        def __init__(self, channel, **config):
            opened.append((channel, config))
            super().__init__(channel=channel)

        def send(self, msg, timeout=None):
            pass

        def _recv_internal(self, timeout):
            return None, False

    monkeypatch.setitem(transport.BUS_BACKENDS, "loop", LoopBus)
    bus = transport.open_bus({"interface": "loop", "channel": "x", "bitrate": 500_000})
    try:
        assert isinstance(bus, LoopBus) and opened == [("x", {"bitrate": 500_000})]
    finally:
        bus.shutdown()
    with pytest.raises(ValueError, match="lower-case name"):
        transport.register_transport("Loop", LoopBus)
