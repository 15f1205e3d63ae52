"""Options shared by the commands that run trials (run, trial), and the one way they start a trial.

Typer builds options from default values, so each shared option is a module-level constant; the
commands only list them. ``start_trial`` maps the runner's refusals to one-line errors.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable

import typer

from ..bus.open import BusOpenError
from ..trial.record import RecordLostError
from ..trial.runner import RunOptions, TrialError, TrialResult, run_trial
from .common import EXIT_BUS, UserError

PLANTS = ("auto", "hw", "sim")

SETUP_OPTION = typer.Option("3wd", "--setup", help="1wd | 2wd | 3wd: which drivetrains carry a motor.")
CTRL_OPTION = typer.Option("pid", "--ctrl", help="open-loop | pid | slip.")
PROFILE_OPTION = typer.Option(None, "--profile", help="Profile YAML (default: built-in lab-crawler).")
PLANT_OPTION = typer.Option("auto", "--plant", help="auto (hardware if it answers, else simulated) | hw | sim.")
FAST_OPTION = typer.Option(False, "--fast", help="Lock-step: each SYNC advances the simulated plant one period.")
SEED_OPTION = typer.Option(0, "--seed", help="Seed of the simulated plant's noise.")
OUT_OPTION = typer.Option(None, "--out", help="Output folder (default runs/<time>-<setup>-<ctrl>-<scn>); "
                                              "an existing folder that holds files is refused.")
OUT_NEW_OPTION = typer.Option(False, "--out-new", help="When --out exists, write a new folder DIR-2 (-3, ...) "
                                                      "beside it instead of refusing.")
JSON_OPTION = typer.Option(False, "--json", help="Print the trial record as JSON on stdout.")
YES_OPTION = typer.Option(False, "--yes", help="Confirm enabling the drives on hardware without a prompt.")
OPERATOR_OPTION = typer.Option(None, "--operator", help="Operator name for the record.")
STATION_OPTION = typer.Option(None, "--station", help="Test station for the record.")
REALTIME_OPTION = typer.Option(True, "--realtime/--no-realtime", help="Try SCHED_FIFO + frozen GC.")
TORQUE_LIMIT_OPTION = typer.Option(
    None, "--torque-limit-nm", help="Lower the setup's wheel torque limit for this run [Nm] (first trials).")
OD_OPTION = typer.Option(
    None, "--od", help="The drives' EDS/DCF (default: the profile's can.drive.od_file): the bench's assumptions are "
    "checked against it before anything is opened or enabled."
)


def print_results(show: Callable[[], None]) -> None:
    """Print a finished trial's results; a reader that went away (`crawlerbench run ... | head`) changes
    nothing: no traceback, and the exit code stays the trial's (the record is written already)."""
    try:
        show()
    except (BrokenPipeError, SystemExit):  # Rich answers a broken pipe with SystemExit(1)
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing left to flush at exit


def start_trial(opts: RunOptions) -> TrialResult:
    """Run the trial; a refusal (bad option, bus, confirmation) becomes a one-line UserError."""
    try:
        return run_trial(opts)
    except (TrialError, RecordLostError) as exc:
        raise UserError(str(exc), exc.exit_code) from None
    except BusOpenError as exc:
        raise UserError(str(exc), EXIT_BUS) from None

