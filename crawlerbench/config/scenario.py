"""Schema of a trial scenario: surface, clamping, member orientation, timing and schedules.

A scenario says what the crawler meets, not how it is built (that is the profile) nor how it is
controlled (that is ``--ctrl``). Schedules are piecewise constant: each entry holds from its
``at`` (seconds, or radians of crawler angle when ``by: angle``) until the next entry.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from .common import NonNegativeFloat, PositiveFloat, Strict

SurfaceCase = Literal["NOM", "S1", "S2", "other"]


class SurfacePoint(Strict):
    at: float
    xi: PositiveFloat | tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        description="surface scale: one value for all wheels or one per wheel (1, 2, 3)"
    )


class Surface(Strict):
    by: Literal["time", "angle"] = "time"
    schedule: list[SurfacePoint] = Field(min_length=1)
    source: str = ""

    @model_validator(mode="after")
    def _sorted(self) -> Surface:
        ats = [p.at for p in self.schedule]
        if ats != sorted(ats):
            raise ValueError("schedule entries in increasing 'at'")
        return self


class TorquePoint(Strict):
    at_s: NonNegativeFloat
    torque_nm: float


class TractionPoint(Strict):
    at_s: NonNegativeFloat
    force_n: float


FaultKind = Literal[
    "drop-node", "drop-frames", "delay-frames", "corrupt-frames", "emcy", "drive-fault", "imu-silence", "imu-stuck",
    "bus-off",
]
FAULT_KINDS: tuple[str, ...] = (
    "drop-node", "drop-frames", "delay-frames", "corrupt-frames", "emcy", "drive-fault", "imu-silence", "imu-stuck",
    "bus-off",
)
ONE_SHOT_FAULTS: tuple[str, ...] = ("emcy", "drive-fault")  # events, not conditions: no 'until'
NODE_FAULTS: tuple[str, ...] = ("drop-node", "emcy", "drive-fault")  # need 'node'


class Fault(Strict):
    """One injected fault of the simulated plant (sim/faults.py): from ``at`` until ``until`` (seconds of
    scenario time, or radians of crawler angle when ``by: angle``); one-shot kinds fire once at ``at``."""

    kind: FaultKind
    by: Literal["time", "angle"] = "time"
    at: float
    until: float | None = None
    node: int | None = Field(default=None, ge=1, le=127, description="CANopen node ID (frame faults: all if unset)")
    share: float = Field(default=1.0, gt=0.0, le=1.0, description="fraction of frames dropped/delayed/corrupted")
    delay_ms: NonNegativeFloat = 0.0
    code: int | None = Field(default=None, ge=0, le=0xFFFF, description="EMCY / drive-fault error code")
    source: str = ""

    @model_validator(mode="after")
    def _consistent(self) -> Fault:
        if self.kind in NODE_FAULTS and self.node is None:
            raise ValueError(f"a 'node' for fault kind {self.kind}")
        if self.kind in ONE_SHOT_FAULTS and self.until is not None:
            raise ValueError(f"no 'until' for the one-shot fault kind {self.kind}")
        if self.kind == "delay-frames" and not self.delay_ms > 0:
            raise ValueError("a 'delay_ms' > 0 for fault kind delay-frames")
        if self.until is not None and self.by == "time" and not self.until > self.at:
            raise ValueError("'until' after 'at'")
        if self.until is not None and self.until == self.at:
            raise ValueError("'until' different from 'at'")
        return self


class Scenario(Strict):
    schema_version: Literal[1]
    name: str
    description: str = ""
    surface_case: SurfaceCase = "other"
    duration_s: PositiveFloat
    start_angle_rad: float = -1.1
    reference_rad_s: float = 0.05
    member_elevation_rad: float = Field(
        default=0.0,
        ge=0.0,
        le=math.pi / 2,
        description="0 = horizontal member (full gravity in the clamp plane), pi/2 = vertical",
    )
    clamping_force_scale: PositiveFloat = 1.0
    surface: Surface
    torque_schedule: list[TorquePoint] | None = Field(
        default=None, description="open-loop torque per driven wheel over time (overrides the setup's)"
    )
    traction_schedule: list[TractionPoint] | None = Field(
        default=None, description="imposed traction per wheel over time (observer test, Fig. 14)"
    )
    faults: list[Fault] = Field(default=[], description="faults injected by the simulated plant (sim/faults.py)")
    source: str = ""
