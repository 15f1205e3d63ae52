"""The trial record (record.json) and the run folder it lives in: never lost, never mixed.

- One atomic write for every file that must appear whole or not at all (record.json, campaign.json,
  reports, plots): a temporary file beside the target, fsynced, renamed over it, the folder fsynced.
  It never replaces what is not a regular file (a symlink or a folder at the target is refused).
- A run folder is claimed before anything is written into it: an existing folder that holds
  anything is refused (``--out-new`` writes ``DIR-2`` beside it instead), and a lock
  (``flock`` on ``.crawlerbench.lock``) stops a second run on the same folder.
- Every file a run writes is checked afterwards (size, writer error, cut mid-line): the record's
  ``files.written`` names each with its size and error, and any error makes the verdict aborted.
"""

from __future__ import annotations

import datetime as dt
import errno
import fcntl
import json
import os
import platform
import socket
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import CrawlerbenchError, FailedError

LOCK_NAME = ".crawlerbench.lock"
_UMASK = os.umask(0o022)
os.umask(_UMASK)  # read once: files written atomically get the same mode as open() would give them


class RecordWriteError(OSError, FailedError):
    """A file of the run could not be written whole (full disk, file-size limit, not a regular file)."""


class RunDirError(CrawlerbenchError):
    """A run folder that cannot be used: it holds another run, or another run is writing into it."""


def default_run_dir(root: Path, setup: str, ctrl: str, scenario: str) -> Path:
    """The default folder name; ``claim_run_dir(..., new=True)`` makes it unique atomically."""
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{stamp}-{setup}-{ctrl}-{scenario}"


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
    """numpy scalars/arrays, paths and pydantic models to plain JSON types; NaN/inf to null."""
    import math

    import numpy as np

    if hasattr(obj, "model_dump"):
        obj = obj.model_dump(mode="python")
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


def _refuse_non_regular(path: Path) -> None:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISREG(st.st_mode):
        what = "a symlink" if stat.S_ISLNK(st.st_mode) else "a folder" if stat.S_ISDIR(st.st_mode) else "not a file"
        raise RecordWriteError(errno.EEXIST, f"{path}: is {what}, not a regular file: not replaced")


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, data: bytes | str, *, durable: bool = True) -> int:
    """Write ``data`` to ``path`` whole or not at all; return its size in bytes.

    Temporary file in the same folder, every byte written (a short write is retried, then an error),
    fsync, rename over the target, fsync the folder (``durable=False`` skips the fsyncs for files
    rewritten many times a second). A target that is a symlink or a folder is refused, never followed.
    """
    path = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    _refuse_non_regular(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        view = memoryview(raw)
        while view:
            n = os.write(fd, view)
            if n <= 0:
                raise RecordWriteError(errno.EIO, f"{path}: short write")
            view = view[n:]
        if durable:
            os.fsync(fd)
        os.close(fd)
        fd = -1
        _refuse_non_regular(path)  # a symlink planted meanwhile is not replaced either
        os.replace(tmp, path)
        if durable:
            _fsync_dir(path.parent)
    except BaseException:
        if fd >= 0:
            os.close(fd)
        Path(tmp).unlink(missing_ok=True)
        raise
    return len(raw)


def dump_json(data: Any) -> str:
    return json.dumps(to_jsonable(data), indent=2) + "\n"


def write_json_atomic(path: Path, data: Any) -> int:
    """A JSON document (dict or pydantic model) written atomically; returns its size in bytes."""
    return write_atomic(path, dump_json(data))


def read_record(path: Path) -> dict:
    return json.loads(Path(path).read_text(encoding="utf-8"))


@dataclass
class RunDirClaim:
    """A claimed run folder: held under an exclusive lock until ``release()``."""

    path: Path
    created: bool
    _fd: int = -1

    def release(self) -> None:
        if self._fd >= 0:
            (self.path / LOCK_NAME).unlink(missing_ok=True)
            os.close(self._fd)  # closing drops the flock
            self._fd = -1


def next_free_dir(path: Path) -> Path:
    """``path`` itself, or the first ``path-N`` (N = 2, 3, ...) that does not exist."""
    candidate, n = path, 1
    while candidate.exists() or candidate.is_symlink():
        n += 1
        candidate = path.with_name(f"{path.name}-{n}")
    return candidate


def check_run_dir(path: Path, new: bool = False) -> None:
    """Refuse, before anything is opened, a ``--out`` that already holds something (exit 2)."""
    if new:
        return
    path = Path(path)
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        raise RunDirError(f"--out {path}: exists and is not a folder: choose another --out")
    if path.is_dir() and any(p.name != LOCK_NAME for p in path.iterdir()):
        raise RunDirError(f"--out {path}: holds files of another run already: choose another --out, "
                          "or pass --out-new to write a new folder beside it")


def _lock(path: Path, what: str = "run") -> int:
    fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise RunDirError(f"--out {path}: another {what} is writing into this folder: wait for it, "
                          "or choose another --out") from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


def lock_folder(path: Path, what: str) -> RunDirClaim:
    """An existing folder under this process's exclusive lock (a campaign folder: one campaign at a time)."""
    return RunDirClaim(path=Path(path), created=False, _fd=_lock(Path(path), what))


def claim_run_dir(path: Path, new: bool = False) -> RunDirClaim:
    """Create (or, empty, take) the run folder and lock it. ``new``: the first free ``path-N`` instead."""
    path = Path(path)
    if new:
        while True:  # mkdir is atomic: two runs racing for one name get two folders
            path = next_free_dir(path)
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.mkdir()
                break
            except FileExistsError:
                continue
        created = True
    else:
        check_run_dir(path)
        created = not path.exists()
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunDirError(f"--out {path}: cannot create the folder: {exc.strerror}") from None
    fd = _lock(path)
    if not new:
        try:
            check_run_dir(path)  # another run may have written here between the check and the lock
        except RunDirError:
            os.close(fd)
            raise
    return RunDirClaim(path=path, created=created, _fd=fd)


def check_file(path: Path, error: str | None = None, *, text_lines: bool = False,
               expected_bytes: int | None = None) -> dict:
    """One ``files.written`` entry: name, size in bytes, error (the writer's, or found here)."""
    path = Path(path)
    try:
        size = os.lstat(path).st_size
    except OSError as exc:
        return {"name": path.name, "size_bytes": None, "error": error or f"missing: {exc.strerror}"}
    if error is None and expected_bytes is not None and size != expected_bytes:
        error = f"short write: {size} of {expected_bytes} bytes on disk"
    if error is None and text_lines and size > 0:
        with path.open("rb") as f:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                error = "cut mid-line: the last line has no end"
    return {"name": path.name, "size_bytes": size, "error": error}


def file_errors(record: dict) -> list[str]:
    """``name: error`` for every file of the record that was not written whole."""
    written = (record.get("files") or {}).get("written") or []
    return [f"{f['name']}: {f['error']}" for f in written if f.get("error")]


def os_error_text(exc: BaseException) -> str:
    """An OSError as one line without the path (the entry names the file): '[Errno 28] No space left'."""
    if isinstance(exc, OSError) and exc.strerror:
        return f"[Errno {exc.errno}] {exc.strerror}" if exc.errno else exc.strerror
    return f"{type(exc).__name__}: {exc}"


class RecordLostError(FailedError):
    """record.json itself could not be written: said in one line on stderr, non-zero exit."""


ABORTED_FILES = "files not written whole"


def write_error_log(record: dict, out_dir: Path, text: str) -> None:
    """error.log (the loop's traceback) beside the record; a failure to write it is named in ``files``."""
    entry = {"name": "error.log", "size_bytes": None, "error": None}
    try:
        entry["size_bytes"] = write_atomic(Path(out_dir) / "error.log", text)
        record["files"]["error"] = "error.log"
    except OSError as exc:
        entry["error"] = os_error_text(exc)
    record["files"].setdefault("written", []).append(entry)


def _abort_on_file_errors(record: dict) -> None:
    """A record whose files are not whole is no result: verdict aborted, the files named as the reason."""
    errors = file_errors(record)
    if errors:
        record["verdict"] = "aborted"
        detail = record.setdefault("verdict_detail", {})
        detail["files"] = errors
        detail["reason"] = f"{ABORTED_FILES}: " + "; ".join(errors)


def _typed(record: dict) -> Any:
    """The record through its model (trial/records.py); a mismatch is noted in it, never loses it."""
    from pydantic import ValidationError

    from .records import RECORD_VERSION, TrialRecord

    record.setdefault("version", RECORD_VERSION)
    plain = to_jsonable(record)
    try:
        return TrialRecord.model_validate(plain).as_dict()
    except ValidationError as exc:
        return {**plain, "record_model_error": str(exc).splitlines()[0]}


def _write_record(out_dir: Path, record: dict, exit_code: int) -> None:
    try:
        write_json_atomic(Path(out_dir) / "record.json", _typed(record))
    except (OSError, ValueError, TypeError) as exc:
        safe = record.get("safe_stop") or {}
        raise RecordLostError(
            f"{Path(out_dir) / 'record.json'}: not written: {os_error_text(exc)}; the trial ended "
            f"({record.get('stop_reason', 'completed')}, safe stop problems: {safe.get('problems') or 'none'})",
            exit_code or 1) from None


def _read_signals(out_dir: Path, entry: dict) -> dict | None:
    """signals.csv read back for metrics and plots; a file that cannot be read is named, not raised."""
    import numpy as np

    from ..runtime.signals import read_signals

    path = Path(out_dir) / "signals.csv"
    if entry.get("size_bytes") is None:
        return None
    try:
        sig = read_signals(path)
    except Exception as exc:  # a file cut mid-row: numpy says which line
        entry["error"] = entry.get("error") or f"unreadable: {exc}"
        return None
    return sig if sig.get("t_s") is not None and np.size(sig["t_s"]) >= 2 else None


def write_outputs(record: dict, out_dir: Path, *, recorder: Any, trace: Any, metrics: Any, verdict: Any,
                  plots: Any, exit_code: int) -> int:
    """Check signals and trace, compute metrics and verdict, write the record, then the plots; return the
    exit code (non-zero when any file is not whole). ``metrics``/``verdict``/``plots`` are the runner's."""
    out_dir = Path(out_dir)
    written = record["files"].setdefault("written", [])
    sig_entry: dict = {}
    if recorder is not None:  # None: the trial stopped before its loop (bring-up), no signals were due
        sig_entry = check_file(out_dir / "signals.csv", recorder.error, text_lines=True,
                               expected_bytes=None if recorder.error else recorder.bytes_written)
        written.insert(0, sig_entry)
    if trace is not None:
        written.insert(1, check_file(trace.path, trace.error, text_lines=trace.path.suffix.lower() == ".log"))
    sig = _read_signals(out_dir, sig_entry) if recorder is not None else None
    record["metrics"] = metrics(sig) if sig is not None else None
    record["verdict"], record["verdict_detail"] = verdict(record)
    _abort_on_file_errors(record)
    _write_record(out_dir, record, exit_code)
    if plots is not None and sig is not None:
        done: list[Path] = []
        try:
            plots(sig, done)
        except Exception as exc:  # a full disk or a size limit while plotting: named, never a traceback
            name = Path(getattr(exc, "filename", None) or "plots").name
            written.append({"name": name, "size_bytes": None, "error": os_error_text(exc)})
        record["files"]["plots"] = [p.name for p in done]
        written.extend(check_file(p) for p in done)
        _abort_on_file_errors(record)
        _write_record(out_dir, record, exit_code)
    if file_errors(record):
        return exit_code or 1
    return 1 if exit_code == 0 and record["verdict"] == "fail" else exit_code
