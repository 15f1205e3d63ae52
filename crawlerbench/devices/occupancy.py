"""Before impersonating devices, make sure nobody else already answers at their node IDs.

Two devices at one node ID corrupt each other's SDO and PDO traffic; on a real bus that could mean a
simulated drive answering for a real one. One SDO upload of 0x1000 per node, all sent at once, and a
short listen: any response (data or abort) means the node is taken.
"""

from __future__ import annotations

import time

import can

from ..protocol import cobid
from ..protocol.sdo import UPLOAD_DEVICE_TYPE


def nodes_answering(bus: can.BusABC, node_ids: list[int], timeout_s: float = 0.2) -> list[int]:
    """Node IDs among ``node_ids`` that answer an SDO request within ``timeout_s`` (sorted)."""
    for node_id in node_ids:
        bus.send(can.Message(arbitration_id=cobid.COB_SDO_RX + node_id, data=UPLOAD_DEVICE_TYPE, is_extended_id=False))
    wanted = {cobid.COB_SDO_TX + n: n for n in node_ids}
    found: set[int] = set()
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0 and len(found) < len(node_ids):
        msg = bus.recv(timeout=left)
        if msg is not None and msg.arbitration_id in wanted:
            found.add(wanted[msg.arbitration_id])
    return sorted(found)
