"""EPOS4 object dictionary entries and the PDO plan the bench uses, shared by master and simulator.

Indices follow maxon's EPOS4 firmware documentation and CiA 301/402 (see docs/can.md). Keeping them
in one place means the simulated drive serves exactly what the master reads and maps.
"""

from __future__ import annotations

from dataclasses import dataclass

# CiA 301 communication objects
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
ERROR_HISTORY = 0x1003
CONSUMER_HEARTBEAT = 0x1016  # subs 1..2: bits 23..16 producer node id, 15..0 timeout ms
PRODUCER_HEARTBEAT = 0x1017  # ms
IDENTITY = 0x1018  # :01 vendor, :02 product, :03 revision, :04 serial
RPDO_COMM = 0x1400  # + n (0..3)
RPDO_MAP = 0x1600
TPDO_COMM = 0x1800
TPDO_MAP = 0x1A00

# maxon manufacturer objects
AXIS_CONFIG = 0x3000  # :05 main sensor resolution, increments per motor revolution
MOTOR_DATA = 0x3001  # :01 nominal current mA, :02 output current limit mA, :05 torque constant uNm/A
SIM_MARKER = 0x5FFF  # simulator only: VISIBLE_STRING "crawlerbench-sim"; absent on real drives

# CiA 402 drive objects
ABORT_CONNECTION_OPTION = 0x6007  # 3 = quick stop on lost heartbeat
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064  # increments
VELOCITY_ACTUAL = 0x606C  # velocity units (rpm by default)
TARGET_TORQUE = 0x6071  # per mille of 0x6076
MOTOR_RATED_TORQUE = 0x6076  # uNm
TORQUE_ACTUAL = 0x6077  # per mille of 0x6076
SI_UNIT_VELOCITY = 0x60A9  # 0x00B44700 = rpm
INTERPOLATION_PERIOD = 0x60C2  # :01 value (ms), :02 index (-3)
SUPPORTED_DRIVE_MODES = 0x6502

MODE_CST = 10
DEVICE_TYPE_CIA402_SERVO = 0x00020192
VENDOR_MAXON = 0x000000FB
VELOCITY_UNIT_RPM = 0x00B44700
TORQUE_LIMIT_PERMILLE = 2000

# COB-ID bases of the predefined connection set
COB_SYNC = 0x080
COB_EMCY = 0x080
COB_TPDO = (0x180, 0x280, 0x380, 0x480)
COB_RPDO = (0x200, 0x300, 0x400, 0x500)
COB_SDO_TX = 0x580
COB_SDO_RX = 0x600
COB_HEARTBEAT = 0x700
COB_NMT = 0x000

# NMT (CiA 301): a node's state as its heartbeat byte reports it (0 = the boot-up message), and the
# commands of an NMT frame (command, node ID or 0 for all) with the state each one sets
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
