"""What a report is made of: a trial or campaign folder read from disk, and the value formatting all formats share."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..campaign.plan import CAMPAIGN_FILE, CampaignError
from ..campaign.summary import METRIC_COLUMNS, campaign_entries, summarize
from ..errors import InputError
from ..trial.records import RecordFileError, TrialRecord, load_record

COLUMN_LABELS = {"mean_abs_slip": "|λ̄|", "distance_rad": "dist [rad]", "iae": "IAE [rad/s]", "meaci": "MEACI [Nm]",
                 "iae_paper": "IAE (Eq. 42)", "meaci_nominal": "MEACI (Eq. 41, x τ_nom)"}


class ReportError(InputError):
    """A folder that cannot be reported on (one line, exit code 2)."""


@dataclass
class TrialEntry:
    name: str
    plan: dict
    record: TrialRecord | None
    dir: Path
    set_aside: list[str] = field(default_factory=list)


@dataclass
class ReportData:
    kind: str  # "trial" | "campaign"
    root: Path
    entries: list[TrialEntry]
    summary: dict | None
    campaign: dict | None


def _plan_of_record(name: str, rec: TrialRecord) -> dict:
    return {"name": name, "setup": rec.setup, "ctrl": rec.controller, "scenario_name": rec.scenario,
            "surface_case": rec.surface_case}


def load(folder: Path) -> ReportData:
    """A campaign folder (campaign.json) or a trial folder (record.json)."""
    root = Path(folder)
    if not root.is_dir():
        raise ReportError(f"{root}: not a folder: expected a trial folder (record.json) or a campaign folder "
                          f"({CAMPAIGN_FILE})")
    if (root / CAMPAIGN_FILE).is_file():
        try:  # both read through their models: a broken campaign.json or record is one line
            doc, pairs = campaign_entries(root)
        except CampaignError as exc:
            raise ReportError(str(exc)) from None
        entries = [TrialEntry(name=p["name"], plan=p, record=TrialRecord.of(r) if r is not None else None,
                              dir=root / p["dir"], set_aside=p.get("set_aside", [])) for p, r in pairs]
        return ReportData("campaign", root, entries, summarize(pairs), doc)
    if (root / "record.json").is_file():
        try:
            rec = load_record(root / "record.json")
        except RecordFileError as exc:
            raise ReportError(str(exc)) from None
        return ReportData("trial", root, [TrialEntry(root.name, _plan_of_record(root.name, rec), rec, root)],
                          None, None)
    raise ReportError(f"{root}: expected a trial folder (record.json) or a campaign folder ({CAMPAIGN_FILE}), "
                      "found neither")


def fmt(v: object, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int | float):
        f = float(v)
        if not math.isfinite(f):
            return "–"
        return f"{f:.{digits}g}" if abs(f) < 1e5 else f"{f:.3e}"
    return str(v)


def surface_label(cell: dict) -> str:
    return cell["surface_case"] if cell["surface_case"] != "other" else cell["scenario"]


def matrix_rows(summary: dict) -> tuple[list[str], list[list[str]]]:
    """Table 7 layout: one row per controller × surface, per setup the four metrics (measured / paper)."""
    header = ["ctrl", "surface"]
    for s in summary["setups"]:
        header += [f"{s} {COLUMN_LABELS[c]}" for c in METRIC_COLUMNS]
    by = {(c["ctrl"], c["scenario"], c["setup"]): c for c in summary["cells"]}
    rows = []
    for ctrl in summary["ctrls"]:
        for scn in summary["scenarios"]:
            row = [ctrl, scn["surface_case"] if scn["surface_case"] != "other" else scn["name"]]
            for s in summary["setups"]:
                cell = by.get((ctrl, scn["name"], s))
                for col in METRIC_COLUMNS:
                    if cell is None:
                        row.append("")
                        continue
                    paper = (cell.get("paper") or {}).get(col)
                    row.append(f"{fmt(cell.get(col))} ({fmt(paper)})")
            rows.append(row)
    return header, rows


def bounds(lim: dict) -> str:
    from ..trial.verdict import describe_bounds

    return describe_bounds(lim)


def step_answers(rec: TrialRecord) -> list[dict]:
    steps = rec.operator_steps or {}
    return [*(steps.get("before") or []), *(steps.get("after") or [])]
