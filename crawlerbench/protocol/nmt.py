"""NMT (CiA 301): node states as the heartbeat byte reports them, and NMT commands."""

from __future__ import annotations

NMT_INITIALISING = 0x00
NMT_STOPPED = 0x04
NMT_OPERATIONAL = 0x05
NMT_PRE_OPERATIONAL = 0x7F
NMT_STATE_NAMES = {0x00: "BOOTUP", 0x04: "STOPPED", 0x05: "OPERATIONAL", 0x7F: "PRE-OPERATIONAL"}
NMT_START, NMT_STOP, NMT_ENTER_PRE_OPERATIONAL = 0x01, 0x02, 0x80
NMT_RESET_NODE, NMT_RESET_COMMUNICATION = 0x81, 0x82
NMT_COMMAND_STATE = {NMT_START: NMT_OPERATIONAL, NMT_STOP: NMT_STOPPED, NMT_ENTER_PRE_OPERATIONAL: NMT_PRE_OPERATIONAL}


def nmt_command_for(node_id: int, data: bytes) -> int | None:
    """The command of an NMT frame if it addresses ``node_id`` (or all nodes), else None."""
    if len(data) < 2 or data[1] not in (0, node_id):
        return None
    return data[0]
