"""A campaign's summary: Table 7-style cells from the trials' records, the paper's numbers beside them,
and the orderings the paper claims."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from ..clock import utc_now_iso as now_iso
from ..trial.record import write_json_atomic
from ..trial.records import RecordFileError, TrialRecord, load_record
from .files import CampaignFile, check_inside, load_campaign_file
from .plan import CAMPAIGN_FILE, CampaignError

# Table 7's |λ̄|, dist, IAE, MEACI in the paper's units (trial/metrics.py: Eq. 42 as printed, Eq. 41 in units of
# the nominal torque), so the paper's number stands beside ours only where the units agree
METRIC_COLUMNS = ("mean_abs_slip", "distance_rad", "iae_paper", "meaci_nominal")

# Paper Table 7 (model.md §9): (controller, surface) -> setup -> (|λ̄|, distance rad, IAE, MEACI)
PAPER_TABLE7: dict[tuple[str, str], dict[str, tuple[float, float, float, float]]] = {
    ("open-loop", "NOM"): {"2wd": (0.73, 0.25, 1.38, 1.08), "3wd": (0.64, 0.80, 2.06, 2.56)},
    ("open-loop", "S1"): {"2wd": (0.89, 0.29, 1.30, 0.92), "3wd": (0.30, 1.43, 2.32, 4.12)},
    ("open-loop", "S2"): {"3wd": (0.70, 0.27, 3.32, 2.25)},
    ("pid", "NOM"): {"2wd": (0.66, 0.40, 1.36, 1.65), "3wd": (0.18, 1.27, 0.30, 3.38)},
    ("pid", "S1"): {"2wd": (0.78, 0.49, 2.46, 3.32), "3wd": (0.24, 1.55, 0.24, 3.96)},
    ("pid", "S2"): {"3wd": (0.70, 1.10, 0.37, 2.31)},
    ("slip", "NOM"): {"2wd": (0.69, 0.38, 2.32, 2.32), "3wd": (0.60, 1.30, 0.41, 3.19)},
    ("slip", "S1"): {"2wd": (0.83, 0.40, 3.38, 4.40), "3wd": (0.63, 1.47, 0.44, 3.44)},
    ("slip", "S2"): {"3wd": (0.59, 0.20, 1.20, 0.53)},
}


PAPER_ENERGY_2WD_VS_3WD_PCT = -7.04  # "2wd used 7.04 % less energy per rad than 3wd, ignoring S2"


PAPER_NOTES = {("2wd", "S2"): "the paper has no 2wd S2 trials: 2wd could not start on S2 (Section 8.2.2)"}


def _mean(values: list[float | None]) -> float | None:
    vals = [float(v) for v in values if isinstance(v, int | float) and math.isfinite(float(v))]
    return sum(vals) / len(vals) if vals else None


def summarize(entries: Sequence[tuple[dict, dict | None]]) -> dict:
    """Table 7 cells (controller × surface × setup, repeats averaged) from (planned trial, record) pairs."""
    setups: list[str] = []
    ctrls: list[str] = []
    scenarios: list[dict] = []
    cells: dict[tuple[str, str, str], dict] = {}
    for plan, rec in entries:
        setup, ctrl, scn = plan["setup"], plan["ctrl"], plan["scenario_name"]
        if setup not in setups:
            setups.append(setup)
        if ctrl not in ctrls:
            ctrls.append(ctrl)
        if scn not in [s["name"] for s in scenarios]:
            scenarios.append({"name": scn, "surface_case": plan["surface_case"]})
        cell = cells.setdefault((ctrl, scn, setup), {
            "ctrl": ctrl, "scenario": scn, "surface_case": plan["surface_case"], "setup": setup,
            "trials": [], "verdicts": [], "_m": []})
        cell["trials"].append(plan["name"])
        typed = TrialRecord.of(rec) if rec else None
        cell["verdicts"].append(typed.verdict if typed else "not run")
        # an aborted trial's metrics cover only part of the trial: counted, but kept out of the averages
        if typed and typed.metrics and typed.verdict in ("pass", "fail"):
            cell["_m"].append(typed.metrics)
    out_cells = []
    for cell in cells.values():
        ms = cell.pop("_m")
        cell["n"] = len(ms)
        cell["aborted"] = sum(1 for v in cell["verdicts"] if v == "aborted")
        for key in (*METRIC_COLUMNS, "iae", "meaci", "energy_per_rad", "energy_j"):
            cell[key] = _mean([m.get(key) for m in ms])
        paper = PAPER_TABLE7.get((cell["ctrl"], cell["surface_case"]), {}).get(cell["setup"])
        cell["paper"] = dict(zip(METRIC_COLUMNS, paper, strict=True)) if paper else None
        cell["paper_note"] = PAPER_NOTES.get((cell["setup"], cell["surface_case"]))
        out_cells.append(cell)
    summary = {"setups": setups, "ctrls": ctrls, "scenarios": scenarios, "columns": list(METRIC_COLUMNS),
               "cells": out_cells}
    summary["energy"] = energy_comparison(out_cells)
    summary["orderings"] = orderings(out_cells, paper=paper_cells())
    return summary


def paper_cells() -> list[dict]:
    """Table 7 as summary cells, so the orderings can be checked on the paper's own numbers."""
    return [{"ctrl": c, "scenario": s, "surface_case": s, "setup": setup,
             **dict(zip(METRIC_COLUMNS, vals, strict=True))}
            for (c, s), per in PAPER_TABLE7.items() for setup, vals in per.items()]


def energy_comparison(cells: Sequence[dict]) -> dict:
    """Energy per radian per setup and the 2wd vs 3wd difference, NOM and S1 only (as the paper)."""
    by = {(c["ctrl"], c["scenario"], c["setup"]): c for c in cells}
    pairs = [(by[(c, s, "2wd")], by[(c, s, "3wd")]) for (c, s, setup) in by
             if setup == "2wd" and (c, s, "3wd") in by and by[(c, s, "2wd")]["surface_case"] in ("NOM", "S1")]
    pairs = [(a, b) for a, b in pairs if a.get("energy_per_rad") is not None and b.get("energy_per_rad") is not None]
    e2 = _mean([a["energy_per_rad"] for a, _ in pairs])
    e3 = _mean([b["energy_per_rad"] for _, b in pairs])
    per_setup: dict[str, dict[str, float | None]] = {}
    for c in cells:
        per_setup.setdefault(c["setup"], {})[c["scenario"]] = _mean(
            [x.get("energy_per_rad") for x in cells if x["setup"] == c["setup"] and x["scenario"] == c["scenario"]])
    return {
        "definition": "mean over the controller x surface cells on NOM and S1 that both setups ran of "
                      "energy_j / |distance_rad| (J/rad); difference = (2wd - 3wd) / 3wd",
        "mean_2wd_j_per_rad": e2, "mean_3wd_j_per_rad": e3, "cells_compared": len(pairs),
        "difference_2wd_vs_3wd_pct": (100.0 * (e2 - e3) / e3) if (e2 is not None and e3) else None,
        "paper_pct": PAPER_ENERGY_2WD_VS_3WD_PCT, "per_setup_and_scenario": per_setup,
    }


ORDERING_CLAIMS = (
    ("3wd-further", "3wd travels further than 2wd", "distance_rad"),
    ("3wd-tracks-better", "3wd tracks better than 2wd (lower IAE)", "iae_paper"),
    ("open-loop-worst", "open loop tracks worst (highest IAE of the controllers)", "iae_paper"),
    ("slip-most-effort", "slip control costs more effort than PID (higher MEACI)", "meaci_nominal"),
)


def _status(held: int, total: int) -> str:
    if total == 0:
        return "not tested"
    if held == total:
        return "holds"
    return "holds mostly" if held * 2 > total else "does not hold"


def _compare(cells: Sequence[dict]) -> dict[str, list[dict]]:
    by = {(c["ctrl"], c["scenario"], c["setup"]): c for c in cells}
    out: dict[str, list[dict]] = {cid: [] for cid, _, _ in ORDERING_CLAIMS}

    def val(c: dict | None, key: str) -> float | None:
        v = c.get(key) if c else None
        return float(v) if isinstance(v, int | float) and math.isfinite(float(v)) else None

    for (ctrl, scn, setup), c in by.items():
        if setup != "2wd":
            continue
        other = by.get((ctrl, scn, "3wd"))
        where = f"{ctrl} · {c['surface_case'] if c['surface_case'] != 'other' else scn}"
        d2, d3 = val(c, "distance_rad"), val(other, "distance_rad")
        if d2 is not None and d3 is not None:
            out["3wd-further"].append({"where": where, "a": d3, "b": d2, "holds": d3 > d2,
                                       "text": f"3wd {d3:.3g} rad vs 2wd {d2:.3g} rad"})
        i2, i3 = val(c, "iae_paper"), val(other, "iae_paper")
        if i2 is not None and i3 is not None:
            out["3wd-tracks-better"].append({"where": where, "a": i3, "b": i2, "holds": i3 < i2,
                                             "text": f"3wd {i3:.3g} vs 2wd {i2:.3g}"})
    groups = sorted({(c["scenario"], c["setup"]) for c in cells})
    for scn, setup in groups:
        here = {ctrl: c for (ctrl, s, st), c in by.items() if s == scn and st == setup}
        case = next(iter(here.values()))["surface_case"]
        where = f"{setup} · {case if case != 'other' else scn}"
        ol = val(here.get("open-loop"), "iae_paper")
        rest = {k: val(c, "iae_paper") for k, c in here.items()
                if k != "open-loop" and val(c, "iae_paper") is not None}
        if ol is not None and rest:
            worst_other = max(rest.values())
            out["open-loop-worst"].append({"where": where, "a": ol, "b": worst_other, "holds": ol > worst_other,
                                           "text": f"open loop {ol:.3g} vs "
                                                   + ", ".join(f"{k} {v:.3g}" for k, v in rest.items())})
        ms, mp = val(here.get("slip"), "meaci_nominal"), val(here.get("pid"), "meaci_nominal")
        if ms is not None and mp is not None:
            out["slip-most-effort"].append({"where": where, "a": ms, "b": mp, "holds": ms > mp,
                                            "text": f"slip {ms:.4g} vs PID {mp:.4g} (x nominal torque)"})
    return out


def orderings(cells: Sequence[dict], paper: Sequence[dict] | None = None) -> list[dict]:
    """Which of the paper's orderings hold in these cells: per comparison and overall, computed."""
    got = _compare(cells)
    ref = _compare(paper) if paper is not None else {}
    result = []
    for cid, claim, metric in ORDERING_CLAIMS:
        comps = got[cid]
        held = sum(1 for c in comps if c["holds"])
        row = {"id": cid, "claim": claim, "metric": metric, "held": held, "total": len(comps),
               "status": _status(held, len(comps)), "comparisons": comps}
        if cid in ref:
            p_held = sum(1 for c in ref[cid] if c["holds"])
            row["paper"] = {"held": p_held, "total": len(ref[cid]), "status": _status(p_held, len(ref[cid]))}
        result.append(row)
    return result


def campaign_entries(campaign_dir: Path) -> tuple[dict, list[tuple[dict, dict | None]]]:
    """campaign.json (read through its model: untrusted) and, per planned trial, its record on disk (None
    when it has none yet). Plain dicts, as the report reads them."""
    campaign_dir = Path(campaign_dir)
    doc = load_campaign_file(campaign_dir)
    check_inside(campaign_dir, doc)
    entries: list[tuple[dict, dict | None]] = []
    for t in doc.trials:
        rec_path = campaign_dir / t.dir / "record.json"
        try:
            rec = load_record(rec_path).as_dict() if rec_path.is_file() else None
        except RecordFileError as exc:
            raise CampaignError(str(exc)) from None
        entries.append((t.model_dump(mode="json"), rec))
    return doc.model_dump(mode="json"), entries


def rebuild_summary(campaign_dir: Path) -> dict:
    """Recompute the summary from the records on disk and store it in campaign.json."""
    doc, entries = campaign_entries(campaign_dir)
    model = CampaignFile.model_validate(doc)
    summary = summarize(entries)
    model.summary = summary  # validated into the Summary model on assignment
    model.updated_at = now_iso()
    write_json_atomic(Path(campaign_dir) / CAMPAIGN_FILE, model)
    return summary
