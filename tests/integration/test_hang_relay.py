"""A stopped relay fails the bus instead of blocking its clients: writes, the close, the stop.

Both relays (protocols.can_hub and python-can-remote's server) are started by
`RemoteServer` and stopped with SIGSTOP, as a debugger or a job-control stop does. A
client then fills the socket buffers (the relay reads nothing), so a write must raise
`can.CanOperationError` once `send_timeout_s` passes without progress; the close must
return although the relay never answers the closing handshake (python-can-remote's own
`RemoteBus.shutdown` waits for that answer for ever); `RemoteServer.problem()` names the
stopped relay and `stop()` ends it. Each wait is bounded by the test's timeout, so a
regression fails instead of hanging.
"""

import contextlib
import os
import signal
import time

import can
import pytest

from protocols.transport import FastRemoteBus, RemoteServer, parse_spec

pytestmark = [pytest.mark.bus, pytest.mark.timeout(120)]


@pytest.mark.parametrize("impl", ["hub", "can_remote"])
def test_stopped_relay_fails_writes_and_the_close_returns(impl):
    server = RemoteServer(impl=impl).start()
    bus = None
    try:
        url = parse_spec(server.spec)["channel"]
        bus = FastRemoteBus(url, send_timeout_s=0.5, close_timeout_s=0.5)
        assert server.problem() is None
        os.kill(server.proc.pid, signal.SIGSTOP)
        deadline = time.monotonic() + 10
        while server.problem() is None and time.monotonic() < deadline:   # the stop is asynchronous
            time.sleep(0.01)
        assert "stopped" in (server.problem() or "")
        frame = can.Message(arbitration_id=0x123, data=bytes(8), is_extended_id=False)
        with pytest.raises(can.CanOperationError, match="took no data"):
            for _ in range(2_000_000):   # ~50 MB of frames: far more than loopback socket buffers hold
                bus.send_batch([frame] * 64)
        bus.shutdown()
        bus = None
        pid = server.proc.pid
        server.stop()
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    finally:
        if bus is not None:
            bus.shutdown()
        if server.proc is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(server.proc.pid, signal.SIGCONT)
            server.stop()


def test_unanswered_open_times_out():
    """A listening socket that never answers the websocket handshake (a stopped relay at
    start-up) fails the open after open_timeout_s instead of waiting for ever."""
    import socket
    with socket.create_server(("127.0.0.1", 0)) as listener:
        port = listener.getsockname()[1]
        with pytest.raises(can.CanOperationError, match="did not answer"):
            FastRemoteBus(f"ws://127.0.0.1:{port}/", open_timeout_s=0.5)
