"""`crawlerbench plant`: run the simulated crawler (3 EPOS4 + IMU + model) on a bus until Ctrl-C."""

from __future__ import annotations

import sys
import time

import typer

from ..bus import open_bus
from ..config import load_profile, load_scenario
from ..config.scenario import FAULT_KINDS
from ..sim.faults import describe, parse_fault_option
from ..sim.occupancy import nodes_answering
from ..sim.plant import SimulatedPlant
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import EXIT_FAIL, UserError, check_setup, console, guarded, is_tty

STATUS_PERIOD_TTY_S = 0.25
STATUS_PERIOD_LOG_S = 5.0


@guarded
def plant_command(
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    profile: str | None = typer.Option(None, "--profile", help="Profile name or path (default lab-crawler)."),
    setup: str = typer.Option("3wd", "--setup", help="1wd, 2wd or 3wd: which drivetrains carry a motor."),
    scenario: str = typer.Option("nom", "--scenario", help="Scenario name or path (surface, start angle, faults)."),
    fast: bool = typer.Option(False, "--fast", help="Lock-step: each SYNC advances the plant by one period."),
    seed: int = typer.Option(0, "--seed", help="Seed for sensor noise and frame faults."),
    fault: list[str] = typer.Option(
        [], "--fault", help=f"Ad-hoc fault KIND:key=value,... (KIND: {', '.join(FAULT_KINDS)}; keys as in "
        "scenario faults: at, until, by, node, share, delay_ms, code). Repeatable."
    ),
    duration: float | None = typer.Option(None, "--duration", help="Stop after this many seconds (default: Ctrl-C)."),
) -> None:
    """Impersonate the crawler's drives and IMU on a CAN bus so any master can drive it."""
    check_setup(setup)
    if duration is not None and not duration > 0:
        raise UserError(f"--duration: expected seconds > 0, found {duration:g}")
    try:
        faults = [parse_fault_option(text) for text in fault]
    except ValueError as exc:
        raise UserError(str(exc)) from None
    prof = load_profile(profile).doc
    scen = load_scenario(scenario).doc
    settings = bus_settings(interface, channel, bitrate, prof)
    node_ids = [prof.node_id(dt) for dt in (1, 2, 3)]
    bus = open_bus(settings)
    try:
        taken = nodes_answering(bus, node_ids)
        if taken:
            raise UserError(
                f"{settings.describe()}: node(s) {', '.join(map(str, taken))} already answer: refusing to "
                "impersonate devices that are on the bus", EXIT_FAIL)
        plant = SimulatedPlant(prof, setup, scen, bus, fast=fast, seed=seed, faults=faults)
    except ValueError as exc:
        bus.shutdown()
        raise UserError(str(exc)) from None
    except BaseException:
        bus.shutdown()
        raise
    mode = "lock-step (--fast)" if fast else "real time"
    console.print(
        f"simulated crawler on {settings.describe()}: drives {', '.join(map(str, node_ids))} + IMU "
        f"{prof.can.imu_node_id.value} ({prof.can.imu.kind}); profile {prof.name}, setup {setup}, scenario "
        f"{scen.name}, {mode}, seed {seed}; identity says simulated (0x1018:04 'SIM', 0x5FFF)",
        markup=False, soft_wrap=True)
    for f in plant.schedule.faults:
        console.print(f"fault: {describe(f)}", markup=False)
    console.print("Ctrl-C to stop" if duration is None else f"stopping after {duration:g} s", markup=False)
    _serve(plant, duration)


def _serve(plant: SimulatedPlant, duration_s: float | None) -> None:
    """Run until the duration ends or Ctrl-C, keeping one status line up to date."""
    live = is_tty()
    period = STATUS_PERIOD_TTY_S if live else STATUS_PERIOD_LOG_S
    plant.start()
    started = time.monotonic()
    try:
        while duration_s is None or time.monotonic() - started < duration_s:
            _show(plant.status_line(), live)
            time.sleep(min(period, duration_s - (time.monotonic() - started)) if duration_s else period)
    finally:
        plant.stop()
        if live:
            sys.stdout.write("\n")
        console.print(plant.status_line(), markup=False, soft_wrap=True)


def _show(line: str, live: bool) -> None:
    if live:
        sys.stdout.write("\r" + line + "\x1b[K")
        sys.stdout.flush()
    else:
        console.print(line, markup=False, soft_wrap=True)


def register(app: typer.Typer) -> None:
    app.command("plant")(plant_command)
