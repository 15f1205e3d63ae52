"""sim layer: simulated devices on the wire (EPOS4 + IMU impersonation) wrapping model/, the plant's clock
(real time / lock-step), fault injection. See docs/simulator.md."""

from .cia402 import State
from .epos4 import DriveStatus, SimulatedEpos4
from .faults import FaultGate, FaultSchedule, parse_fault_option
from .imu import SimulatedImu
from .plant import PlantStatus, SimulatedPlant, SyncRow, TraceRow

__all__ = [
    "DriveStatus",
    "FaultGate",
    "FaultSchedule",
    "PlantStatus",
    "SimulatedEpos4",
    "SimulatedImu",
    "SimulatedPlant",
    "State",
    "SyncRow",
    "TraceRow",
    "parse_fault_option",
]
