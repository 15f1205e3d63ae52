"""The trial record (record.json): what ran, on what, how it went, and why it stopped.

Written atomically (temporary file + rename), so a reader never sees half a record; the presence of
record.json is what marks a trial as finished (campaign resume relies on it).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import socket
from pathlib import Path
from typing import Any

from .. import __version__


def default_run_dir(root: Path, setup: str, ctrl: str, scenario: str) -> Path:
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{stamp}-{setup}-{ctrl}-{scenario}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def software_info() -> dict[str, str]:
    import can
    import canopen
    import numpy

    return {
        "crawlerbench": __version__,
        "python": platform.python_version(),
        "python_can": can.__version__,
        "canopen": getattr(canopen, "__version__", "unknown"),
        "numpy": numpy.__version__,
        "host": socket.gethostname(),
    }


def to_jsonable(obj: Any) -> Any:
    """numpy scalars/arrays and paths to plain JSON types; NaN/inf to null (JSON has neither)."""
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json_atomic(path: Path, data: dict) -> None:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(to_jsonable(data), indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def read_record(path: Path) -> dict:
    return json.loads(Path(path).read_text(encoding="utf-8"))
