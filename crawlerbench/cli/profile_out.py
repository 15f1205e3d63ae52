"""Write a profile with a few sections replaced (jog's directions, imu-sniff's ``can.imu``).

The new document is the source profile's YAML with the edits applied, validated by the same loader
every command uses before anything is written, then written atomically (temporary file + rename);
an existing file is never replaced unless ``force``. Comments of the source are not kept: the file
starts with a line that says what wrote it from which profile.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import yaml

from ..calibrate.write import write_atomic
from ..config import ConfigError, load_profile
from ..config.loader import resolve
from .common import EXIT_USAGE, UserError


def profile_document(profile: str | None) -> tuple[dict, Path]:
    """The source profile as a plain YAML document, and its path."""
    path = resolve(profile or "lab-crawler", "profiles")
    return yaml.safe_load(path.read_text(encoding="utf-8")), path


def write_profile(source: str | None, out: Path, edit: Callable[[dict], None], writer: str, force: bool) -> Path:
    """Apply ``edit`` to the source profile's document, validate it, write it to ``out`` atomically."""
    if out.exists() and not force:
        raise UserError(f"--out {out}: file exists; choose another name or pass --force to replace it")
    doc, path = profile_document(source)
    edit(doc)
    text = f"# written by crawlerbench {writer} from {path}\n" + yaml.safe_dump(doc, sort_keys=False,
                                                                               allow_unicode=True)
    with tempfile.TemporaryDirectory() as tmp:
        check = Path(tmp) / out.name
        check.write_text(text, encoding="utf-8")
        try:
            load_profile(check)
        except ConfigError as exc:
            raise UserError(f"--out {out}: the new profile would not load: {'; '.join(exc.problems)}",
                            EXIT_USAGE) from None
    try:
        write_atomic(out, text, force=force)
    except FileExistsError:
        raise UserError(f"--out {out}: file exists; choose another name or pass --force to replace it") from None
    return out


def set_drivetrain(doc: dict, drivetrain: int, key: str, value: object, source: str) -> None:
    """``drivetrains[k].key = {value, source}`` in a profile document."""
    for entry in doc["drivetrains"]:
        if entry.get("drivetrain") == drivetrain:
            entry[key] = {"value": value, "source": source}
            return
    raise KeyError(drivetrain)
