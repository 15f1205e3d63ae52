"""The controller contract: measurements in, one torque per wheel out. No I/O, no clock.

Every array carries a leading batch axis B (one row per simulated crawler; B = 1 on the bench), so
the same controller code runs on the robot and in a vectorised parameter sweep. Wheels are always
indexed 0, 1, 2 for drivetrains 1, 2, 3; undriven wheels get zero torque.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class Measurement:
    """What the controller may use, in SI units at the wheel shaft.

    crawler_rate_rad_s / crawler_angle_rad: (B,), from the IMU. wheel_speed_rad_s / torque_nm:
    (B, 3), from the drives (encoder speed through the gears; measured torque).
    """

    t_s: float
    crawler_rate_rad_s: np.ndarray
    crawler_angle_rad: np.ndarray
    wheel_speed_rad_s: np.ndarray
    torque_nm: np.ndarray


@dataclass
class ControlOutput:
    """torque_nm (B, 3) after the limiter; slip (B, 3) the controller's smooth slip estimate
    (NaN where it does not estimate slip); supervisor_on (B, 3) whether the slip controller owns the
    wheel; fault (B,) set when the limiter had to replace a non-finite torque."""

    torque_nm: np.ndarray
    slip: np.ndarray
    supervisor_on: np.ndarray
    fault: np.ndarray


class Controller(Protocol):
    name: str

    def reset(self, batch: int = 1) -> None: ...

    def update(self, m: Measurement, dt_s: float) -> ControlOutput: ...


class TorqueLimiter:
    """The one place every controller output passes through.

    Clamps to +-limit, zeroes undriven wheels, and turns NaN/inf into zero torque with a fault flag:
    a NaN must never reach a drive.
    """

    def __init__(self, limit_nm: float, driven: np.ndarray):
        if not (np.isfinite(limit_nm) and limit_nm > 0):
            raise ValueError(f"torque limit must be a positive finite number of Nm, got {limit_nm!r}")
        self.limit_nm = float(limit_nm)
        self.driven = np.asarray(driven, dtype=bool).reshape(3)

    def apply(self, torque_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, 3) or (3,) torques -> (limited torques, fault per row); control/kernels.limit_row."""
        from . import kernels

        t = np.asarray(torque_nm, dtype=float)
        raw = np.ascontiguousarray(t.reshape(-1, 3))
        out, fault = np.empty_like(raw), np.empty(raw.shape[0], dtype=bool)
        kernels.limit_batch(self.limit_nm, self.drive_vector, raw, out, fault)
        return out.reshape(t.shape), (fault.reshape(t.shape[:-1]) if t.ndim > 1 else fault[0])

    @property
    def drive_vector(self) -> np.ndarray:
        """The driven mask as 1.0 / 0.0, the kernels' form."""
        return self.driven.astype(float)


def as_rows(x: object, shape: tuple[int, ...]) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of ``shape`` for the kernels: itself when it already is one."""
    if type(x) is np.ndarray and x.shape == shape and x.dtype == np.float64 and x.flags.c_contiguous:
        return x
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), shape))


def driven_mask(driven: list[int]) -> np.ndarray:
    """Drivetrain numbers (1..3) to a boolean wheel mask of shape (3,)."""
    mask = np.zeros(3, dtype=bool)
    for d in driven:
        mask[d - 1] = True
    return mask
