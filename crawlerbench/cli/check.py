"""`crawlerbench check`: validate profiles and scenarios without running anything."""

from __future__ import annotations

import typer

from ..config import check_files
from .common import EXIT_OK, EXIT_USAGE, console, err_console


def check(
    paths: list[str] = typer.Argument(..., help="YAML files, or names of built-in profiles/scenarios"),
) -> None:
    """Validate YAML profiles and scenarios; exit 0 when all are valid, 2 otherwise."""
    problems = check_files(paths)
    for line in problems:
        err_console.print(f"error: {line}", markup=False)
    if problems:
        raise typer.Exit(EXIT_USAGE)
    console.print(f"ok: {len(paths)} file(s) valid")
    raise typer.Exit(EXIT_OK)


def register(app: typer.Typer) -> None:
    app.command("check")(check)
