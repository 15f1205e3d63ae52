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
    source: str = ""
