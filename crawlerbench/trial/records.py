"""record.json as a typed model: written and read through it, field-compatible with the files of before.

Every field the runner writes is typed here; a field another writer adds is kept as it is
(``extra="allow"``), so a record read and written again loses nothing. Records written before the
``version`` field are version 1; a newer version is refused in one line (``RecordFileError``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..config.loader import format_validation_error
from ..errors import InputError

RECORD_VERSION = 1

Verdict = Literal["pass", "fail", "aborted"]


class RecordFileError(InputError, ValueError):
    """A record.json that cannot be read as a record (one line ``FILE: field: expected ..., found ...``)."""


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow")


class WrittenFile(_Open):
    """One file of the run as found on disk after it: its size, and what cut it (None: whole)."""

    name: str
    size_bytes: int | None
    error: str | None = None


class Files(_Open):
    signals: str = "signals.csv"
    trace: str | None = None
    plots: list[str] | None = None
    error: str | None = None
    written: list[WrittenFile] = Field(default_factory=list)

    def errors(self) -> list[str]:
        return [f"{f.name}: {f.error}" for f in self.written if f.error]


class SafeStop(_Open):
    confirmed: dict[str, Any] | list[Any] = Field(default_factory=dict)  # per node ID (JSON keys are strings)
    final_state: dict[str, Any] = Field(default_factory=dict)
    problems: list[str] = Field(default_factory=list)


class BusInfo(_Open):
    interface: str
    channel: str | None = None
    bitrate: int | None = None


class SourceFile(_Open):
    name: str | None = None
    path: str | None = None
    sha256: str | None = None


class TrialRecord(_Open):
    """record.json: what ran, on what, how it went, and why it stopped."""

    version: int = Field(default=RECORD_VERSION, ge=1)
    setup: str
    controller: str
    scenario: str
    surface_case: str = "other"
    plant: str
    bus: BusInfo | None = None
    rate_hz: float | None = None
    bus_load_worst: float | None = None
    duration_s: float | None = None
    fast: bool = False
    seed: int = 0
    torque_limit_nm: dict[str, Any] | None = None  # {value, source}: the setup's limit this run had
    started_at: str | None = None
    finished_at: str | None = None
    operator: str | None = None
    station: str | None = None
    software: dict[str, str] = Field(default_factory=dict)
    profile: SourceFile | None = None
    scenario_file: SourceFile | None = None
    files: Files = Field(default_factory=Files)
    cycles: int = 0
    stop_reason: str = "completed"
    stop_detail: str | None = None
    stop_path: list[str] | str | None = None
    sync_at_stop: int | None = None
    signals_lost: int = 0
    safe_stop: SafeStop | None = None
    operator_steps: dict[str, list[dict[str, Any]]] | None = None
    sim_final: dict[str, Any] | None = None
    loop: dict[str, Any] = Field(default_factory=dict)
    metrics: dict[str, Any] | None = None
    verdict: Verdict
    verdict_detail: dict[str, Any] = Field(default_factory=dict)

    @classmethod
    def of(cls, record: TrialRecord | dict) -> TrialRecord:
        """A record as the model (a dict from a runner or a test is validated)."""
        if isinstance(record, TrialRecord):
            return record
        from .record import to_jsonable  # the runner's dict holds numpy numbers and int node keys

        return cls.model_validate(to_jsonable(record))

    def as_dict(self) -> dict:
        """The record as written: its own fields only (no defaults added to an older file)."""
        return self.model_dump(mode="json", exclude_unset=True)


def parse_record(file: Path | str, raw: str) -> TrialRecord:
    """record.json text to the model; RecordFileError (one line) for anything else."""
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise RecordFileError(f"{file}: not valid JSON (line {exc.lineno}, column {exc.colno}): {exc.msg}") from None
    if not isinstance(doc, dict):
        raise RecordFileError(f"{file}: (top level): expected a JSON object, found {type(doc).__name__}")
    version = doc.get("version", RECORD_VERSION)
    if isinstance(version, int) and not isinstance(version, bool) and version > RECORD_VERSION:
        raise RecordFileError(f"{file}: version: expected {RECORD_VERSION} or older (this crawlerbench), found "
                              f"{version}: written by a newer crawlerbench, use that one")
    try:
        return TrialRecord.model_validate(doc)
    except ValidationError as exc:
        lines = format_validation_error(str(file), exc)
        raise RecordFileError(lines[0] + (f" (and {len(lines) - 1} more)" if len(lines) > 1 else "")) from None


def load_record(path: Path) -> TrialRecord:
    """Read record.json through the model."""
    path = Path(path)
    try:
        raw = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordFileError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    return parse_record(path, raw)
