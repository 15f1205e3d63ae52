"""Pure controllers: measurements in, torques out (open-loop, PID, slip)."""

from .base import ControlOutput, Controller, Measurement, TorqueLimiter, driven_mask
from .open_loop import OpenLoop

__all__ = ["ControlOutput", "Controller", "Measurement", "OpenLoop", "TorqueLimiter", "driven_mask"]
