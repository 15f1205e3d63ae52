"""campaign.json and its summary as typed models: written and read only through them.

campaign.json is untrusted input on ``--resume`` (it may have been edited, cut, or written by a newer
crawlerbench): it is read through ``load_campaign_file``, which refuses in one line
``FILE: field: expected ..., found ...`` (exit 2) anything that is not JSON, has a wrong type, misses a
field, comes from a newer version, or names a trial folder that is not plainly inside the campaign
(``..``, an absolute path; ``check_inside`` also refuses a symlink that leads out of it).
"""

from __future__ import annotations

import json
from pathlib import Path, PurePosixPath
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..config.loader import format_validation_error
from .plan import CAMPAIGN_FILE, CampaignError, PlannedTrial

CAMPAIGN_KIND = "crawlerbench-campaign"
CAMPAIGN_VERSION = 1  # raise when a field changes meaning; readers refuse a newer one in one line

TrialStatus = Literal["pending", "running", "finished"]


class _Open(BaseModel):
    """Fields of today's files are typed; fields a newer writer or another lane adds are kept as they are."""

    model_config = ConfigDict(extra="allow")


def _plain_relative(value: str, what: str) -> str:
    p = PurePosixPath(value)
    if not value or p.is_absolute() or "\\" in value or any(part in ("..", "") for part in value.split("/")):
        raise ValueError(f"a {what} inside the campaign folder (relative, no '..')")
    return value


class Matrix(_Open):
    setups: list[str]
    ctrls: list[str]
    scenarios: list[str]
    repeat: int = Field(ge=1)
    seed: int
    duration_s: float | None


class Session(_Open):
    started_at: str
    resume: bool
    no_input: bool
    finished_at: str | None = None


class CampaignTrial(_Open):
    """One planned trial and how it went (PlannedTrial's fields, then its status)."""

    index: int = Field(ge=1)
    name: str
    setup: str
    ctrl: str
    scenario: str
    scenario_name: str
    surface_case: str
    repeat: int = Field(ge=1)
    seed: int
    duration_s: float = Field(gt=0)
    dir: str
    status: TrialStatus
    verdict: str | None = None
    stop_reason: str | None = None
    exit_code: int | None = None
    wall_s: float | None = None
    set_aside: list[str] = Field(default_factory=list)
    started_at: str | None = None
    finished_at: str | None = None

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v or "/" in v or "\\" in v or v in (".", ".."):
            raise ValueError("a folder name (no '/', not '.' or '..')")
        return v

    @field_validator("dir")
    @classmethod
    def _dir(cls, v: str) -> str:
        return _plain_relative(v, "folder")

    def planned(self) -> PlannedTrial:
        return PlannedTrial(**{k: getattr(self, k) for k in PlannedTrial.__dataclass_fields__})


class SummaryCell(_Open):
    ctrl: str
    scenario: str
    surface_case: str
    setup: str
    trials: list[str]
    verdicts: list[str]
    n: int
    aborted: int
    paper: dict[str, float] | None = None
    paper_note: str | None = None


class Summary(_Open):
    """The campaign summary (campaign/summary.py: summarize): cells, energy, orderings."""

    setups: list[str]
    ctrls: list[str]
    scenarios: list[dict[str, str]]
    columns: list[str]
    cells: list[SummaryCell]
    energy: dict
    orderings: list[dict]


class CampaignFile(BaseModel):
    """campaign.json: the plan, each trial's status, the sessions, the summary."""

    model_config = ConfigDict(extra="allow", validate_assignment=True)

    kind: Literal["crawlerbench-campaign"] = CAMPAIGN_KIND
    version: int = Field(default=CAMPAIGN_VERSION, ge=1)
    created_at: str
    updated_at: str
    matrix: Matrix
    plant: str
    fast: bool
    profile: str | None
    status: str
    message: str
    sessions: list[Session]
    trials: list[CampaignTrial]
    summary: Summary | None = None

    def trial(self, name: str) -> CampaignTrial:
        return next(t for t in self.trials if t.name == name)


def _first_line(file: Path, err: ValidationError) -> str:
    lines = format_validation_error(str(file), err)
    more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
    return lines[0] + more


def parse_campaign(file: Path, raw: str) -> CampaignFile:
    """campaign.json text to the model; CampaignError (one line, exit 2) for anything else."""
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise CampaignError(f"{file}: not valid JSON (line {exc.lineno}, column {exc.colno}): {exc.msg}") from None
    if not isinstance(doc, dict):
        raise CampaignError(f"{file}: (top level): expected a JSON object, found {type(doc).__name__}")
    if doc.get("kind") != CAMPAIGN_KIND:
        raise CampaignError(f"{file}: kind: expected {CAMPAIGN_KIND!r}, found {doc.get('kind')!r}")
    version = doc.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version > CAMPAIGN_VERSION:
        raise CampaignError(f"{file}: version: expected {CAMPAIGN_VERSION} or older (this crawlerbench), found "
                            f"{version}: written by a newer crawlerbench, use that one")
    try:
        model = CampaignFile.model_validate(doc)
    except ValidationError as exc:
        raise CampaignError(_first_line(file, exc)) from None
    names = [t.name for t in model.trials]
    if len(set(names)) != len(names):
        raise CampaignError(f"{file}: trials: expected each trial name once, found a repeated one")
    return model


def load_campaign_file(folder: Path) -> CampaignFile:
    """Read DIR/campaign.json through the model (a folder or a symlink there is refused too)."""
    file = Path(folder) / CAMPAIGN_FILE
    if file.is_symlink() or not file.is_file():
        raise CampaignError(f"{file}: expected a campaign file, found "
                            f"{'a symlink' if file.is_symlink() else 'a folder' if file.is_dir() else 'nothing'}")
    try:
        raw = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"{file}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    return parse_campaign(file, raw)


def check_inside(folder: Path, doc: CampaignFile) -> None:
    """Every trial folder resolves inside the campaign folder, through symlinks too; refused before anything moves."""
    root = Path(folder).resolve()
    for i, t in enumerate(doc.trials):
        path = Path(folder) / t.dir
        real = path.resolve()
        if path.is_symlink() or not real.is_relative_to(root) or real == root:
            raise CampaignError(f"{Path(folder) / CAMPAIGN_FILE}: trials.{i}.dir: expected a folder inside "
                                f"the campaign folder, found {t.dir!r} (leads to {real})")
