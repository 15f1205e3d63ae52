"""Schema of a trial scenario: surface, clamping, member orientation, timing and schedules.

A scenario says what the crawler meets, not how it is built (that is the profile) nor how it is
controlled (that is ``--ctrl``). Schedules are piecewise constant: each entry holds from its
``at`` (seconds, or radians of crawler angle when ``by: angle``) until the next entry.
"""

from __future__ import annotations

import math
import string
from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import Field, PlainValidator, field_validator, model_validator

from .common import MAX_TEXT, FieldProblem, Name, NotBool, Real, Shown, Source, Strict, Text, between, raise_problems

SurfaceCase = Literal["NOM", "S1", "S2", "other"]

MAX_DURATION_S = 600.0  # 30 x the paper's 20 s trials; a longer endurance test is a campaign of trials
MAX_ANGLE_RAD = 100.0  # |crawler angle| a schedule or fault may name (16 turns about the member)
MAX_SCHEDULE = 1000  # entries of one schedule
MAX_FAULTS = 100
MAX_STEPS = 50  # operator steps before, and after
MAX_LIMITS = 100
XI_MAX = 5.0
TimeS = between(0.0, MAX_DURATION_S, "s")
AngleOrTime = between(-MAX_ANGLE_RAD, MAX_ANGLE_RAD)
XI_TEXT = f"a surface scale in (0, {XI_MAX:g}], or a list of three (wheels 1, 2, 3)"


def _is_number(x: object) -> bool:
    return type(x) in (int, float) and math.isfinite(x)  # type: ignore[arg-type]


def _xi(v: Any) -> float | tuple[float, float, float]:
    """One surface scale for all wheels or one per wheel; strict numbers only."""
    def ok(x: object) -> bool:
        return _is_number(x) and 0.0 < x <= XI_MAX  # type: ignore[operator]

    if isinstance(v, list | tuple) and len(v) == 3 and all(ok(x) for x in v):
        return (float(v[0]), float(v[1]), float(v[2]))
    if ok(v):
        return float(v)
    raise ValueError(XI_TEXT)


XiValue = Annotated[float | tuple[float, float, float], PlainValidator(_xi)]


def _sorted_problem(ats: list[float], field: str, key: str) -> list[tuple[str, str, Any]]:
    for i in range(1, len(ats)):
        if ats[i] < ats[i - 1]:
            return [(f"{field}.{i}.{key}", f"schedule entries in increasing '{key}' (entry {i - 1} has "
                     f"{ats[i - 1]:g})", ats[i])]
    return []


class SurfacePoint(Strict):
    at: AngleOrTime
    xi: XiValue = Field(description="surface scale: one value for all wheels or one per wheel (1, 2, 3)")


class Surface(Strict):
    by: Literal["time", "angle"] = "time"
    schedule: list[SurfacePoint] = Field(min_length=1, max_length=MAX_SCHEDULE)
    source: Text = ""

    @model_validator(mode="after")
    def _sorted(self) -> Surface:
        items = _sorted_problem([p.at for p in self.schedule], "schedule", "at")
        if self.by == "time":
            items += [(f"schedule.{i}.at", f"a time in [0, {MAX_DURATION_S:g}] s", p.at)
                      for i, p in enumerate(self.schedule) if p.at < 0][:1]
        raise_problems(items)
        return self


class TorquePoint(Strict):
    at_s: TimeS
    torque_nm: between(-10000.0, 10000.0, "Nm")


class TractionPoint(Strict):
    at_s: TimeS
    force_n: between(-1e6, 1e6, "N")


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
    at: AngleOrTime
    until: AngleOrTime | None = None
    node: between(1, 127, integer=True) | None = Field(
        default=None, description="CANopen node ID (frame faults: all if unset)")
    share: between(0.0, 1.0, lo_open=True) = Field(
        default=1.0, description="fraction of frames dropped/delayed/corrupted")
    delay_ms: between(0.0, 10000.0, "ms") = 0.0
    code: between(0, 0xFFFF, integer=True) | None = Field(default=None, description="EMCY / drive-fault error code")
    source: Text = ""

    @model_validator(mode="after")
    def _consistent(self) -> Fault:
        if self.kind in NODE_FAULTS and self.node is None:
            raise_problems([("node", f"a 'node' for fault kind {self.kind}", None)])
        if self.kind in ONE_SHOT_FAULTS and self.until is not None:
            raise_problems([("until", f"no 'until' for the one-shot fault kind {self.kind}", self.until)])
        if self.kind == "delay-frames" and not self.delay_ms > 0:
            raise_problems([("delay_ms", "a 'delay_ms' > 0 for fault kind delay-frames", self.delay_ms)])
        if self.by == "time" and self.at < 0:
            raise_problems([("at", f"a time in [0, {MAX_DURATION_S:g}] s", self.at)])
        if self.until is not None and self.by == "time" and not self.until > self.at:
            raise_problems([("until", f"'until' after 'at' ({self.at:g} s)", self.until)])
        if self.until is not None and self.until == self.at:
            raise_problems([("until", "'until' different from 'at'", self.until)])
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
        raise FieldProblem([("", f"placeholders among {{{'}, {'.join(STEP_PLACEHOLDERS)}}}", Shown(f"{{{bad[0]}}}"))])
    return text


def _check_names(values: list[str] | None, allowed: tuple[str, ...], what: str) -> list[str] | None:
    for v in values or []:
        if v not in allowed:
            raise FieldProblem([(str(values.index(v)), f"{what} among {', '.join(allowed)}", v)])
    return values


class SetupsAndCtrls(Strict):
    """``setups`` / ``ctrls``: the step or limit applies only to these (to all when unset)."""

    setups: list[str] | None = Field(default=None, max_length=10, description="only for these setups (all if unset)")
    ctrls: list[str] | None = Field(default=None, max_length=10,
                                    description="only for these controllers (all if unset)")

    @field_validator("setups")
    @classmethod
    def _setups(cls, v: list[str] | None) -> list[str] | None:
        return _check_names(v, STEP_SETUPS, "setups")

    @field_validator("ctrls")
    @classmethod
    def _ctrls(cls, v: list[str] | None) -> list[str] | None:
        return _check_names(v, STEP_CTRLS, "controllers")


StepBound = between(-1e12, 1e12)


def _step_default(v: Any) -> bool | float | str | None:
    """The answer taken with --no-input: true/false, a finite number or a text (checked against the kind)."""
    if v is None or isinstance(v, bool):
        return v
    if _is_number(v) and abs(v) <= 1e12:
        return float(v)
    if isinstance(v, str) and len(v) <= MAX_TEXT:
        return v
    raise ValueError("true/false, a finite number or a text")


StepDefault = Annotated[bool | float | str | None, PlainValidator(_step_default)]


class OperatorStep(SetupsAndCtrls):
    """One instruction to the operator before or after a trial; its answer is stored in the record.

    ``mechanical`` names the mechanical state the step sets up (e.g. ``"motors: {driven}"``,
    ``"clamping: 60 %"``): a campaign asks such a step only when that state differs from the
    previous trial's. Steps without it (place the crawler, clear the member) are asked every trial.
    ``default`` is the answer taken with ``--no-input``.
    """

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]*$", max_length=64, description="key of the answer in the record")
    text: str = Field(min_length=1, max_length=MAX_TEXT)
    kind: StepKind = "confirm"
    unit: str | None = Field(default=None, min_length=1, max_length=50,
                             description="unit of a 'value' answer (bar, mm, degC, ...)")
    min: StepBound | None = None
    max: StepBound | None = None
    default: StepDefault = None
    mechanical: str | None = Field(default=None, max_length=MAX_TEXT)

    _text = field_validator("text", "mechanical")(_check_placeholders)

    @model_validator(mode="after")
    def _consistent(self) -> OperatorStep:
        if self.kind == "value":
            if not self.unit:
                raise_problems([("unit", f"a 'unit' for the value step {self.id!r}", None)])
            if self.min is not None and self.max is not None and not self.min <= self.max:
                raise_problems([("max", f"'min' ({self.min:g}) <= 'max' in step {self.id!r}", self.max)])
            if self.default is not None:
                if isinstance(self.default, bool) or not isinstance(self.default, int | float):
                    raise_problems([("default", f"a numeric 'default' for the value step {self.id!r}",
                                     self.default)])
                if (self.min is not None and self.default < self.min) or (
                    self.max is not None and self.default > self.max
                ):
                    raise_problems([("default", f"a 'default' within [min, max] in step {self.id!r}",
                                     self.default)])
        elif self.unit is not None or self.min is not None or self.max is not None:
            field = "unit" if self.unit is not None else "min" if self.min is not None else "max"
            raise_problems([(field, f"'unit', 'min' and 'max' only on value steps (step {self.id!r} is {self.kind})",
                             getattr(self, field))])
        if self.kind in ("confirm", "yes-no") and self.default is not None and not isinstance(self.default, bool):
            raise_problems([("default", f"a true/false 'default' for the {self.kind} step {self.id!r}",
                             self.default)])
        if self.kind == "note" and self.default is not None and not isinstance(self.default, str):
            raise_problems([("default", f"a text 'default' for the note step {self.id!r}", self.default)])
        return self


class Steps(Strict):
    before: list[OperatorStep] = Field(default=[], max_length=MAX_STEPS,
                                       description="asked before the drives are brought up")
    after: list[OperatorStep] = Field(default=[], max_length=MAX_STEPS, description="asked after the safe stop")

    @model_validator(mode="after")
    def _unique(self) -> Steps:
        ids = [s.id for s in (*self.before, *self.after)]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise_problems([("", "unique step ids", Shown(f"{dup[0]!r} twice"))])
        return self


class Limit(SetupsAndCtrls):
    """A pass/fail limit on one metric of the record; the verdict shows measured, limit and margin."""

    metric: str
    min: Real | None = None
    max: Real | None = None
    unit: str = Field(max_length=50)
    source: Source

    @field_validator("metric")
    @classmethod
    def _metric(cls, v: str) -> str:
        if v not in LIMIT_METRICS:
            raise ValueError(f"a metric among {', '.join(LIMIT_METRICS)}")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> Limit:
        if self.min is None and self.max is None:
            raise_problems([("", f"a 'min' and/or a 'max' for the limit on {self.metric}", Shown("neither"))])
        if self.min is not None and self.max is not None and not self.min <= self.max:
            raise_problems([("max", f"'min' ({self.min:g}) <= 'max' for the limit on {self.metric}", self.max)])
        expected = LIMIT_METRICS.get(self.metric)
        if expected is not None and self.unit != expected:
            raise_problems([("unit", f"unit {expected!r} for {self.metric}", self.unit)])
        return self


class Scenario(Strict):
    schema_version: Annotated[Literal[1], NotBool]
    name: Name
    description: Text = ""
    surface_case: SurfaceCase = "other"
    duration_s: between(0.0, MAX_DURATION_S, "s", lo_open=True)
    start_angle_rad: between(-math.pi, math.pi, "rad") = -1.1
    reference_rad_s: between(-1.0, 1.0, "rad/s") = 0.05
    member_elevation_rad: between(0.0, math.pi / 2, "rad") = Field(
        default=0.0,
        description="0 = horizontal member (full gravity in the clamp plane), pi/2 = vertical",
    )
    clamping_force_scale: between(0.0, 2.0, lo_open=True) = 1.0
    surface: Surface
    torque_schedule: list[TorquePoint] | None = Field(
        default=None, min_length=1, max_length=MAX_SCHEDULE,
        description="open-loop torque per driven wheel over time (overrides the setup's)"
    )
    traction_schedule: list[TractionPoint] | None = Field(
        default=None, min_length=1, max_length=MAX_SCHEDULE,
        description="imposed traction per wheel over time (observer test, Fig. 14)"
    )
    faults: list[Fault] = Field(default=[], max_length=MAX_FAULTS,
                                description="faults injected by the simulated plant (sim/faults.py)")
    steps: Steps = Field(default=Steps(), description="operator steps before / after the trial (trial/steps.py)")
    limits: list[Limit] = Field(default=[], max_length=MAX_LIMITS,
                                description="pass/fail limits on the metrics (trial/verdict.py)")
    source: Text = ""

    @model_validator(mode="after")
    def _schedules_sorted(self) -> Scenario:
        """held_value() reads a schedule as sorted: an unsorted one would hold the wrong value."""
        items = []
        if self.torque_schedule:
            items += _sorted_problem([p.at_s for p in self.torque_schedule], "torque_schedule", "at_s")
        if self.traction_schedule:
            items += _sorted_problem([p.at_s for p in self.traction_schedule], "traction_schedule", "at_s")
        raise_problems(items)
        return self
