"""What every command shares: exit codes, one-line errors for user mistakes, option validation."""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable
from typing import Any, NoReturn, TypeVar

import typer
from rich.console import Console

from ..config import SETUP_NAMES
from ..errors import CrawlerbenchError, ExitCode

# the names commands use; the codes themselves live in errors.ExitCode
EXIT_OK = ExitCode.OK
EXIT_FAIL = ExitCode.FAIL
EXIT_USAGE = ExitCode.USAGE
EXIT_BUS = ExitCode.BUS
EXIT_INTERRUPTED = ExitCode.INTERRUPTED

err_console = Console(stderr=True, highlight=False, soft_wrap=True)
console = Console(highlight=False)

F = TypeVar("F", bound=Callable[..., Any])


class UserError(CrawlerbenchError):
    """A mistake the user can fix (an option, a file); shown as one line, never a traceback."""


def fail(message: str, exit_code: int = EXIT_USAGE) -> NoReturn:
    err_console.print(f"[bold red]error:[/] {message}", markup=True)
    raise typer.Exit(exit_code)


def guarded(fn: F) -> F:
    """Turn every ``CrawlerbenchError`` into its one-line message(s) and its exit code (the one place)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except CrawlerbenchError as exc:
            for line in exc.lines():
                err_console.print(f"error: {line}", markup=False)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(EXIT_INTERRUPTED) from None

    return wrapper  # type: ignore[return-value]


def check_choice(value: str, choices: tuple[str, ...], option: str) -> str:
    if value not in choices:
        raise UserError(f"{option}: expected one of {', '.join(choices)}, found {value!r}")
    return value


def check_positive(value: float | None, option: str) -> float | None:
    """A finite number > 0 (None passes: the option was not given)."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UserError(f"{option}: expected a number > 0, found {value!r}")
    return value


def check_setup(value: str) -> str:
    return check_choice(value, SETUP_NAMES, "--setup")


def is_tty() -> bool:
    return sys.stdout.isatty()
