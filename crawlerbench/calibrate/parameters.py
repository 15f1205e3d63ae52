"""Which profile values calibration may move, and a profile with new values put in.

A parameter is fittable when its ``source`` is an ``estimate:`` (or an earlier ``calibrated:``) and
the profile states ``bounds`` for it: the paper's, datasheet and convention values are facts and
never move, and an estimate without bounds has no stated physical range to search. Parameters are
addressed by their dotted path in the profile, e.g. ``crawler.rolling_resistance_coeff`` or
``controllers.slip.rate_filter_time_s``.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError

from ..config import ConfigError, Profile
from ..config.common import Sourced

FITTABLE_KINDS = ("estimate", "calibrated")


@dataclass(frozen=True)
class Parameter:
    """One fittable profile value: dotted path, value, [low, high] and the source it had."""

    path: str
    value: float
    low: float
    high: float
    source: str

    def to_unit(self, value: float) -> float:
        """The value as a fraction of its bound range (the optimiser works on [0, 1])."""
        return (value - self.low) / (self.high - self.low)

    def from_unit(self, u: float) -> float:
        return self.low + min(max(u, 0.0), 1.0) * (self.high - self.low)


def _walk(node: BaseModel, prefix: str = "") -> Iterator[tuple[str, Sourced]]:
    for name in type(node).model_fields:
        child = getattr(node, name)
        path = f"{prefix}{name}"
        if isinstance(child, Sourced):
            yield path, child
        elif isinstance(child, BaseModel):
            yield from _walk(child, path + ".")


def source_kind(source: str) -> str:
    return source.split(":", 1)[0].strip().lower()


def all_parameters(profile: Profile) -> list[Parameter]:
    """Every fittable parameter of the profile (estimated or calibrated, with bounds)."""
    out = []
    for path, s in _walk(profile):
        if s.bounds is None or source_kind(s.source) not in FITTABLE_KINDS:
            continue
        out.append(Parameter(path, float(s.value), float(s.bounds[0]), float(s.bounds[1]), s.source))
    return out


def select_parameters(profile: Profile, names: list[str] | None, where: str = "--params") -> list[Parameter]:
    """The named fittable parameters (all of them when ``names`` is None); unknown names are errors."""
    avail = all_parameters(profile)
    if names is None:
        if not avail:
            raise ConfigError([f"{profile.name}: (profile): expected at least one estimate with bounds, found none"])
        names = [p.path for p in avail]
    by_path = {p.path: p for p in avail}
    short = {p.path.rsplit(".", 1)[-1]: p for p in avail}
    chosen = []
    for n in names:
        p = by_path.get(n) or short.get(n)
        if p is None:
            raise ConfigError([f"{where}: expected fittable parameters (estimates with bounds: "
                               f"{', '.join(sorted(by_path))}), found {n!r}"])
        chosen.append(p)
    for p in chosen:
        if not p.low <= p.value <= p.high:
            raise ConfigError([f"{profile.name}: {p.path}: expected a value within its bounds "
                               f"[{p.low:g}, {p.high:g}] to start from, found {p.value:g}"])
    return list(dict.fromkeys(chosen))


def set_values(data: dict[str, Any], values: Mapping[str, float], source: str | None = None) -> dict[str, Any]:
    """Put ``values`` (dotted path -> number) into a profile's plain data, in place; returns it."""
    for path, v in values.items():
        node = data
        *head, last = path.split(".")
        for key in head:
            node = node[key]
        node[last]["value"] = float(v)
        if source is not None:
            node[last]["source"] = source
    return data


def with_values(profile: Profile, values: Mapping[str, float]) -> Profile:
    """A validated copy of the profile with the given parameter values."""
    data = profile.model_dump(mode="python")
    set_values(data, values)
    try:
        return Profile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"])
        raise ConfigError([f"{profile.name}: {loc}: expected a valid value, found {first['msg']}"]) from None
