"""Pure controllers: measurements in, torques out (open-loop, PID, slip)."""

from .base import Controller, ControlOutput, Measurement, TorqueLimiter, driven_mask
from .observer import DisturbanceObserver
from .open_loop import OpenLoop
from .pid import Pid, PidController
from .slip import NominalModel, SlipController, SlipLawParams, Supervisor

__all__ = [
    "ControlOutput",
    "Controller",
    "DisturbanceObserver",
    "Measurement",
    "NominalModel",
    "OpenLoop",
    "Pid",
    "PidController",
    "SlipController",
    "SlipLawParams",
    "Supervisor",
    "TorqueLimiter",
    "driven_mask",
]
