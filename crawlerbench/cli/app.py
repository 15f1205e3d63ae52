"""The `crawlerbench` command. Each command lives in its own module with a ``register(app)``."""

from __future__ import annotations

import importlib

import typer

from .. import __version__

app = typer.Typer(
    name="crawlerbench",
    help="Hardware-in-the-loop test bench for the offshore pipe-crawler (EPOS4 drives, IMU, simulated plant).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Add a command by writing cli/<name>.py with register(app) and listing it here.
COMMAND_MODULES: list[str] = [
    "check", "probe", "commission", "sim", "plant", "run", "sweep", "fit", "validate", "replay", "trial", "campaign",
    "report", "calibrate",
]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"crawlerbench {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Show the version."),
) -> None:
    """crawlerbench: run slip-control trials on the crawler or its simulated plant."""


for _name in COMMAND_MODULES:
    importlib.import_module(f"{__package__}.{_name}").register(app)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
