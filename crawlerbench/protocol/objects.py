"""EPOS4 object dictionary indices and values the bench reads, writes and maps (master and simulator).

Indices follow maxon's EPOS4 firmware documentation and CiA 301/402 (see docs/can.md). Keeping them
in one place means the simulated drive serves exactly what the master reads and maps.
"""

from __future__ import annotations

# CiA 301 communication objects
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
ERROR_HISTORY = 0x1003
CONSUMER_HEARTBEAT = 0x1016  # subs 1..2: bits 23..16 producer node id, 15..0 timeout ms
PRODUCER_HEARTBEAT = 0x1017  # ms
IDENTITY = 0x1018  # :01 vendor, :02 product, :03 revision, :04 serial
ERROR_BEHAVIOUR = 0x1029  # :01 communication error: 0 pre-operational (maxon default), 1 no change, 2 stopped
RPDO_COMM = 0x1400  # + n (0..3)
RPDO_MAP = 0x1600
TPDO_COMM = 0x1800
TPDO_MAP = 0x1A00

# maxon manufacturer objects
AXIS_CONFIG = 0x3000  # :04 miscellaneous (bit 0: polarity), :05 main sensor resolution, increments per revolution
AXIS_CONFIG_MISC = 4
AXIS_CONFIG_RESOLUTION = 5
MOTOR_DATA = 0x3001  # :01 nominal current mA, :02 output current limit mA, :05 torque constant uNm/A
SIM_MARKER = 0x5FFF  # simulator only: VISIBLE_STRING "crawlerbench-sim"; absent on real drives

# CiA 402 drive objects
ABORT_CONNECTION_OPTION = 0x6007  # 3 = quick stop on lost heartbeat
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION = 0x605A  # 6 (maxon default): ramp on 0x6085, stay in quick stop active
MODES_OF_OPERATION = 0x6060
MODES_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064  # increments
VELOCITY_ACTUAL = 0x606C  # velocity units (rpm by default)
PROFILE_DECELERATION = 0x6084  # rpm/s: the slow-down ramp of 0x605A = 1, 5
QUICK_STOP_DECELERATION = 0x6085  # rpm/s: the quick-stop ramp of 0x605A = 2, 6
TARGET_TORQUE = 0x6071  # per mille of 0x6076
MOTOR_RATED_TORQUE = 0x6076  # uNm
TORQUE_ACTUAL = 0x6077  # per mille of 0x6076
MAX_TORQUE = 0x6072  # per mille of 0x6076; absent on the EPOS4 (0x3001:02 limits the current instead)
MAX_MOTOR_SPEED = 0x6080  # rpm, also limits CST/CSV
SI_UNIT_VELOCITY = 0x60A9  # 0x00B44700 = rpm
INTERPOLATION_PERIOD = 0x60C2  # :01 value (ms), :02 index (-3)
SUPPORTED_DRIVE_MODES = 0x6502

MODE_CST = 10
DEVICE_TYPE_CIA402_SERVO = 0x00020192
VENDOR_MAXON = 0x000000FB
VELOCITY_UNIT_RPM = 0x00B44700
TORQUE_LIMIT_PERMILLE = 2000
