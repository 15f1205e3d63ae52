"""The `crawlerbench` command. Each command lives in its own module with a ``register(app)``.

Start-up: ``main()`` imports a command's module only when that command runs (numpy, pydantic, numba,
canopen are not loaded for ``crawlerbench --help``); ``app``, the whole Typer application with every
command registered, is built on first access (tests, ``typer.testing``).
"""

from __future__ import annotations

import importlib
from typing import Any

import typer
from typer.core import TyperGroup

from .. import __version__

HELP = "Hardware-in-the-loop test bench for the offshore pipe-crawler (EPOS4 drives, IMU, simulated plant)."

# Add a command by writing cli/<name>.py with register(app) and listing it here.
COMMAND_MODULES: list[str] = [
    "check", "probe", "commission", "sim", "plant", "run", "sweep", "fit", "validate", "replay", "trial", "campaign",
    "report", "calibrate",
]


# one-line help of each command for the top-level listing (a command not named here is imported for it)
SHORT_HELP: dict[str, str] = {
    "check": "Validate YAML profiles and scenarios; exit 0 when all are valid, 2 otherwise.",
    "probe": "Scan the bus; exit 0 when every profile node is present and matches, 1 otherwise, 3 without a bus.",
    "sim": "Run a controller on the crawler model in-process and print the Section 8 metrics.",
    "plant": "Impersonate the crawler's drives and IMU on a CAN bus so any master can drive it.",
    "run": "Run one trial with the selected controller; writes record.json, signals.csv, trace.log, plots.",
    "sweep": "Find the lowest surface scale xi at which each setup + controller drives at the reference (±20 %) "
             "without slipping (see crawlerbench/trial/sweep.py for the exact criteria).",
    "fit": "Fit each wheel's magic formula (B, C, D, E) with uncertainty, R² and the identifiable quantities.",
    "validate": "Compare the model's crawler rate and angle with the log under the logged torques.",
    "replay": "Send every frame of TRACE onto the bus with its recorded relative timing.",
    "trial": "Run one scripted trial: steps before, the run, steps after; the verdict against the scenario's limits.",
    "campaign": "Run the Table 7 matrix in the paper's order; writes one folder per trial, campaign.json, summary.md.",
    "report": "Write report.html, report.md and junit.xml into FOLDER, computed from the records on disk.",
    "calibrate": "Fit the profile's estimated parameters (within their bounds) to facts or logged runs, report each "
                 "target before/after and each parameter's identifiability, optionally write the result.",
}


def _version(value: bool) -> None:
    if value:
        typer.echo(f"crawlerbench {__version__}")
        raise typer.Exit()


def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Show the version."),
) -> None:
    """crawlerbench: run slip-control trials on the crawler or its simulated plant."""


def _typer(names: list[str]) -> typer.Typer:
    """A Typer application with the commands of the named modules registered."""
    t = typer.Typer(name="crawlerbench", help=HELP, no_args_is_help=True, add_completion=False,
                    pretty_exceptions_enable=False)
    t.callback()(_root)
    for name in names:
        importlib.import_module(f"{__package__}.{name}").register(t)
    return t


class _LazyGroup(TyperGroup):
    """The top-level group: lists commands from SHORT_HELP and imports a module only to run its command."""

    _listing = False

    def list_commands(self, ctx: Any) -> list[str]:
        names = [_command_of(m) for m in COMMAND_MODULES]
        if all(n in SHORT_HELP for n in names):
            return names
        return _full_group().list_commands(ctx)  # a module not in the table: ask the real application

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        if self._listing and cmd_name in SHORT_HELP:
            import click

            return click.Command(cmd_name, help=SHORT_HELP[cmd_name])
        module = next((m for m in COMMAND_MODULES if _command_of(m) == cmd_name), None)
        cmd = typer.main.get_group(_typer([module])).get_command(ctx, cmd_name) if module else None
        return cmd if cmd is not None else _full_group().get_command(ctx, cmd_name)

    def format_help(self, ctx: Any, formatter: Any) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


def _command_of(module: str) -> str:
    """The command a module registers by convention (cli/imu_sniff.py: imu-sniff); others are found
    by building the whole application."""
    return module.replace("_", "-")


def _full_group() -> Any:
    return typer.main.get_group(__getattr__("app"))


def main() -> None:
    """The console script: only the invoked command's module is imported."""
    t = typer.Typer(name="crawlerbench", help=HELP, no_args_is_help=True, add_completion=False,
                    pretty_exceptions_enable=False, cls=_LazyGroup)
    t.callback()(_root)
    t()


def __getattr__(name: str) -> Any:
    if name == "app":  # the full application, built once on first use
        globals()["app"] = full = _typer(COMMAND_MODULES)
        return full
    raise AttributeError(name)


if __name__ == "__main__":
    main()
