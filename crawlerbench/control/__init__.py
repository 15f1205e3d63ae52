"""Pure controllers: measurements in, torques out (open-loop, PID, slip)."""

from .base import Controller, ControlOutput, Measurement, TorqueLimiter, driven_mask
from .open_loop import OpenLoop

__all__ = ["ControlOutput", "Controller", "Measurement", "OpenLoop", "TorqueLimiter", "driven_mask"]
