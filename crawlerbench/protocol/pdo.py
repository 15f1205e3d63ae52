"""The bench's PDO plan for cyclic synchronous torque, and the struct formats derived from it."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from .objects import (
    CONTROLWORD,
    MODES_DISPLAY,
    MODES_OF_OPERATION,
    POSITION_ACTUAL,
    STATUSWORD,
    TARGET_TORQUE,
    TORQUE_ACTUAL,
    VELOCITY_ACTUAL,
)


@dataclass(frozen=True)
class MappedObject:
    index: int
    subindex: int
    bits: int

    @property
    def mapping_entry(self) -> int:
        """The 32-bit value written to a PDO mapping sub-entry: index | sub | bit length."""
        return (self.index << 16) | (self.subindex << 8) | self.bits


# The bench's PDO plan for cyclic synchronous torque (5 + 5 + 8 bytes per drive and cycle).
RPDO1 = (MappedObject(CONTROLWORD, 0, 16), MappedObject(TARGET_TORQUE, 0, 16), MappedObject(MODES_OF_OPERATION, 0, 8))
TPDO1 = (MappedObject(STATUSWORD, 0, 16), MappedObject(MODES_DISPLAY, 0, 8), MappedObject(TORQUE_ACTUAL, 0, 16))
TPDO2 = (MappedObject(POSITION_ACTUAL, 0, 32), MappedObject(VELOCITY_ACTUAL, 0, 32))
TRANSMISSION_SYNC_EVERY = 1

_FORMAT_OF_BITS = {8: "b", 16: "h", 32: "i"}
_UNSIGNED = {CONTROLWORD, STATUSWORD}


def pdo_struct(entries: tuple[MappedObject, ...]) -> struct.Struct:
    """Little-endian struct of a PDO's mapped objects, in mapping order (unsigned where CiA 402 says so)."""
    codes = []
    for e in entries:
        code = _FORMAT_OF_BITS[e.bits]
        codes.append(code.upper() if e.index in _UNSIGNED else code)
    return struct.Struct("<" + "".join(codes))


def pdo_bytes(entries: tuple[MappedObject, ...]) -> int:
    """A PDO's DLC: the mapped objects' bits in whole bytes."""
    return sum(e.bits for e in entries) // 8


RPDO1_STRUCT = pdo_struct(RPDO1)  # controlword, target torque per mille, modes of operation
TPDO1_STRUCT = pdo_struct(TPDO1)  # statusword, modes display, torque actual per mille
TPDO2_STRUCT = pdo_struct(TPDO2)  # position actual inc, velocity actual rpm
