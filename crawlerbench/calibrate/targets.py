"""Calibration targets: facts the model must reproduce, as a strict YAML schema.

A targets file lists facts of the paper (or of a lab) that a parameter set either reproduces or not;
each fact becomes one or two residuals in units of its own tolerance, so "within tolerance" is a
residual of magnitude <= 1 and an inequality that holds is exactly 0. A fact *holds* within its
tolerance (surface_limit, travels, supervisor, and a stall that comes at most one tolerance late) or
strictly (tracks, ordering). Kinds:

- ``surface_limit``: the lowest surface scale ξ at which setup + controller drives at the reference
  without slipping (Table 6; the criteria of trial/sweep.py) equals ``xi`` ± ``tolerance``.
- ``stalls``: on ``scenario`` the crawler stalls (its 1 s average rate falls below ``stall_fraction``
  of the reference after having moved, or never moves) before ``before_s``.
- ``travels``: the distance covered on ``scenario`` is at least ``at_least_rad`` / at most
  ``at_most_rad``.
- ``tracks``: the 1 s average rate stays within ±``tolerance`` of the reference from ``settle_s`` on.
- ``ordering``: a quantity (``surface_limit`` or ``distance_rad``) increases strictly along ``items``
  (each "setup+controller"), by at least ``margin``.
- ``supervisor``: the slip supervisor holds every driven wheel first at ``on_s`` and is off on all
  wheels for good from ``off_s`` (± ``tolerance_s``) on ``scenario`` (Fig. 15; single-wheel noise
  spikes before, which the paper's figure shows too, do not count as "on"); ``ignore_before_s``
  leaves out the start from rest.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, Field, ValidationError, model_validator

from ..config import ConfigError
from ..config.common import NonNegativeFloat, PositiveFloat, Source, Strict
from ..config.loader import format_validation_error, parse_yaml
from ..config.profile import SetupName

ControllerName = Literal["open-loop", "pid", "slip"]
Switching = Literal["sign", "boundary"]


def _combo(text: str) -> str:
    setup, _, ctrl = text.partition("+")
    if setup not in ("1wd", "2wd", "3wd") or ctrl not in ("open-loop", "pid", "slip"):
        raise ValueError("'SETUP+CONTROLLER' with SETUP 1wd|2wd|3wd and CONTROLLER open-loop|pid|slip")
    return text


Combo = Annotated[str, AfterValidator(_combo)]


class _Target(Strict):
    source: Source
    weight: PositiveFloat = 1.0
    label: str = ""


class _Run(_Target):
    setup: SetupName
    controller: ControllerName
    scenario: str = "nom"
    duration_s: PositiveFloat | None = None
    switching: Switching | None = None


class SurfaceLimit(_Run):
    kind: Literal["surface_limit"]
    xi: PositiveFloat
    tolerance: PositiveFloat = 0.05


class Stalls(_Run):
    kind: Literal["stalls"]
    before_s: PositiveFloat
    tolerance_s: PositiveFloat = 1.0
    stall_fraction: PositiveFloat = 0.2


class Travels(_Run):
    kind: Literal["travels"]
    at_least_rad: float | None = None
    at_most_rad: float | None = None
    tolerance_rad: PositiveFloat = 0.05

    @model_validator(mode="after")
    def _one_bound(self) -> Travels:
        if self.at_least_rad is None and self.at_most_rad is None:
            raise ValueError("at_least_rad or at_most_rad")
        return self


class Tracks(_Run):
    kind: Literal["tracks"]
    tolerance: PositiveFloat = 0.20
    settle_s: NonNegativeFloat = 3.0


class Ordering(_Target):
    kind: Literal["ordering"]
    quantity: Literal["surface_limit", "distance_rad"]
    items: list[Combo] = Field(min_length=2)
    scenario: str = "nom"
    duration_s: PositiveFloat | None = None
    margin: NonNegativeFloat = 0.0
    tolerance: PositiveFloat = 0.05


class Supervisor(_Run):
    kind: Literal["supervisor"]
    on_s: NonNegativeFloat
    off_s: NonNegativeFloat
    tolerance_s: PositiveFloat = 0.05
    ignore_before_s: NonNegativeFloat = 0.0  # the start from rest trips the supervisor (the PID saturates)


Target = Annotated[SurfaceLimit | Stalls | Travels | Tracks | Ordering | Supervisor, Field(discriminator="kind")]


class SweepGrid(Strict):
    """The ξ grid and trial length behind every surface limit (coarser than `sweep`'s: many runs)."""

    xi_min: PositiveFloat = 0.30
    xi_max: PositiveFloat = 1.60
    xi_step: PositiveFloat = 0.05
    duration_s: PositiveFloat = 10.0
    settle_s: PositiveFloat = 5.0

    @model_validator(mode="after")
    def _order(self) -> SweepGrid:
        if not self.xi_min < self.xi_max:
            raise ValueError("xi_min below xi_max")
        if not self.settle_s < self.duration_s:
            raise ValueError("settle_s below duration_s")
        return self


class TargetFile(Strict):
    schema_version: Literal[1]
    name: str
    description: str = ""
    seed: int = 0
    sweep: SweepGrid = Field(default_factory=SweepGrid)
    targets: list[Target] = Field(min_length=1)


def load_targets(path: str | Path) -> TargetFile:
    """A validated targets file (a path, or the name of a built-in one); one-line errors."""
    from importlib import resources

    p = Path(path)
    if not p.is_file() and "/" not in str(path) and p.suffix not in (".yaml", ".yml"):
        builtin = Path(str(resources.files("crawlerbench") / "targets" / f"{p.name}.yaml"))
        if not builtin.is_file():
            raise ConfigError([f"{path}: no such targets file: expected a path or a built-in name (paper)"])
        p = builtin
    if not p.is_file():
        raise ConfigError([f"{path}: file not found"])
    data = parse_yaml(p)
    try:
        return TargetFile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(str(p), exc)) from None


def target_name(t: object, index: int) -> str:
    """A short human name of a target for reports."""
    if getattr(t, "label", ""):
        return t.label  # type: ignore[attr-defined]
    kind = t.kind  # type: ignore[attr-defined]
    if kind == "ordering":
        return f"{t.quantity} order " + " < ".join(t.items)  # type: ignore[attr-defined]
    return f"{kind} {t.setup}+{t.controller} on {t.scenario}"  # type: ignore[attr-defined]
