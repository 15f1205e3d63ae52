"""`crawlerbench jog`: one drive at a time, a short small torque pulse; which drivetrains are mirrored.

Exit 0: every jogged drivetrain agrees with the profile's ``direction``; 1: some disagree (or did
not move, or were refused); 2: bad input or not confirmed non-interactively; 3: bus or nodes missing.
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable
from pathlib import Path

import typer

from ..config import load_profile
from ..config.profile import Profile
from ..devices.bench import Bench
from ..devices.epos4 import DriveError
from ..devices.jog import JogError, JogResult, adopt_drive_polarity, jog_one, missing_drives, resolve_directions
from ..runtime.interrupts import InterruptGuard, interrupt_guard
from ..runtime.loop import stop_drives
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import EXIT_BUS, EXIT_FAIL, EXIT_OK, UserError, check_setup, console, err_console, guarded
from .profile_out import refuse_existing, set_drivetrain, write_profile
from .trial_options import PROFILE_OPTION


def _check_options(fraction: float, pulse_s: float, yes: bool, no_input: bool) -> None:
    if not 0 < fraction <= 1:
        raise UserError(f"--fraction: expected a share of the setup's torque limit in (0, 1], found {fraction:g}")
    if not 0.05 <= pulse_s <= 3:
        raise UserError(f"--pulse-s: expected seconds in 0.05..3, found {pulse_s:g}")
    if no_input and not yes:
        raise UserError("jog moves a wheel only after confirmation: pass --yes to confirm non-interactively")


def _drivetrains(prof: Profile, setup: str, chosen: list[int]) -> list[int]:
    driven = list(prof.setup(setup).driven)
    for k in chosen:
        if k not in driven:
            raise UserError(f"--drivetrain: expected one of {driven} (driven in {setup}), found {k}")
    return sorted(set(chosen)) if chosen else sorted(driven)


def _write(profile: str | None, out: Path, results: list[JogResult], force: bool) -> Path:
    day = dt.date.today().isoformat()

    def edit(doc: dict) -> None:
        for r in results:
            if r.measured_direction is not None:
                set_drivetrain(doc, r.drivetrain, "direction", r.measured_direction,
                               f"measured: crawlerbench jog on {day}, node {r.node_id}: {r.torque_nm:+.3g} Nm "
                               f"turned the wheel {r.angle_rad * r.profile_direction:+.4f} rad in the drive's frame")
            if r.polarity is not None:
                set_drivetrain(doc, r.drivetrain, "polarity", r.polarity,
                               f"measured: 0x3000:04 bit 0 read from node {r.node_id} on {day} (crawlerbench jog)")

    return write_profile(profile, out, edit, force)


def _jog_all(bench_for: object, prof: Profile, trains: list[int], torque_nm: float, pulse_s: float,
             confirm: bool, say: Callable[[str], None], guard: InterruptGuard) -> list[JogResult]:
    """Each drivetrain in turn. Any of INT, TERM, HUP, QUIT during a pulse ends it in the safe stop (a
    second one during the stop: disable at once), as in ``run``, and no further drive is jogged."""
    results = []
    for k in trains:
        node = prof.node_id(k)
        if confirm and not typer.confirm(f"Jog drivetrain {k} (node {node}): {torque_nm:+.3g} Nm for {pulse_s:g} s?",
                                         default=False):
            say(f"drivetrain {k} (node {node}): skipped by the operator")
            continue
        with bench_for() as bench:  # type: ignore[operator]
            bench.imu_required = False
            adopt_drive_polarity(bench, say)
            guard.enter("bring-up")  # a signal already received: no further drive moves
            guard.drives_live = True
            try:
                result = jog_one(bench, k, torque_nm, pulse_s, stop=lambda b: stop_drives(b, guard)[0])
            except (DriveError, JogError) as exc:
                result = JogResult(k, node, torque_nm, pulse_s, problems=[str(exc)])
            finally:
                guard.drives_live = False
        guard.enter("between")
        say(f"drivetrain {k} (node {node}): {torque_nm:+.3g} Nm for {pulse_s:g} s: own wheel "
            f"{result.angle_rad:+.4f} rad, peak {result.peak_speed_rad_s:+.3f} rad/s; other wheels "
            + ", ".join(f"{j}: {x:+.4f} rad" for j, x in result.others_rad.items()))
        results.append(result)
    for line in resolve_directions(results):
        say(f"note: {line}")
    for result in results:
        say(result.verdict())
    return results


@guarded
def jog_command(
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    profile: str | None = PROFILE_OPTION,
    setup: str = typer.Option("3wd", "--setup", help="Whose torque limit applies and which drivetrains have motors."),
    drivetrain: list[int] = typer.Option([], "--drivetrain", help="Jog only this drivetrain (repeatable)."),
    fraction: float = typer.Option(0.1, "--fraction", help="Pulse torque as a share of the setup's limit (0..1]."),
    pulse_s: float = typer.Option(0.5, "--pulse-s", help="Pulse length in seconds (0.05..3)."),
    yes: bool = typer.Option(False, "--yes", help="Jog without asking (scripts)."),
    no_input: bool = typer.Option(False, "--no-input", help="Never prompt (refuses without --yes)."),
    out: Path | None = typer.Option(None, "--out", help="Write the profile with the measured directions here."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out file."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
) -> None:
    """Pulse each drive alone and report which way its wheel turned; exit 1 if any disagrees with the profile."""
    check_setup(setup)
    _check_options(fraction, pulse_s, yes, no_input)
    prof = load_profile(profile).doc
    trains = _drivetrains(prof, setup, drivetrain)
    torque_nm = fraction * prof.setup(setup).torque_limit_nm.value
    settings = bus_settings(interface, channel, bitrate, prof)
    target = err_console if as_json else console

    def say(line: str) -> None:
        target.print(line, markup=False, soft_wrap=True)

    refuse_existing(out, force)
    with Bench.open(settings, prof, setup, imu_required=False) as probe_bench:
        missing = missing_drives(probe_bench)
    if missing:
        for line in missing:
            say(f"missing: {line}")
        raise typer.Exit(EXIT_BUS)
    with interrupt_guard() as guard:
        results = _jog_all(lambda: Bench.open(settings, prof, setup, imu_required=False), prof, trains,
                           torque_nm, pulse_s, not yes, say, guard)
    disagree = [r for r in results if not r.agrees]
    if out is not None and results:
        say(f"wrote {_write(profile, out, results, force)}")
    if as_json:
        typer.echo(json.dumps({"torque_nm": torque_nm, "pulse_s": pulse_s, "results": [r.as_dict() for r in results],
                               "all_agree": not disagree and bool(results)}, indent=2))
    if not results:
        say("nothing was jogged")
        raise typer.Exit(EXIT_FAIL)
    say("all jogged drivetrains agree with the profile" if not disagree else
        "disagree: " + ", ".join(f"drivetrain {r.drivetrain}" for r in disagree))
    raise typer.Exit(EXIT_OK if not disagree else EXIT_FAIL)


def register(app: typer.Typer) -> None:
    app.command("jog")(jog_command)
