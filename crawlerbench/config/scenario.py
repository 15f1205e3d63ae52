"""Schema of a trial scenario: surface, clamping, member orientation, timing and schedules.

A scenario says what the crawler meets, not how it is built (that is the profile) nor how it is
controlled (that is ``--ctrl``). Schedules are piecewise constant: each entry holds from its
``at`` (seconds, or radians of crawler angle when ``by: angle``) until the next entry.
"""

from __future__ import annotations

import math
import string
from collections.abc import Sequence
from typing import Literal

from pydantic import Field, field_validator, model_validator

from .common import NonNegativeFloat, PositiveFloat, Source, Strict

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


# --- operator steps and pass/fail limits (scripted trials and campaigns, docs/campaigns.md) ---

StepKind = Literal["confirm", "value", "yes-no", "note"]
# what a step's text / mechanical key may name as {placeholder}; filled in by trial/steps.py
STEP_PLACEHOLDERS: tuple[str, ...] = (
    "setup", "ctrl", "scenario", "driven", "start_angle_rad", "start_angle_deg", "duration_s", "reference_rad_s",
)
STEP_SETUPS: tuple[str, ...] = ("1wd", "2wd", "3wd")  # config/profile.py SETUP_NAMES (no import cycle)
STEP_CTRLS: tuple[str, ...] = ("open-loop", "pid", "slip")  # control/factory.py CONTROLLER_NAMES
# limit metric -> unit: the record's metrics (trial/metrics.py) plus loop timing and signal loss
LIMIT_METRICS: dict[str, str] = {
    "distance_rad": "rad", "mean_abs_slip": "-", "iae": "rad/s", "meaci": "Nm", "energy_j": "J",
    "energy_per_rad": "J/rad", "loop.lateness_p99_ms": "ms", "loop.lateness_max_ms": "ms", "loop.overruns": "-",
    "signals_lost": "-",
}


def held_value(points: Sequence[tuple[float, float]], t_s: float) -> float:
    """A time schedule's value at ``t_s``: (at_s, value) pairs sorted by ``at_s``, piecewise constant as
    every scenario schedule is, the first value before the first entry (1e-12 s guards float time)."""
    value = points[0][1]
    for at_s, v in points:
        if t_s + 1e-12 >= at_s:
            value = v
    return value


def _check_placeholders(text: str | None) -> str | None:
    if text is None:
        return text
    try:
        parts = [(f, spec, conv) for _, f, spec, conv in string.Formatter().parse(text) if f is not None]
    except ValueError as exc:
        raise ValueError(f"text with balanced {{placeholders}} ({exc})") from None
    if any(spec or conv for _, spec, conv in parts):
        raise ValueError("plain {placeholders} without format specs (values come pre-formatted)")
    names = [f for f, _, _ in parts]
    bad = [n for n in names if n not in STEP_PLACEHOLDERS]
    if bad:
        raise ValueError(f"placeholders among {{{'}, {'.join(STEP_PLACEHOLDERS)}}}, found {{{bad[0]}}}")
    return text


def _check_names(values: list[str] | None, allowed: tuple[str, ...], what: str) -> list[str] | None:
    for v in values or []:
        if v not in allowed:
            raise ValueError(f"{what} among {', '.join(allowed)}, found {v!r}")
    return values


class SetupsAndCtrls(Strict):
    """``setups`` / ``ctrls``: the step or limit applies only to these (to all when unset)."""

    setups: list[str] | None = Field(default=None, description="only for these setups (all if unset)")
    ctrls: list[str] | None = Field(default=None, description="only for these controllers (all if unset)")

    @field_validator("setups")
    @classmethod
    def _setups(cls, v: list[str] | None) -> list[str] | None:
        return _check_names(v, STEP_SETUPS, "setups")

    @field_validator("ctrls")
    @classmethod
    def _ctrls(cls, v: list[str] | None) -> list[str] | None:
        return _check_names(v, STEP_CTRLS, "controllers")


class OperatorStep(SetupsAndCtrls):
    """One instruction to the operator before or after a trial; its answer is stored in the record.

    ``mechanical`` names the mechanical state the step sets up (e.g. ``"motors: {driven}"``,
    ``"clamping: 60 %"``): a campaign asks such a step only when that state differs from the
    previous trial's. Steps without it (place the crawler, clear the member) are asked every trial.
    ``default`` is the answer taken with ``--no-input``.
    """

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]*$", description="key of the answer in the record")
    text: str = Field(min_length=1)
    kind: StepKind = "confirm"
    unit: str | None = Field(default=None, description="unit of a 'value' answer (bar, mm, degC, ...)")
    min: float | None = None
    max: float | None = None
    default: bool | float | str | None = None
    mechanical: str | None = None

    _text = field_validator("text", "mechanical")(_check_placeholders)

    @model_validator(mode="after")
    def _consistent(self) -> OperatorStep:
        if self.kind == "value":
            if not self.unit:
                raise ValueError(f"a 'unit' for the value step {self.id!r}")
            if self.min is not None and self.max is not None and not self.min <= self.max:
                raise ValueError(f"'min' <= 'max' in step {self.id!r}")
            if self.default is not None:
                if isinstance(self.default, bool) or not isinstance(self.default, int | float):
                    raise ValueError(f"a numeric 'default' for the value step {self.id!r}")
                if (self.min is not None and self.default < self.min) or (
                    self.max is not None and self.default > self.max
                ):
                    raise ValueError(f"a 'default' within [min, max] in step {self.id!r}")
        elif self.unit is not None or self.min is not None or self.max is not None:
            raise ValueError(f"'unit', 'min' and 'max' only on value steps (step {self.id!r} is {self.kind})")
        if self.kind in ("confirm", "yes-no") and self.default is not None and not isinstance(self.default, bool):
            raise ValueError(f"a true/false 'default' for the {self.kind} step {self.id!r}")
        if self.kind == "note" and self.default is not None and not isinstance(self.default, str):
            raise ValueError(f"a text 'default' for the note step {self.id!r}")
        return self


class Steps(Strict):
    before: list[OperatorStep] = Field(default=[], description="asked before the drives are brought up")
    after: list[OperatorStep] = Field(default=[], description="asked after the safe stop")

    @model_validator(mode="after")
    def _unique(self) -> Steps:
        ids = [s.id for s in (*self.before, *self.after)]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"unique step ids, found {dup[0]!r} twice")
        return self


class Limit(SetupsAndCtrls):
    """A pass/fail limit on one metric of the record; the verdict shows measured, limit and margin."""

    metric: str
    min: float | None = None
    max: float | None = None
    unit: str
    source: Source

    @field_validator("metric")
    @classmethod
    def _metric(cls, v: str) -> str:
        if v not in LIMIT_METRICS:
            raise ValueError(f"a metric among {', '.join(LIMIT_METRICS)}, found {v!r}")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> Limit:
        if self.min is None and self.max is None:
            raise ValueError(f"a 'min' and/or a 'max' for the limit on {self.metric}")
        if self.min is not None and self.max is not None and not self.min <= self.max:
            raise ValueError(f"'min' <= 'max' for the limit on {self.metric}")
        expected = LIMIT_METRICS.get(self.metric)
        if expected is not None and self.unit != expected:
            raise ValueError(f"unit {expected!r} for {self.metric}, found {self.unit!r}")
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
    steps: Steps = Field(default=Steps(), description="operator steps before / after the trial (trial/steps.py)")
    limits: list[Limit] = Field(default=[], description="pass/fail limits on the metrics (trial/verdict.py)")
    source: str = ""
