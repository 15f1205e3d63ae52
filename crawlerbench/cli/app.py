"""The `crawlerbench` command. Each command lives in its own module with a ``register(app)``.

Start-up: ``main()`` imports a command's module only when that command runs (numpy, pydantic, numba,
canopen are not loaded for ``crawlerbench --help``); ``app``, the whole Typer application with every
command registered, is built on first access (tests, ``typer.testing``).
"""

from __future__ import annotations

import ast
import functools
import importlib
from pathlib import Path
from typing import Any

import typer
from typer.core import TyperCommand, TyperGroup

from .. import __version__

HELP = "Hardware-in-the-loop test bench for the offshore pipe-crawler (EPOS4 drives, IMU, simulated plant)."

# Add a command by writing cli/<name>.py with register(app) and listing it here.
COMMAND_MODULES: list[str] = [
    "check", "probe", "commission", "sim", "plant", "run", "sweep", "fit", "validate", "replay", "trial", "campaign",
    "report", "calibrate", "jog", "imu_sniff",
]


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
    """The top-level group: lists commands from their modules' source (their docstrings, read with
    ``ast``, not imported) and imports a module only to run or show its own command."""

    _listing = False

    def list_commands(self, ctx: Any) -> list[str]:
        docs = _command_docs()
        return list(docs) if docs is not None else _full_group().list_commands(ctx)

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        docs = _command_docs() or {}
        if self._listing and cmd_name in docs:
            return TyperCommand(cmd_name, help=docs[cmd_name][1])
        module = docs[cmd_name][0] if cmd_name in docs else None
        cmd = typer.main.get_group(_typer([module])).get_command(ctx, cmd_name) if module else None
        return cmd if cmd is not None else _full_group().get_command(ctx, cmd_name)

    def format_help(self, ctx: Any, formatter: Any) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


@functools.cache
def _command_docs() -> dict[str, tuple[str, str]] | None:
    """{command: (module, docstring)} from each module's ``register``: ``app.command("name")(function)``.
    None when a module does not follow that pattern (then the application is built to list them)."""
    docs: dict[str, tuple[str, str]] = {}
    for module in COMMAND_MODULES:
        try:
            tree = ast.parse((Path(__file__).parent / f"{module}.py").read_text(encoding="utf-8"))
        except (OSError, SyntaxError):
            return None
        funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
        found = False
        for node in ast.walk(funcs["register"]) if "register" in funcs else ():
            inner = node.func if isinstance(node, ast.Call) else None
            if (isinstance(inner, ast.Call) and getattr(inner.func, "attr", "") == "command" and inner.args
                    and isinstance(inner.args[0], ast.Constant) and node.args and isinstance(node.args[0], ast.Name)
                    and node.args[0].id in funcs):
                docs[inner.args[0].value] = (module, ast.get_docstring(funcs[node.args[0].id]) or "")
                found = True
        if not found:
            return None
    return docs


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
