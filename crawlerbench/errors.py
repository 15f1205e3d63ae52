"""The one root of every error a user can act on, and the exit code each kind ends the process with.

This module sits below every layer (it imports nothing from crawlerbench), so any layer may raise these.
A subclass says *what kind* of problem it is by its base (bad input, the bus or a node, a failed or
aborted trial, an interruption); ``cli.common.guarded`` maps every ``CrawlerbenchError`` to its one-line
message and ``exit_code`` in one place. Add a new error by deriving from the base that matches its exit
code; give a single instance another code only where the same failure means different things (a
``TrialError`` refusal on a bus that has missing nodes is exit 3, on a bad option exit 2).
"""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """The process exit codes documented in docs/architecture.md and README."""

    OK = 0
    FAIL = 1  # a verdict failed, a trial was aborted, or a probe did not find every node
    USAGE = 2  # bad input: YAML, CLI options, files that cannot be read
    BUS = 3  # the CAN bus cannot be opened, or nodes on it do not answer as expected
    INTERRUPTED = 130  # Ctrl-C / SIGTERM / operator abort at a step (128 + SIGINT)


class CrawlerbenchError(Exception):
    """An error the user can fix or must know about; shown as one line per problem, never a traceback."""

    exit_code: int = ExitCode.USAGE

    def __init__(self, message: str = "", exit_code: int | None = None):
        super().__init__(message)
        if exit_code is not None:
            self.exit_code = exit_code

    def lines(self) -> list[str]:
        """The message as the lines the CLI prints, each after ``error: ``."""
        return [str(self)]


class InputError(CrawlerbenchError):
    """Bad input: a YAML file, a CLI option, a run folder or trace that cannot be used (exit 2)."""

    exit_code = ExitCode.USAGE


class BusError(CrawlerbenchError):
    """The CAN bus cannot be opened, or a node on it cannot be reached or set up (exit 3)."""

    exit_code = ExitCode.BUS


class FailedError(CrawlerbenchError):
    """A trial that ran and failed, or was aborted by the operator before moving (exit 1)."""

    exit_code = ExitCode.FAIL


class Interrupted(CrawlerbenchError):
    """The operator interrupted (Ctrl-C, SIGTERM, an abort at a step) (exit 130)."""

    exit_code = ExitCode.INTERRUPTED
