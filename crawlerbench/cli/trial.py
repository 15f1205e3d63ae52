"""`crawlerbench trial SCENARIO`: one scripted trial: the scenario's operator steps, the run, the verdict."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from ..config import load_profile
from ..control.factory import CONTROLLER_NAMES
from ..runtime.interrupts import interrupt_guard
from ..trial.record import to_jsonable
from ..trial.runner import RunOptions, TrialResult
from ..trial.steps import Prompter, StepRunner, StepsAborted
from ..trial.verdict import describe_bounds
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import EXIT_INTERRUPTED, UserError, check_choice, check_setup, console, err_console, guarded
from .trial_options import (
    CTRL_OPTION,
    FAST_OPTION,
    JSON_OPTION,
    OD_OPTION,
    OPERATOR_OPTION,
    OUT_NEW_OPTION,
    OUT_OPTION,
    PLANT_OPTION,
    PLANTS,
    PROFILE_OPTION,
    REALTIME_OPTION,
    SEED_OPTION,
    SETUP_OPTION,
    STATION_OPTION,
    TORQUE_LIMIT_OPTION,
    YES_OPTION,
    print_results,
    start_trial,
)


@guarded
def trial(
    scenario: str = typer.Argument(..., help="Built-in scenario name (nom, s1, s2, ...) or a YAML path."),
    setup: str = SETUP_OPTION,
    ctrl: str = CTRL_OPTION,
    profile: str | None = PROFILE_OPTION,
    plant: str = PLANT_OPTION,
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    duration: float | None = typer.Option(None, "--duration", help="Trial length in s (default: the scenario's; "
                                                                   "limits are evaluated only for that length)."),
    torque_limit_nm: float | None = TORQUE_LIMIT_OPTION,
    fast: bool = FAST_OPTION,
    seed: int = SEED_OPTION,
    out: Path | None = OUT_OPTION,
    out_new: bool = OUT_NEW_OPTION,
    json_out: bool = JSON_OPTION,
    no_input: bool = typer.Option(False, "--no-input", help="Never prompt: take the steps' defaults (CI)."),
    yes: bool = YES_OPTION,
    operator: str | None = OPERATOR_OPTION,
    station: str | None = STATION_OPTION,
    realtime: bool = REALTIME_OPTION,
    od: str | None = OD_OPTION,
) -> None:
    """Run one scripted trial: steps before, the run, steps after; the verdict against the scenario's limits."""
    with interrupt_guard():  # INT, TERM, HUP, QUIT from here on: the safe stop and a record (interrupts.py)
        check_setup(setup)
        check_choice(ctrl, CONTROLLER_NAMES, "--ctrl")
        check_choice(plant, PLANTS, "--plant")
        prof = load_profile(profile).doc
        settings = bus_settings(interface, channel, bitrate, prof)
        ui = err_console if json_out else console  # --json keeps stdout for the record
        steps = StepRunner(no_input=no_input, prompter=None if no_input else Prompter(ui),
                           say=lambda text: ui.print(text, markup=False, highlight=False))

        def confirm(question: str) -> bool:
            return typer.confirm(question, default=False, err=json_out)

        opts = RunOptions(
            od_file=od,
            setup=setup, ctrl=ctrl, scenario=scenario, profile=profile, plant=plant, bus=settings,  # type: ignore[arg-type]
            duration_s=duration, torque_limit_nm=torque_limit_nm, fast=fast, seed=seed, out=out, out_new=out_new,
            no_input=no_input, yes=yes,
            operator=operator, station=station, realtime=realtime, live=sys.stdout.isatty() and not json_out,
            confirm=None if no_input else confirm, say=lambda text: ui.print(text, markup=False, highlight=False),
            steps=steps,
        )
        try:
            result = start_trial(opts)
        except StepsAborted as exc:
            raise UserError(f"{exc}; nothing was started or written", exc.exit_code) from None
        except EOFError:
            raise UserError("end of input while asking a step: pass --no-input to take the scenario's defaults; "
                            "nothing was started or written", EXIT_INTERRUPTED) from None
        print_results(lambda: _show(result, json_out))
    raise typer.Exit(result.exit_code)


def _show(result: TrialResult, json_out: bool) -> None:
    if json_out:
        typer.echo(json.dumps(to_jsonable(result.record), indent=2))
        return
    print_verdict(result.record)
    console.print(f"results: {result.out_dir}   report: crawlerbench report {result.out_dir}", markup=False)


def print_verdict(rec: dict) -> None:
    """The verdict in large letters, then each limit with measured value and margin."""
    verdict = str(rec.get("verdict", "?")).upper()
    colour = {"PASS": "green", "FAIL": "red", "ABORTED": "yellow"}.get(verdict, "white")
    d = rec.get("verdict_detail") or {}
    console.print(f"\n[bold {colour}]{verdict}[/]  {rec.get('setup')} · {rec.get('controller')} · "
                  f"{rec.get('scenario')} on {rec.get('plant')}   stop: {rec.get('stop_reason')}")
    console.print(f"  {d.get('reason', '')}", markup=False)
    for lim in d.get("limits", []):
        mark = "ok  " if lim["passed"] else "FAIL"
        measured = "not measured" if lim["measured"] is None else f"{lim['measured']:.4g} {lim['unit']}"
        margin = "" if lim["margin"] is None else f"  margin {lim['margin']:+.3g} {lim['unit']}"
        console.print(f"  {mark} {lim['metric']:22s} {measured:>16s}  limit {describe_bounds(lim)}{margin}",
                      markup=False)


def register(app: typer.Typer) -> None:
    app.command("trial")(trial)
