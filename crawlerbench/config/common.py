"""Schema building blocks shared by profiles and scenarios.

Every physical parameter of a profile is a ``Sourced`` value: the number, and a ``source`` that says
whether it comes from the paper (``paper: Table 3``), a datasheet, or is an estimate (``estimate:
...why...``). Units live in the field names (``mass_kg``, ``torque_limit_nm``).
"""

from __future__ import annotations

from typing import Annotated, Generic, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, model_validator

T = TypeVar("T")

SOURCE_KINDS = ("paper", "datasheet", "estimate", "calibrated", "derived", "guess", "measured", "convention", "drive")


def _check_source(text: str) -> str:
    kind = text.split(":", 1)[0].strip().lower()
    if kind not in SOURCE_KINDS or ":" not in text or not text.split(":", 1)[1].strip():
        raise ValueError(
            f"a source of the form '<kind>: <reference or reason>' with kind one of {', '.join(SOURCE_KINDS)}"
        )
    return text


Source = Annotated[str, AfterValidator(_check_source)]


class Strict(BaseModel):
    """Base for every schema node: unknown keys are errors, so a typo is never silently ignored."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Sourced(Strict, Generic[T]):
    """A parameter value together with where it comes from.

    ``bounds`` (optional, numbers only): the physically plausible range ``[low, high]`` within which
    ``crawlerbench calibrate`` may move an estimated value (calibrate refuses to start from a value
    outside them; other commands run a deliberately odd value as given).
    """

    value: T
    source: Source
    bounds: tuple[float, float] | None = None

    @model_validator(mode="after")
    def _within_bounds(self) -> Sourced[T]:
        if self.bounds is None:
            return self
        lo, hi = self.bounds
        if not lo < hi:
            raise ValueError(f"bounds [low, high] with low < high, found [{lo:g}, {hi:g}]")
        v = self.value
        if not isinstance(v, int | float) or isinstance(v, bool):
            raise ValueError("bounds only on a numeric value")
        return self


def positive(v: float) -> float:
    if not v > 0:
        raise ValueError("a value > 0")
    return v


def non_negative(v: float) -> float:
    if not v >= 0:
        raise ValueError("a value >= 0")
    return v


PositiveFloat = Annotated[float, AfterValidator(positive)]
NonNegativeFloat = Annotated[float, AfterValidator(non_negative)]
