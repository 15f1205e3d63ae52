"""Schema building blocks shared by profiles and scenarios.

Every physical parameter of a profile is a ``Sourced`` value: the number, and a ``source`` that says
whether it comes from the paper (``paper: Table 3``), a datasheet, or is an estimate (``estimate:
...why...``). Units live in the field names (``mass_kg``, ``torque_limit_nm``).

Numbers are strict and finite: ``true`` or ``"5"`` is not a number, ``.inf`` and ``.nan`` are refused
everywhere (``allow_inf_nan=False`` on every node), and each number has a physical or protocol range
(``between``), so no value reaches the bench that the bench cannot carry out as written.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Generic, TypeVar

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, model_validator
from pydantic import Strict as StrictType

from ..errors import InputError

T = TypeVar("T")

SOURCE_KINDS = ("paper", "datasheet", "estimate", "calibrated", "derived", "guess", "measured", "convention", "drive")
MAX_TEXT = 10_000  # characters of any free text (descriptions, sources, step texts)
MAX_NAME = 100  # characters of a name


def _check_source(text: str) -> str:
    kind = text.split(":", 1)[0].strip().lower()
    if kind not in SOURCE_KINDS or ":" not in text or not text.split(":", 1)[1].strip():
        raise ValueError(
            f"a source of the form '<kind>: <reference or reason>' with kind one of {', '.join(SOURCE_KINDS)}"
        )
    return text


Source = Annotated[str, StrictType(), Field(max_length=MAX_TEXT), AfterValidator(_check_source)]
Text = Annotated[str, StrictType(), Field(max_length=MAX_TEXT)]
Name = Annotated[str, StrictType(), Field(min_length=1, max_length=MAX_NAME, pattern=r"^[^\x00-\x1f\x7f/\\]+$")]


def _no_bool(v: Any) -> Any:
    if isinstance(v, bool):
        raise ValueError("a number, not true/false")
    return v


NotBool = BeforeValidator(_no_bool)  # Literal[1] would take `true` as 1
Real = Annotated[float, StrictType()]  # any finite number (the model config refuses inf and NaN)


class Shown(str):
    """A ``found`` value already written for the reader (e.g. a COB-ID in hex with its owner)."""


class FieldProblem(InputError, ValueError):
    """A cross-field refusal that names the field at fault (relative to the validated node) and its value.

    ``items`` are ``(path, expected, found)``; the loader prints each as ``FILE: node.path: expected ...,
    found ...`` so a model validator never prints the whole node it checks.
    """

    def __init__(self, items: list[tuple[str, str, Any]]):
        self.items = items
        super().__init__("; ".join(f"{p}: expected {e}, found {f!r}" for p, e, f in items))


def raise_problems(items: list[tuple[str, str, Any]]) -> None:
    if items:
        raise FieldProblem(items)


class Strict(BaseModel):
    """Base for every schema node: unknown keys are errors, so a typo is never silently ignored;
    infinities and NaN are never numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Sourced(Strict, Generic[T]):
    """A parameter value together with where it comes from.

    ``bounds`` (optional, numbers only): the physically plausible range ``[low, high]`` within which
    ``crawlerbench calibrate`` may move an estimated value (calibrate refuses to start from a value
    outside them; other commands run a deliberately odd value as given, within the schema's range).
    """

    value: T
    source: Source
    bounds: tuple[Real, Real] | None = None

    @model_validator(mode="after")
    def _within_bounds(self) -> Sourced[T]:
        if self.bounds is None:
            return self
        lo, hi = self.bounds
        if not lo < hi:
            raise_problems([("", "bounds [low, high] with low < high", Shown(f"[{lo:g}, {hi:g}]"))])
        v = self.value
        if not isinstance(v, int | float) or isinstance(v, bool):
            raise_problems([("", "bounds only on a numeric value", Shown(f"[{lo:g}, {hi:g}]"))])
        return self


def _fmt(x: float) -> str:
    return f"{x:g}"


def between(lo: float, hi: float, unit: str = "", *, lo_open: bool = False, hi_open: bool = False,
            integer: bool = False) -> Any:
    """A strict, finite number in [lo, hi] (open ends as asked); ``integer``: a whole number (int in YAML)."""
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"
    what = "an integer" if integer else "a number"
    text = f"{what} in {left}{_fmt(lo)}, {_fmt(hi)}{right}" + (f" {unit}" if unit else "")

    def check(v: float) -> float:
        ok_lo = v > lo if lo_open else v >= lo
        ok_hi = v < hi if hi_open else v <= hi
        if not (math.isfinite(v) and ok_lo and ok_hi):
            raise ValueError(text)
        return v

    return Annotated[int if integer else float, StrictType(), AfterValidator(check)]


Int = Annotated[int, StrictType()]
U8 = between(0, 0xFF, integer=True)
U16 = between(0, 0xFFFF, integer=True)
U32 = between(0, 0xFFFF_FFFF, integer=True)
NodeId = between(1, 127, integer=True)  # CANopen node IDs (CiA 301)
Fraction = between(0.0, 1.0)

# Kept for callers that want "any positive / non-negative finite number" without a physical bound.
PositiveFloat = between(0.0, 1e12, lo_open=True)
NonNegativeFloat = between(0.0, 1e12)
