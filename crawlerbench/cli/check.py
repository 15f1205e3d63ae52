"""`crawlerbench check`: validate profiles and scenarios without running anything.

The same schema and the same profile-scenario rules as ``run`` (config/run_options.py): each scenario is
also checked against a profile (``--profile``, else the one profile among the files, else the built-in)
and, with ``--setup``, against that setup's torque limit, so check refuses what run would.
"""

from __future__ import annotations

import typer

from ..config import ConfigError, Profile, Scenario, check_files, load_profile, pair_problems
from ..config.loader import Loaded, load_any
from .common import EXIT_OK, EXIT_USAGE, console, err_console


def _load_all(paths: list[str]) -> tuple[list[Loaded], list[str]]:
    loaded: list[Loaded] = []
    problems: list[str] = []
    for raw in paths:
        try:
            loaded.append(load_any(raw))
        except ConfigError as exc:
            problems.extend(exc.problems)
    return loaded, problems


def _pair_check(loaded: list[Loaded], profile: str | None, setup: str | None) -> list[str]:
    profiles = [d for d in loaded if isinstance(d.doc, Profile)]
    scenarios = [d for d in loaded if isinstance(d.doc, Scenario)]
    if not scenarios:
        return []
    try:
        prof = load_profile(profile) if profile or len(profiles) != 1 else profiles[0]
    except ConfigError as exc:
        return exc.problems
    if setup is not None and setup not in prof.doc.setups:
        return [f"--setup: expected one of {', '.join(prof.doc.setups)}, found {setup!r}"]
    problems: list[str] = []
    for scen in scenarios:
        problems += pair_problems(prof.doc, scen.doc, scen.path, setup)
    return problems


def check(
    paths: list[str] = typer.Argument(..., help="YAML files, or names of built-in profiles/scenarios"),
    profile: str | None = typer.Option(None, "--profile", help="Profile the scenarios run with (default: the "
                                                              "one profile given, else the built-in)."),
    setup: str | None = typer.Option(None, "--setup", help="Check scenario torques against this setup's limit "
                                                          "(default: the profile's largest)."),
) -> None:
    """Validate YAML profiles and scenarios; exit 0 when all are valid, 2 otherwise."""
    loaded, problems = _load_all(paths)
    problems += _pair_check(loaded, profile, setup)
    for line in problems:
        err_console.print(f"error: {line}", markup=False)
    if problems:
        raise typer.Exit(EXIT_USAGE)
    console.print(f"ok: {len(paths)} file(s) valid")
    raise typer.Exit(EXIT_OK)


__all__ = ["check", "check_files", "register"]


def register(app: typer.Typer) -> None:
    app.command("check")(check)
