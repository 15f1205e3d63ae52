"""The report's content, built once from a trial or campaign folder, then rendered three ways.

markdown.py, html.py (a Jinja2 template) and junit.py only lay these sections out: none of them
reads a record, so report.md, report.html and junit.xml always say the same thing. Every value is
formatted here (``fmt``), so the three agree to the digit.
"""

from __future__ import annotations

import datetime as dt
import json
import os
from dataclasses import dataclass, field

from ..campaign.summary import METRIC_COLUMNS
from ..clock import utc_now_iso
from ..trial.records import TrialRecord
from .data import ReportData, TrialEntry, bounds, fmt, matrix_rows, step_answers, surface_label

NOT_RUN = "not run"
SIMULATOR_CAVEAT = ("IAE and MEACI in the paper's units (Eq. 42 as printed, Eq. 41 in units of the nominal torque: "
                    "trial/metrics.py). A simulator is not expected to hit the lab's numbers; the orderings below "
                    "are the check that model and controllers are plausible.")


@dataclass
class Table:
    """A table of formatted cells; ``cls`` names it (HTML class, and what tests and CSS select)."""

    cls: str
    header: list[str]
    rows: list[list[str]]


@dataclass
class SummarySection:
    """A campaign's Table 7 matrix, energy comparison and the paper's orderings."""

    matrix: Table
    aborted: list[str]
    notes: list[str]
    energy: Table
    energy_definition: str
    orderings: Table
    comparisons: list[str]  # one line per ordering: every comparison with ✓ / ✗
    caveat: str = SIMULATOR_CAVEAT


@dataclass
class TrialSection:
    """One trial: what ran, its verdict with the limits, metrics, timing, the operator's answers."""

    entry: TrialEntry
    name: str
    verdict: str  # pass | fail | aborted | not run
    reason: str
    stop_reason: str
    classname: str
    time_s: float
    ran: bool = False
    what: str = ""
    started_at: str = ""
    stop: str = ""
    stop_path: str = ""
    tables: list[Table] = field(default_factory=list)
    set_aside: list[str] = field(default_factory=list)
    plots: list[str] = field(default_factory=list)  # paths relative to the report's folder
    failed_limits: list[str] = field(default_factory=list)
    detail_json: str = ""


@dataclass
class Report:
    kind: str  # "trial" | "campaign"
    folder: str
    title: str
    facts: list[str]
    summary: SummarySection | None
    trials: list[TrialSection]
    started_at: str
    host: str
    properties: list[tuple[str, str]]


def summary_section(summary: dict) -> SummarySection:
    header, rows = matrix_rows(summary)
    e = summary.get("energy") or {}
    energy = Table("energy", ["2wd [J/rad]", "3wd [J/rad]", "cell pairs (NOM, S1)", "2wd vs 3wd [%]", "paper [%]"],
                   [[fmt(e.get("mean_2wd_j_per_rad"), 4), fmt(e.get("mean_3wd_j_per_rad"), 4),
                     fmt(e.get("cells_compared", 0)), fmt(e.get("difference_2wd_vs_3wd_pct")),
                     fmt(e.get("paper_pct"))]])
    orderings, comparisons = [], []
    for o in summary.get("orderings", []):
        p = o.get("paper") or {}
        orderings.append([o["claim"], o["status"], f"{o['held']}/{o['total']}",
                          f"{p.get('status', '–')} ({p.get('held', 0)}/{p.get('total', 0)})"])
        comparisons.append(f"{o['claim']}: " + ("; ".join(
            f"{c['where']} {'✓' if c['holds'] else '✗'} {c['text']}" for c in o["comparisons"])
            or "nothing to compare in this run"))
    return SummarySection(
        matrix=Table("matrix", header, rows),
        aborted=[f"{c['ctrl']} {surface_label(c)} {c['setup']}" for c in summary["cells"] if c.get("aborted")],
        notes=sorted({c["paper_note"] for c in summary["cells"] if c.get("paper_note")}),
        energy=energy, energy_definition=str(e.get("definition", "")),
        orderings=Table("orderings", ["ordering", "this run", "held", "paper's Table 7"], orderings),
        comparisons=comparisons)


def answer_text(a: dict) -> str:
    """An operator's answer to a step as one phrase, with where it came from."""
    v = a.get("answer")
    if a.get("kind") == "confirm":
        text = "confirmed" if v else "not confirmed"
    elif a.get("kind") == "value":
        text = f"{fmt(v, 6)} {a.get('unit') or ''}".strip() if v is not None else "–"
    elif a.get("kind") == "yes-no":
        text = "–" if v is None else ("yes" if v else "no")
    else:
        text = str(v) if v else "–"
    src = a.get("source")
    if src == "carried":
        return f"{text} (carried from {a.get('carried_from') or 'the previous trial'})"
    return f"{text} ({src})" if src else text


def _limit_row(lim: dict) -> list[str]:
    margin = f"{fmt(lim['margin'], 3)} {lim['unit']}"
    if lim.get("margin_rel") is not None:
        margin += f" ({fmt(100 * lim['margin_rel'], 3)} %)"
    return [lim["metric"], bounds(lim), f"{fmt(lim['measured'], 4)} {lim['unit']}", margin,
            "pass" if lim["passed"] else "FAIL", str(lim.get("source", ""))]


def _trial_tables(rec: TrialRecord) -> list[Table]:
    limits = rec.verdict_detail.get("limits") or []
    m = rec.metrics or {}
    loop = rec.loop
    sched = loop.get("scheduler") or {}
    tables = [Table("limits", ["metric", "limit", "measured", "margin", "result", "source"],
                    [_limit_row(lim) for lim in limits])] if limits else []
    tables.append(Table("metrics", ["distance [rad]", "|λ̄|", "IAE [rad/s]", "MEACI [Nm]", "energy [J]",
                                    "energy/rad [J/rad]"],
                        [[fmt(m.get(k), 4) for k in (*METRIC_COLUMNS, "energy_j", "energy_per_rad")]]))
    tables.append(Table("timing", ["lateness p50 [ms]", "p99 [ms]", "max [ms]", "overruns", "cycles", "scheduler",
                                   "signals lost"],
                        [[fmt(loop.get("lateness_p50_ms")), fmt(loop.get("lateness_p99_ms")),
                          fmt(loop.get("lateness_max_ms")), fmt(loop.get("overruns")), fmt(rec.cycles),
                          f"{sched.get('policy', '?')} {sched.get('priority', '')}".strip(),
                          fmt(rec.signals_lost)]]))
    answers = step_answers(rec)
    if answers:
        tables.append(Table("answers", ["step", "when", "instruction", "answer"],
                            [[str(a["id"]), str(a.get("when", "")), str(a.get("text", "")), answer_text(a)]
                             for a in answers]))
    return tables


def trial_section(e: TrialEntry, root: os.PathLike[str] | str) -> TrialSection:
    rec = e.record
    section = TrialSection(entry=e, name=e.name, verdict=NOT_RUN, reason="", stop_reason=NOT_RUN,
                           classname=f"crawlerbench.{e.plan.get('scenario_name')}.{e.plan.get('setup')}",
                           time_s=_case_time_s(e), set_aside=list(e.set_aside))
    if rec is None:
        return section
    detail = rec.verdict_detail
    section.ran = True
    section.verdict = rec.verdict
    section.reason = str(detail.get("reason", ""))
    section.stop_reason = rec.stop_reason
    section.what = (f"{rec.setup} · {rec.controller} · {rec.scenario} on {rec.plant}, seed {rec.seed}, "
                    f"{fmt(rec.duration_s)} s, {'lock-step' if rec.fast else 'real time'}")
    section.started_at = rec.started_at or ""
    section.stop = f"{rec.stop_reason} {rec.stop_detail or ''}".rstrip()
    stop_path = rec.stop_path or []
    section.stop_path = stop_path if isinstance(stop_path, str) else " → ".join(stop_path)
    section.tables = _trial_tables(rec)
    rel = os.path.relpath(e.dir, root)
    section.plots = [f"{rel}/{p}" for p in rec.files.plots or []]
    section.failed_limits = [
        f"{lim['metric']}: measured {fmt(lim['measured'], 4)} {lim['unit']}, limit {bounds(lim)}, "
        f"margin {fmt(lim['margin'], 3)} {lim['unit']}" for lim in detail.get("limits") or [] if not lim["passed"]]
    section.detail_json = json.dumps({"metrics": rec.metrics, "verdict_detail": detail}, default=str)
    return section


def _case_time_s(e: TrialEntry) -> float:
    """The campaign's measured wall time of the trial, else the record's (second-resolution) times."""
    wall = e.plan.get("wall_s")
    if isinstance(wall, int | float):
        return float(wall)
    if e.record is None or not (e.record.started_at and e.record.finished_at):
        return 0.0
    try:
        a = dt.datetime.fromisoformat(e.record.started_at)
        b = dt.datetime.fromisoformat(e.record.finished_at)
    except ValueError:
        return 0.0
    return max(0.0, (b - a).total_seconds())


def _facts(data: ReportData, first: TrialRecord | None) -> list[str]:
    prof = first.profile if first is not None else None
    software = first.software if first is not None else {}
    facts = [f"generated {utc_now_iso()}",
             f"profile {prof.name if prof else None} (sha256 {((prof.sha256 if prof else None) or '')[:12]})",
             "software: " + ", ".join(f"{k} {v}" for k, v in software.items())]
    if data.campaign:
        c = data.campaign
        n_done = sum(1 for e in data.entries if e.record)
        facts.append(f"campaign status: {c.get('status')} ({n_done}/{len(data.entries)} trials recorded)"
                     + (f": {c['message']}" if c.get("message") else ""))
    counts: dict[str, int] = {}
    for e in data.entries:
        v = e.record.verdict if e.record is not None else NOT_RUN
        counts[v] = counts.get(v, 0) + 1
    facts.append("verdicts: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
    return facts


def build(data: ReportData) -> Report:
    """Every section of the report of ``data``, formatted, in the order all three renderings use."""
    first = next((e.record for e in data.entries if e.record is not None), None)
    software = first.software if first is not None else {}
    return Report(
        kind=data.kind, folder=data.root.name, title=f"crawlerbench {data.kind} report: {data.root.name}",
        facts=_facts(data, first), summary=summary_section(data.summary) if data.summary else None,
        trials=[trial_section(e, data.root) for e in data.entries],
        started_at=(first.started_at if first is not None else None) or utc_now_iso(),
        host=str(software.get("host", "localhost")),
        properties=[*((f"software.{k}", str(v)) for k, v in software.items()),
                    ("plant", str(first.plant if first is not None else None))])
