"""The lockstep contract on the relay the bench uses where no SocketCAN exists.

Three clients on python-can-remote's server and on protocols.can_hub (the fixture of
test_bus_remote.py): the plant's end, the flight software's end (a thread answering
each tick with one WHEEL_TORQUE_CMD_0), and a third node.  Reference: the relay gives
each client its own virtual bus with receive_own_messages=False (measured in
test_bus_remote.py::test_remote_client_does_not_receive_its_own_frames), so a frame on
a node's own ids reaching it is someone else's: a violation.  Expected counts are the
third node's frames, one by one.
"""
import threading
import time

import pytest

from protocols.can_codec import CanCodec
from protocols.lockstep import LockstepClient, LockstepServer
from protocols.transport import FramePipe, open_bus
from test_bus_remote import remote_server  # noqa: F401 - the relay fixture (both implementations)

pytestmark = pytest.mark.bus
CODEC = CanCodec()
TICK_US = 100_000


def test_foreign_node_on_the_relay_is_counted_at_both_ends(remote_server):  # noqa: F811
    buses = [open_bus(remote_server.spec) for _ in range(3)]
    plant_bus, fsw_bus, other = buses
    stop = threading.Event()

    def answer(ti):
        return [CODEC.encode("WHEEL_TORQUE_CMD_0", {"torque_0": 5, "torque_1": 0, "torque_2": 0,
                                                    "tick_mod": ti.tick_mod % 256, "enable_mask": 7})]
    client = LockstepClient(FramePipe(fsw_bus, CODEC.ids_sent_by("FSW")), CODEC, answer)
    th = threading.Thread(target=lambda: [client.poll(0.01) for _ in iter(stop.is_set, True)], daemon=True)
    server = LockstepServer(FramePipe(plant_bus, CODEC.ids_sent_by("PLANT")), CODEC, tick_us=TICK_US,
                            timeout_s=2.0, max_retries=3)
    th.start()
    try:
        time.sleep(0.2)
        results = [server.step(k, k * TICK_US) for k in range(30)]
        assert all(r.acked for r in results)
        assert server.stats["contract_violations"] == 0 and client.stats["contract_violations"] == 0
        # the third node: a wheel speed command for no tick, a TICK_ACK for no tick, a MAG sample
        other.send(CODEC.encode("WHEEL_SPEED_CMD_0", {"speed_0": 12000, "speed_1": 0, "speed_2": 0,
                                                      "tick_mod": 200, "enable_mask": 7}))
        other.send(CODEC.encode("TICK_ACK", {"t_us": 987_654_321, "fsw_mode": 0, "degraded": 0, "n_cmds": 0}))
        other.send(CODEC.encode("MAG", {"bx": 5000, "by": 0, "bz": 0, "epoch_mod": 30, "seq": 0, "valid": 1,
                                        "saturated": 0, "fault": 0}))
        time.sleep(0.5)
        results = [server.step(k, k * TICK_US) for k in range(30, 40)]
        assert all(r.acked and "WHEEL_SPEED_CMD_0" not in r.commands for r in results)
        time.sleep(0.2)
    finally:
        stop.set()
        th.join(5)
        for b in buses:
            b.shutdown()
    s, c = server.stats, client.stats
    assert s["commands_outside_tick"] == 1 and s["acks_unsolicited"] == 1 and s["own_id_frames"] == 1
    assert s["contract_violations"] == 3
    assert c["own_id_frames"] == 2 and c["contract_violations"] == 2     # the command and the ACK
    assert s["acked"] == c["ticks"] == 40
