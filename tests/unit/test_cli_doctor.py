"""`cubesat-bench doctor`'s advice follows what it found: `make vcan` only on a kernel with CAN.

Reference: DESIGN.md, "The bus (CAN)" and "Measured on this kind of machine": `make vcan`
adds vcan0 with the kernel's vcan module, which a kernel without SocketCAN does not
have; there the bus between processes is python-can-remote on loopback, or python-can's
udp_multicast inside a private network namespace with multicast on its loopback.
"""

from __future__ import annotations

import socket as real_socket
import types

from bench import cli
from bench.cli import runcmd


def _fake_socket(*, af_can: bool, opens: bool):
    def open_socket(*args):
        if not opens:
            raise OSError(97, "Address family not supported by protocol")
        return types.SimpleNamespace(close=lambda: None)
    ns = types.SimpleNamespace(socket=open_socket, SOCK_RAW=3, CAN_RAW=1)
    if af_can:
        ns.AF_CAN = 29
    return ns


def test_no_kernel_can_gets_transports_that_need_none():
    for fake in (_fake_socket(af_can=False, opens=False), _fake_socket(af_can=True, opens=False)):
        text = "\n".join(runcmd._without_vcan_advice(fake))
        assert "`make vcan` cannot help" in text
        assert "python-can-remote" in text
        assert "unshare -rn" in text and "--transport udp_multicast:239." in text
        assert "make vcan` creates" not in text


def test_kernel_with_can_but_no_vcan0_gets_make_vcan():
    text = "\n".join(runcmd._without_vcan_advice(_fake_socket(af_can=True, opens=True)))
    assert "`make vcan` creates vcan0" in text and "cannot help" not in text


def test_doctor_here_advises_by_this_kernel(capsys):
    """On this machine, whichever kernel it has: never `make vcan` where AF_CAN cannot open."""
    assert cli.main(["doctor"]) == 0
    text = capsys.readouterr().out
    if not runcmd._kernel_has_can(real_socket):
        assert "this kernel has no CAN support" in text or "no socket.AF_CAN" in text
        assert "`make vcan` cannot help" in text and "make vcan` creates" not in text
