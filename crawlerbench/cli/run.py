"""`crawlerbench run`: one trial on the robot, on vcan0, or on the in-process simulated plant."""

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
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import UserError, check_choice, check_setup, console, err_console, guarded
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
def run(
    setup: str = SETUP_OPTION,
    ctrl: str = CTRL_OPTION,
    scenario: str = typer.Option("nom", "--scenario", help="Built-in scenario name or a YAML path."),
    profile: str | None = PROFILE_OPTION,
    plant: str = PLANT_OPTION,
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    rate: float | None = typer.Option(None, "--rate", help="Loop rate in Hz (default: the profile's, 50 Hz)."),
    duration: float | None = typer.Option(None, "--duration", help="Trial length in s (default: the scenario's)."),
    fast: bool = FAST_OPTION,
    seed: int = SEED_OPTION,
    out: Path | None = OUT_OPTION,
    out_new: bool = OUT_NEW_OPTION,
    torque_nm: float | None = typer.Option(None, "--torque-nm", help="Open-loop torque per driven wheel [Nm]."),
    torque_limit_nm: float | None = TORQUE_LIMIT_OPTION,
    json_out: bool = JSON_OPTION,
    no_input: bool = typer.Option(False, "--no-input", help="Never prompt (CI); hardware then needs --yes."),
    yes: bool = YES_OPTION,
    operator: str | None = OPERATOR_OPTION,
    station: str | None = STATION_OPTION,
    realtime: bool = REALTIME_OPTION,
    od: str | None = OD_OPTION,
    trace_format: str = typer.Option("log", "--trace-format", help="log (candump) | blf | asc: the raw CAN trace."),
) -> None:
    """Run one trial with the selected controller; writes record.json, signals.csv, trace.log, plots."""
    with interrupt_guard():  # INT, TERM, HUP, QUIT from here on: the safe stop and a record (interrupts.py)
        check_setup(setup)
        check_choice(ctrl, CONTROLLER_NAMES, "--ctrl")
        check_choice(plant, PLANTS, "--plant")
        check_choice(trace_format, ("log", "blf", "asc"), "--trace-format")
        if rate is not None and not rate > 0:
            raise UserError(f"--rate: expected a positive number of Hz, found {rate:g}")
        prof = load_profile(profile).doc
        settings = bus_settings(interface, channel, bitrate, prof)
        say_console = err_console if json_out else console
        interactive = sys.stdin.isatty() and not no_input

        def confirm(question: str) -> bool:
            return typer.confirm(question, default=False)

        opts = RunOptions(
            od_file=od,
            setup=setup, ctrl=ctrl, scenario=scenario, profile=profile, plant=plant, bus=settings,  # type: ignore[arg-type]
            rate_hz=rate, duration_s=duration, fast=fast, seed=seed, out=out, out_new=out_new, no_input=no_input,
            yes=yes, torque_nm=torque_nm, torque_limit_nm=torque_limit_nm, operator=operator, station=station,
            realtime=realtime,
            trace_suffix=f".{trace_format}", live=sys.stdout.isatty() and not json_out,
            confirm=confirm if interactive else None,
            say=lambda text: say_console.print(text, markup=False, highlight=False),
        )
        result = start_trial(opts)
        print_results(lambda: _show(result, json_out))
    raise typer.Exit(result.exit_code)


def _show(result: TrialResult, json_out: bool) -> None:
    rec = result.record
    if json_out:
        typer.echo(json.dumps(to_jsonable(rec), indent=2))
        return
    m = rec.get("metrics") or {}
    loop = rec.get("loop", {})
    console.print(
        f"[bold]{rec['verdict'].upper()}[/]  {rec['setup']} · {rec['controller']} · {rec['scenario']} on "
        f"{rec['plant']}  stop: {rec.get('stop_reason')} {rec.get('stop_detail') or ''}".rstrip()
    )
    if m:
        console.print(
            f"distance {m.get('distance_rad', float('nan')):.3f} rad   mean |slip| "
            f"{m.get('mean_abs_slip', float('nan')):.3f}   IAE {m.get('iae', float('nan')):.4f}   "
            f"MEACI {m.get('meaci', float('nan')):.2f} Nm   lateness p99 {loop.get('lateness_p99_ms', 0):.3f} ms"
            f"   overruns {loop.get('overruns', 0)}"
        )
    console.print(f"results: {result.out_dir}")


def register(app: typer.Typer) -> None:
    app.command("run")(run)
