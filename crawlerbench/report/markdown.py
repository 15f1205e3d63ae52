"""report.md: the campaign summary table and one section per trial."""

from __future__ import annotations

import datetime as dt
import os

from ..campaign.summary import METRIC_COLUMNS
from .data import ReportData, TrialEntry, bounds, fmt, matrix_rows, step_answers, surface_label


def md(text: object) -> str:
    """A Markdown table cell: pipes escaped, no line breaks."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def summary_markdown(summary: dict, brief: bool = False) -> str:
    """The campaign summary in Markdown: Table 7 matrix (measured, paper in brackets), energy, orderings."""
    lines = ["## Table 7 layout: measured (paper)", ""]
    header, rows = matrix_rows(summary)
    lines.append("| " + " | ".join(md(h) for h in header) + " |")
    lines.append("|" + "---|" * len(header))
    lines += ["| " + " | ".join(md(c) for c in r) + " |" for r in rows]
    aborted = [f"{c['ctrl']} {surface_label(c)} {c['setup']}" for c in summary["cells"] if c.get("aborted")]
    if aborted:
        lines += ["", "- aborted trials are kept out of the averages: " + ", ".join(aborted)]
    notes = sorted({c["paper_note"] for c in summary["cells"] if c.get("paper_note")})
    lines += [""] + [f"- {n}" for n in notes]
    e = summary.get("energy") or {}
    lines += ["", "## Energy per radian", "",
              f"- 2wd {fmt(e.get('mean_2wd_j_per_rad'), 4)} J/rad, 3wd {fmt(e.get('mean_3wd_j_per_rad'), 4)} J/rad "
              f"over {e.get('cells_compared', 0)} cell pair(s) on NOM and S1: 2wd vs 3wd "
              f"{fmt(e.get('difference_2wd_vs_3wd_pct'), 3)} % (paper {fmt(e.get('paper_pct'))} %)",
              f"- definition: {e.get('definition', '')}", ""]
    lines += ["## The paper's orderings in this run", "",
              "| ordering | this run | held | paper's Table 7 |", "|---|---|---|---|"]
    for o in summary.get("orderings", []):
        p = o.get("paper") or {}
        lines.append(f"| {o['claim']} | **{o['status']}** | {o['held']}/{o['total']} | "
                     f"{p.get('status', '–')} ({p.get('held', 0)}/{p.get('total', 0)}) |")
    if not brief:
        for o in summary.get("orderings", []):
            failed = [c for c in o["comparisons"] if not c["holds"]]
            if failed:
                lines.append("")
                lines.append(f"- {o['claim']}: not in " + "; ".join(f"{c['where']} ({c['text']})" for c in failed))
    return "\n".join(lines) + "\n"


def _limits_md(rec: dict) -> list[str]:
    d = rec.get("verdict_detail") or {}
    out = [f"- verdict: **{str(rec.get('verdict', '?')).upper()}**: {d.get('reason', '')}"]
    if d.get("limits"):
        out += ["", "| metric | limit | measured | margin | ok |", "|---|---|---|---|---|"]
        for lim in d["limits"]:
            out.append(f"| {lim['metric']} | {bounds(lim)} | {fmt(lim['measured'], 4)} {lim['unit']} | "
                       f"{fmt(lim['margin'], 3)} {lim['unit']} | {'yes' if lim['passed'] else 'NO'} |")
    return out


def answer_text(a: dict) -> str:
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


def trial_markdown(e: TrialEntry, rel: str) -> list[str]:
    rec = e.record
    lines = [f"### {e.name}", ""]
    if rec is None:
        lines.append("- not run (no record.json)")
        return [*lines, ""]
    m = rec.get("metrics") or {}
    loop = rec.get("loop") or {}
    lines += [f"- {rec.get('setup')} · {rec.get('controller')} · {rec.get('scenario')} on {rec.get('plant')} "
              f"(seed {rec.get('seed')}, {fmt(rec.get('duration_s'))} s, "
              f"{'lock-step' if rec.get('fast') else 'real time'})",
              f"- stop: {rec.get('stop_reason')} {rec.get('stop_detail') or ''}".rstrip()]
    lines += _limits_md(rec)
    lines += ["", "- metrics: " + ", ".join(f"{k} {fmt(m.get(k), 4)}" for k in (*METRIC_COLUMNS, "energy_per_rad")),
              f"- loop: lateness p50 {fmt(loop.get('lateness_p50_ms'))} / p99 {fmt(loop.get('lateness_p99_ms'))} / "
              f"max {fmt(loop.get('lateness_max_ms'))} ms, overruns {fmt(loop.get('overruns'))}, "
              f"{(loop.get('scheduler') or {}).get('policy', '?')}"]
    if e.set_aside:
        lines.append(f"- earlier interrupted attempts kept in: {', '.join(e.set_aside)}")
    answers = step_answers(rec)
    if answers:
        lines += ["", "| step | when | instruction | answer |", "|---|---|---|---|"]
        lines += [f"| {md(a['id'])} | {a.get('when')} | {md(a.get('text'))} | {md(answer_text(a))} |"
                  for a in answers]
    for p in (rec.get("files") or {}).get("plots") or []:
        lines.append(f"\n![{p}]({rel}/{p})")
    return [*lines, ""]


def header_md(data: ReportData) -> list[str]:
    first = next((e.record for e in data.entries if e.record), {}) or {}
    sw = first.get("software") or {}
    prof = first.get("profile") or {}
    lines = [f"# crawlerbench {data.kind} report: {data.root.name}", "",
             f"- generated {dt.datetime.now(dt.UTC).isoformat(timespec='seconds')}",
             f"- profile {prof.get('name')} (sha256 {str(prof.get('sha256', ''))[:12]})",
             "- software: " + ", ".join(f"{k} {v}" for k, v in sw.items())]
    if data.campaign:
        c = data.campaign
        n_done = sum(1 for e in data.entries if e.record)
        lines.append(f"- campaign status: {c.get('status')} ({n_done}/{len(data.entries)} trials recorded)"
                     + (f": {c['message']}" if c.get("message") else ""))
    counts: dict[str, int] = {}
    for e in data.entries:
        v = (e.record or {}).get("verdict", "not run")
        counts[v] = counts.get(v, 0) + 1
    lines.append("- verdicts: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
    return [*lines, ""]


def report_markdown(data: ReportData) -> str:
    lines = header_md(data)
    if data.summary:
        lines.append(summary_markdown(data.summary))
    lines += ["## Trials", "", "| trial | verdict | reason | stop |", "|---|---|---|---|"]
    for e in data.entries:
        r = e.record or {}
        lines.append(f"| {md(e.name)} | {str(r.get('verdict', 'not run')).upper()} | "
                     f"{md((r.get('verdict_detail') or {}).get('reason', ''))} | {r.get('stop_reason', '–')} |")
    lines.append("")
    for e in data.entries:
        lines += trial_markdown(e, os.path.relpath(e.dir, data.root))
    return "\n".join(lines)
