"""COB-IDs of CiA 301's predefined connection set (11-bit identifiers), shared by master and simulator."""

from __future__ import annotations

COB_SYNC = 0x080
COB_EMCY = 0x080
COB_TPDO = (0x180, 0x280, 0x380, 0x480)
COB_RPDO = (0x200, 0x300, 0x400, 0x500)
COB_SDO_TX = 0x580
COB_SDO_RX = 0x600
COB_HEARTBEAT = 0x700
COB_NMT = 0x000


def tpdo(n: int, node_id: int) -> int:
    """COB-ID of TPDO ``n`` (1..4) of ``node_id``."""
    return COB_TPDO[n - 1] + node_id


def rpdo(n: int, node_id: int) -> int:
    """COB-ID of RPDO ``n`` (1..4) of ``node_id``."""
    return COB_RPDO[n - 1] + node_id


def emcy(node_id: int) -> int:
    return COB_EMCY + node_id


def sdo_request(node_id: int) -> int:
    """Client → server (master → node)."""
    return COB_SDO_RX + node_id


def sdo_response(node_id: int) -> int:
    """Server → client (node → master)."""
    return COB_SDO_TX + node_id


def heartbeat(node_id: int) -> int:
    return COB_HEARTBEAT + node_id
