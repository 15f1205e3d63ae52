"""`crawlerbench report DIR`: report.html (self-contained), report.md and junit.xml of a trial or campaign."""

from __future__ import annotations

from pathlib import Path

import typer

from ..report.data import ReportError, load
from ..report.write import write_report
from .common import EXIT_FAIL, UserError, console, guarded


@guarded
def report(
    folder: Path = typer.Argument(..., help="A trial folder (record.json) or a campaign folder (campaign.json)."),
    strict: bool = typer.Option(False, "--strict", help="Exit 1 when any trial did not pass (for CI)."),
) -> None:
    """Write report.html, report.md and junit.xml into FOLDER, computed from the records on disk."""
    try:
        paths = write_report(folder)
        data = load(folder)
    except ReportError as exc:
        raise UserError(str(exc)) from None
    verdicts = [e.record.verdict if e.record is not None else "not run" for e in data.entries]
    passed = sum(1 for v in verdicts if v == "pass")
    console.print(f"{data.kind} report: {passed}/{len(verdicts)} trial(s) passed")
    for o in (data.summary or {}).get("orderings", []):
        console.print(f"  {o['claim']}: {o['status']} ({o['held']}/{o['total']})", markup=False)
    for p in paths:
        console.print(f"wrote {p}", markup=False)
    if strict and passed != len(verdicts):
        raise typer.Exit(EXIT_FAIL)


def register(app: typer.Typer) -> None:
    app.command("report")(report)
