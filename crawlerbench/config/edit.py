"""Writing a profile derived from another: set ``{value, source}`` fields, keep everything else.

ruamel.yaml's round trip keeps the comments, key order, flow mappings and hex literals of the file the
user wrote, so a profile written by ``crawlerbench commission``, ``jog`` or ``imu-sniff`` differs from
its origin only in the values the command found on the robot. The result is validated with the
profile schema before it is written, and written atomically (a temporary file in the same folder,
fsynced, then a rename): nothing half-written.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError
from ruamel.yaml.scalarint import HexCapsInt

from .errors import ConfigError
from .loader import load_profile

Update = tuple[object, str, bool]  # value, source, written as hex


def _yaml() -> YAML:
    y = YAML()  # round trip
    y.width = 4096  # never re-wrap the long one-line {value, source} mappings
    y.preserve_quotes = True
    y.indent(mapping=2, sequence=4, offset=2)
    return y


def edit_document(text: str, edit: Callable[[Any], None], origin: str) -> str:
    """``text`` after ``edit`` changed its round-trip document in place; everything else untouched."""
    y = _yaml()
    try:
        doc = y.load(text)
    except YAMLError as exc:
        raise ConfigError([f"{origin}: YAML syntax error: {str(exc).splitlines()[0]}"]) from None
    edit(doc)
    out = io.StringIO()
    y.dump(doc, out)
    return out.getvalue()


def hex_int(value: int, width: int) -> HexCapsInt:
    """An int that is written as a hex literal (``0x1F8``), as a user writes COB-IDs and object values."""
    return HexCapsInt(value, width=width)


def set_sourced(text: str, path: tuple[str, ...], updates: dict[str, Update], origin: str) -> str:
    """``text`` with ``path.<field> = {value, source}`` for each update; other content untouched."""

    def apply(doc: Any) -> None:
        node = doc
        for key in path:
            if not isinstance(node, dict) or key not in node:
                raise ConfigError([f"{origin}: {'.'.join(path)}: expected a mapping, found nothing"])
            node = node[key]
        for name, (value, source, as_hex) in updates.items():
            if as_hex and isinstance(value, int):
                value = hex_int(value, 8)
            entry = node.get(name)
            if isinstance(entry, dict):
                entry["value"] = value
                entry["source"] = source
            else:
                node[name] = {"value": value, "source": source}

    return edit_document(text, apply, origin)


def write_profile_atomically(target: Path, text: str) -> None:
    """Validate ``text`` as a profile (ConfigError, nothing written) and put it at ``target`` in one rename."""
    target = target.expanduser()
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise ConfigError([f"{target}: folder {folder} does not exist"])
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        try:
            load_profile(tmp)
        except ConfigError as exc:
            raise ConfigError([p.replace(str(tmp), str(target)) for p in exc.problems]) from None
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
