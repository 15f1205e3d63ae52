"""Before impersonating devices, make sure nobody else already answers at their node IDs.

Two devices at one node ID corrupt each other's SDO and PDO traffic; on a real bus that could mean a
simulated drive answering for a real one. One SDO upload of 0x1000 per node, all sent at once, and a
short listen: any response (data or abort) means the node is taken. The requests are paced and
retried on a full transmit queue like the probe's (``bus/pacing.py``).
"""

from __future__ import annotations

import time

import can

from ..bus.pacing import send_paced
from ..protocol import cobid
from ..protocol.sdo import UPLOAD_DEVICE_TYPE


def nodes_answering(
    bus: can.BusABC, node_ids: list[int], timeout_s: float = 0.2, bitrate: int | None = None
) -> list[int]:
    """Node IDs among ``node_ids`` that answer an SDO request within ``timeout_s`` (sorted).

    Raises ``BusSendError`` (one line) when the bus refuses the requests."""
    def send(node_id: int):
        msg = can.Message(arbitration_id=cobid.COB_SDO_RX + node_id, data=UPLOAD_DEVICE_TYPE, is_extended_id=False)
        return lambda: bus.send(msg)
    send_paced(((f"SDO request to node {n}", send(n)) for n in node_ids), bitrate)
    wanted = {cobid.COB_SDO_TX + n: n for n in node_ids}
    found: set[int] = set()
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0 and len(found) < len(node_ids):
        msg = bus.recv(timeout=left)
        if msg is not None and msg.arbitration_id in wanted:
            found.add(wanted[msg.arbitration_id])
    return sorted(found)
