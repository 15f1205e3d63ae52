"""Write a calibrated profile: the original file with the fitted values and their new source.

The profile's text is kept (comments, layout, order): each fitted parameter's one-line flow mapping
``key: {value: X, ..., source: "..."}`` gets the new value and ``source: "calibrated: TARGETS on DATE"``.
The result is parsed back and compared with the intended document; if the text edit cannot be
proven right (a parameter written over several lines, a key that occurs twice), the whole document
is dumped as YAML instead. The file is written atomically (a temporary file in the same directory,
then renamed) and an existing file is never replaced unless ``force``.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path

import yaml

from .parameters import set_values


def _format(v: float) -> str:
    return f"{v:.6g}"


def edit_text(text: str, values: Mapping[str, float], source: str) -> str | None:
    """The profile text with new values and sources, or None when a line edit is not unambiguous."""
    lines = text.splitlines(keepends=True)
    for path, v in values.items():
        key = re.escape(path.rsplit(".", 1)[-1])
        pat = re.compile(rf'^(\s*{key}:\s*\{{\s*value:\s*)([^,}}]+)(.*?source:\s*)"(?:[^"\\]|\\.)*"(.*)$')
        hits = [i for i, line in enumerate(lines) if pat.match(line)]
        if len(hits) != 1:
            return None
        i = hits[0]
        new = _format(v)
        lines[i] = pat.sub(lambda m, new=new: f'{m.group(1)}{new}{m.group(3)}"{source}"{m.group(4)}',
                           lines[i].rstrip("\n")) + ("\n" if lines[i].endswith("\n") else "")
    return "".join(lines)


def calibrated_text(original: str, values: Mapping[str, float], source: str, name: str | None = None) -> str:
    """The new profile text (layout kept where provably right); ``name`` renames the profile."""
    want = set_values(yaml.safe_load(original), {k: float(_format(v)) for k, v in values.items()}, source)
    if name is not None:
        want["name"] = name
    text = edit_text(original, values, source)
    if text is not None and name is not None:
        text, n = re.subn(r"^name:.*$", f"name: {name}", text, count=1, flags=re.M)
        text = text if n == 1 else None
    if text is not None and yaml.safe_load(text) == want:
        return text
    return "# written by crawlerbench calibrate\n" + yaml.safe_dump(want, sort_keys=False, allow_unicode=True)


def write_atomic(path: Path, text: str, force: bool = False) -> None:
    """Write ``text`` to ``path`` via a temporary file and a rename; FileExistsError unless ``force``."""
    if path.exists() and not force:
        raise FileExistsError(str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        if not force and path.exists():
            raise FileExistsError(str(path))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
