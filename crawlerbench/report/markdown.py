"""report.md (and the campaign's summary.md): the report's sections laid out as Markdown."""

from __future__ import annotations

from .data import ReportData
from .sections import Report, SummarySection, Table, TrialSection, build, summary_section


def md(text: object) -> str:
    """A Markdown table cell: pipes escaped, no line breaks."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def table_md(t: Table) -> list[str]:
    return ["| " + " | ".join(md(h) for h in t.header) + " |", "|" + "---|" * len(t.header),
            *("| " + " | ".join(md(c) for c in row) + " |" for row in t.rows)]


def _summary_md(s: SummarySection, brief: bool) -> list[str]:
    lines = ["## Table 7 layout: measured (paper)", "", *table_md(s.matrix)]
    if s.aborted:
        lines += ["", "- aborted trials are kept out of the averages: " + ", ".join(s.aborted)]
    lines += ["", *(f"- {n}" for n in s.notes)]
    if not brief:
        lines += ["", s.caveat]
    lines += ["", "## Energy per radian", "", *table_md(s.energy), "", f"- definition: {s.energy_definition}", "",
              "## The paper's orderings in this run", "", *table_md(s.orderings)]
    if not brief:
        lines += ["", *(f"- {c}" for c in s.comparisons)]
    return lines


def summary_markdown(summary: dict, brief: bool = False) -> str:
    """The campaign summary: Table 7 matrix (measured, paper in brackets), energy, orderings."""
    return "\n".join(_summary_md(summary_section(summary), brief)) + "\n"


def trial_markdown(t: TrialSection) -> list[str]:
    lines = [f"### {t.name}", ""]
    if not t.ran:
        return [*lines, f"- {t.verdict} (no record.json)", ""]
    lines += [f"- {t.what}; started {t.started_at}", f"- verdict: **{t.verdict.upper()}**: {t.reason}",
              f"- stop: {t.stop}" + (f"; stop path: {t.stop_path}" if t.stop_path else "")]
    for table in t.tables:
        lines += ["", f"{table.cls}:", "", *table_md(table)]
    if t.set_aside:
        lines += ["", f"- earlier interrupted attempts kept in: {', '.join(t.set_aside)}"]
    lines += [f"\n![{p.rsplit('/', 1)[-1]}]({p})" for p in t.plots]
    return [*lines, ""]


def render_markdown(r: Report) -> str:
    lines = [f"# {r.title}", "", *(f"- {f}" for f in r.facts), ""]
    if r.summary:
        lines += [*_summary_md(r.summary, brief=False), ""]
    lines += ["## Trials", "", *table_md(Table("trials", ["trial", "verdict", "reason", "stop"],
                                                [[t.name, t.verdict.upper(), t.reason, t.stop_reason]
                                                 for t in r.trials])), ""]
    for t in r.trials:
        lines += trial_markdown(t)
    return "\n".join(lines)


def report_markdown(data: ReportData) -> str:
    return render_markdown(build(data))
