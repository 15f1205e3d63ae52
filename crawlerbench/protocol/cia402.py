"""CiA 402 words and masks: controlword commands, statusword bits and how a statusword names a state.

Both sides use these: the master's state machine (devices/cia402.py) decodes statuswords with them,
the simulated drive's (sim/cia402.py) builds its statuswords from them, so the two state machines
check each other against one table.
"""

from __future__ import annotations

# controlword commands (CiA 402 "device control commands"); fault reset acts on bit 7's rising edge
CW_DISABLE_VOLTAGE = 0x00
CW_QUICK_STOP = 0x02
CW_SHUTDOWN = 0x06
CW_SWITCH_ON = 0x07
CW_ENABLE_OPERATION = 0x0F
CW_FAULT_RESET = 0x80

# statusword bits
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP = 1 << 5  # set while quick stop is NOT active
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_TARGET_FOLLOWED = 1 << 12  # CSx modes: "drive follows the command value"

# state name -> (mask, value) of the statusword; names as canopen.BaseNode402 uses them
STATE_MASKS: dict[str, tuple[int, int]] = {
    "NOT READY TO SWITCH ON": (0x4F, 0x00),
    "SWITCH ON DISABLED": (0x4F, 0x40),
    "READY TO SWITCH ON": (0x6F, 0x21),
    "SWITCHED ON": (0x6F, 0x23),
    "OPERATION ENABLED": (0x6F, 0x27),
    "QUICK STOP ACTIVE": (0x6F, 0x07),
    "FAULT REACTION ACTIVE": (0x4F, 0x0F),
    "FAULT": (0x4F, 0x08),
}

CYCLIC_SYNC_MODES = (8, 9, 10)  # CSP, CSV, CST


def state_name(statusword: int) -> str | None:
    """The CiA 402 state a statusword reports, or None for an undefined bit pattern."""
    for name, (mask, value) in STATE_MASKS.items():
        if statusword & mask == value:
            return name
    return None
