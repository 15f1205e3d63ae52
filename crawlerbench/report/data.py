"""What a report is made of: a trial or campaign folder read from disk, and the value formatting all formats share."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..campaign.plan import CAMPAIGN_FILE, CampaignError
from ..campaign.summary import METRIC_COLUMNS, campaign_entries, summarize
from ..trial.record import read_record

COLUMN_LABELS = {"mean_abs_slip": "|λ̄|", "distance_rad": "dist [rad]", "iae": "IAE [rad/s]", "meaci": "MEACI [Nm]",
                 "iae_paper": "IAE (Eq. 42)", "meaci_nominal": "MEACI (Eq. 41, x τ_nom)"}


class ReportError(Exception):
    """A folder that cannot be reported on (one line, exit code 2)."""


@dataclass
class TrialEntry:
    name: str
    plan: dict
    record: dict | None
    dir: Path
    set_aside: list[str] = field(default_factory=list)


@dataclass
class ReportData:
    kind: str  # "trial" | "campaign"
    root: Path
    entries: list[TrialEntry]
    summary: dict | None
    campaign: dict | None


def _read_json(path: Path) -> dict:
    try:
        return read_record(path)
    except json.JSONDecodeError as exc:
        raise ReportError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}): {exc.msg}") from None
    except OSError as exc:
        raise ReportError(f"{path}: cannot read: {exc.strerror}") from None


def _plan_of_record(name: str, rec: dict) -> dict:
    return {"name": name, "setup": rec.get("setup"), "ctrl": rec.get("controller"),
            "scenario_name": rec.get("scenario"), "surface_case": rec.get("surface_case", "other")}


def load(folder: Path) -> ReportData:
    """A campaign folder (campaign.json) or a trial folder (record.json)."""
    root = Path(folder)
    if not root.is_dir():
        raise ReportError(f"{root}: not a folder: expected a trial folder (record.json) or a campaign folder "
                          f"({CAMPAIGN_FILE})")
    if (root / CAMPAIGN_FILE).is_file():
        _read_json(root / CAMPAIGN_FILE)
        for t in _read_json(root / CAMPAIGN_FILE).get("trials", []):
            rp = root / t["dir"] / "record.json"
            if rp.is_file():
                _read_json(rp)
        try:
            doc, pairs = campaign_entries(root)
        except CampaignError as exc:  # campaign.json or a record that cannot be read: one line
            raise ReportError(str(exc)) from None
        entries = [TrialEntry(name=p["name"], plan=p, record=r, dir=root / p["dir"], set_aside=p.get("set_aside", []))
                   for p, r in pairs]
        return ReportData("campaign", root, entries, summarize(pairs), doc)
    if (root / "record.json").is_file():
        rec = _read_json(root / "record.json")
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


def step_answers(rec: dict) -> list[dict]:
    steps = rec.get("operator_steps") or {}
    return [*(steps.get("before") or []), *(steps.get("after") or [])]
