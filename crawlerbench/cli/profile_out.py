"""Write a profile with a few values replaced (jog's directions and polarities, imu-sniff's ``can.imu``).

The same round trip as ``commission`` (``config.edit``): the source profile's comments, key order and
hex literals stay; only what the command found changes. The result is validated by the loader every
command uses before anything is written, then put in place by one rename; an existing file is never
replaced unless ``force``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..config.loader import resolve
from .common import EXIT_USAGE, UserError


def refuse_existing(out: Path | None, force: bool) -> None:
    """``--out`` must not replace a file unless ``--force``: asked before anything moves or is read."""
    if out is not None and out.exists() and not force:
        raise UserError(f"--out {out}: file exists; choose another name or pass --force to replace it")


def write_profile(source: str | None, out: Path, edit: Callable[[Any], None], force: bool) -> Path:
    """Apply ``edit`` to the source profile's round-trip document, validate it, write it to ``out`` atomically."""
    from ..config.edit import edit_document, write_profile_atomically  # ruamel.yaml only when writing

    refuse_existing(out, force)
    path = resolve(source or "lab-crawler", "profiles")
    try:
        text = edit_document(path.read_text(encoding="utf-8"), edit, str(path))
        write_profile_atomically(out, text)
    except ConfigError as exc:
        raise UserError(f"--out {out}: the new profile would not load: {'; '.join(exc.problems)}",
                        EXIT_USAGE) from None
    return out


def set_drivetrain(doc: Any, drivetrain: int, key: str, value: object, source: str) -> None:
    """``drivetrains[k].key = {value, source}`` in a profile document."""
    for entry in doc["drivetrains"]:
        if entry.get("drivetrain") == drivetrain:
            entry[key] = {"value": value, "source": source}
            return
    raise KeyError(drivetrain)
