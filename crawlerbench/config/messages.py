"""One line per problem: ``FILE: field.path: expected ..., found ...``, showing only the offending value."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from .common import FieldProblem, Shown

MAX_SHOWN = 60  # characters of a value shown in a message


def one_line(text: str) -> str:
    """Control characters (a newline in a key or value) escaped, so one problem is one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def describe(value: object) -> str:
    """The value as the user wrote it, short: a mapping or list is named, never printed whole."""
    if isinstance(value, Shown):
        text = str(value)
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif value is None:
        text = "null"
    elif isinstance(value, dict):
        text = f"a mapping with {len(value)} key{'s' if len(value) != 1 else ''}"
    elif isinstance(value, list | tuple):
        text = f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    elif isinstance(value, int) and value.bit_length() > 128:
        text = f"an integer of about {int(value.bit_length() * 0.30103)} digits"
    else:
        text = repr(value)
    text = one_line(text)
    return text if len(text) <= MAX_SHOWN else text[: MAX_SHOWN - 3] + "..."


def _loc(parts: tuple[int | str, ...]) -> str:
    loc = ".".join(str(x) for x in parts if str(x) and not str(x).startswith(("function-after", "function-plain")))
    return one_line(loc) or "(top level)"


def _message(e: dict[str, Any]) -> str:
    kind = e["type"]
    if kind == "extra_forbidden":
        return "unknown key (a typo?): expected only the documented keys, found this one"
    if kind == "missing":
        return "missing: expected this required field, found nothing"
    text = e["msg"]
    for prefix in ("Value error, ", "Input should be ", "Assertion failed, "):
        if text.startswith(prefix):
            text = text[len(prefix):]
    if ", found " in text:  # a validator that names what it found itself: never the whole input object
        return f"expected {one_line(text)}"
    return f"expected {one_line(text)}, found {describe(e.get('input'))}"


def format_validation_error(file: str, err: ValidationError) -> list[str]:
    problems: list[str] = []
    for e in err.errors():
        base = tuple(e["loc"])
        cause = (e.get("ctx") or {}).get("error")
        if isinstance(cause, FieldProblem):
            for rel, expected, found in cause.items:
                loc = _loc((*base, *rel.split(".")))
                problems.append(f"{file}: {loc}: expected {one_line(expected)}, found {describe(found)}")
            continue
        problems.append(f"{file}: {_loc(base)}: {_message(e)}")
    return problems
