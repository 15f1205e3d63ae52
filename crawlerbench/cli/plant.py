"""`crawlerbench plant`: run the simulated crawler (3 EPOS4 + IMU + model) on a bus until Ctrl-C."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import can
import typer

from ..bus import BusSettings, open_bus
from ..config import ConfigError, load_profile, load_scenario
from ..config.scenario import FAULT_KINDS
from ..devices.occupancy import nodes_answering
from ..devices.od_check import load_od_file, missing_objects
from ..sim.cia402 import State
from ..sim.faults import describe, parse_fault_option
from ..sim.plant import SimulatedPlant
from ..trial.record import write_atomic
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import EXIT_FAIL, UserError, check_positive, check_setup, console, guarded, is_tty

STATUS_PERIOD_TTY_S = 0.25
STATUS_PERIOD_LOG_S = 5.0
STATUS_FILE_POLL_S = 0.05  # --status-file: how often the drives' states are sampled
STATUS_FILE_REFRESH_S = 1.0  # ... and rewritten at least this often when nothing changed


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
    tick_ms: float = typer.Option(2.0, "--tick-ms", help="Period of the drives' wall-clock duties (heartbeat "
                                  "producer and consumer, event TPDOs), 0.5..20 ms; longer spares the CPU."),
    od: Path | None = typer.Option(
        None, "--od", help="Build the drives' object dictionary from this EDS/DCF instead of the built-in one "
        "(e.g. the shipped crawlerbench/sim/epos4-sim.eds, or a vendor's file)."
    ),
    imu_decoys: bool = typer.Option(False, "--imu-decoys", help="Also send frames that are not the rate: counter 0x3A0, temperature 0x3A1, noise 0x3A2."),  # noqa: E501
    status_file: Path | None = typer.Option(
        None, "--status-file", help="Keep the drives' own state as JSON in this file (rewritten on every state "
        "change, each second and at exit), for scripts and tests in another process."
    ),
) -> None:
    """Impersonate the crawler's drives and IMU on a CAN bus so any master can drive it."""
    check_setup(setup)
    check_positive(duration, "--duration")
    if not 0.5 <= tick_ms <= 20:
        raise UserError(f"--tick-ms: expected milliseconds in 0.5..20, found {tick_ms:g}")
    try:
        faults = [parse_fault_option(text) for text in fault]
    except ValueError as exc:
        raise UserError(str(exc)) from None
    prof = load_profile(profile).doc
    scen = load_scenario(scenario).doc
    if od is not None:
        missing = missing_objects(load_od_file(od), str(od))
        if missing:
            raise ConfigError(missing)
    settings = bus_settings(interface, channel, bitrate, prof)
    node_ids = [prof.node_id(dt) for dt in (1, 2, 3)]
    plant = _open_plant(settings, node_ids, lambda bus: SimulatedPlant(
        prof, setup, scen, bus, fast=fast, seed=seed, faults=faults, tick_s=tick_ms / 1000.0,
        od_file=str(od) if od is not None else None, imu_decoys=imu_decoys))
    mode = "lock-step (--fast)" if fast else "real time"
    console.print(
        f"simulated crawler on {settings.describe()}: drives {', '.join(map(str, node_ids))} + IMU "
        f"{prof.can.imu_node_id.value} ({prof.can.imu.kind}); profile {prof.name}, setup {setup}, scenario "
        f"{scen.name}, {mode}, seed {seed}; identity says simulated (0x1018:04 'SIM', 0x5FFF)",
        markup=False, soft_wrap=True)
    if od is not None:
        added = f" (completed from the built-in: {', '.join(plant.od_added)})" if plant.od_added else ""
        console.print(f"object dictionary: {od}{added}", markup=False, soft_wrap=True)
    for f in plant.schedule.faults:
        console.print(f"fault: {describe(f)}", markup=False)
    console.print("Ctrl-C to stop" if duration is None else f"stopping after {duration:g} s", markup=False)
    _serve(plant, duration, StatusFile(status_file, plant) if status_file is not None else None)


def _open_plant(settings: BusSettings, node_ids: list[int], make: Callable[[can.BusABC], SimulatedPlant]
                ) -> SimulatedPlant:
    """Open the bus, refuse to impersonate nodes that already answer there, build the plant on it."""
    bus = open_bus(settings)
    try:
        taken = nodes_answering(bus, node_ids, bitrate=settings.bitrate)
        if taken:
            raise UserError(
                f"{settings.describe()}: node(s) {', '.join(map(str, taken))} already answer: refusing to "
                "impersonate devices that are on the bus", EXIT_FAIL)
        return make(bus)
    except ValueError as exc:
        bus.shutdown()
        raise UserError(str(exc)) from None
    except BaseException:
        bus.shutdown()
        raise


def _serve(plant: SimulatedPlant, duration_s: float | None, status: StatusFile | None = None) -> None:
    """Run until the duration ends or Ctrl-C, keeping one status line (and the status file) up to date."""
    live = is_tty()
    period = STATUS_PERIOD_TTY_S if live else STATUS_PERIOD_LOG_S
    step = min(period, STATUS_FILE_POLL_S) if status is not None else period
    plant.start()
    started = last_line = time.monotonic()
    try:
        _show(plant.status_line(), live)
        while duration_s is None or time.monotonic() - started < duration_s:
            if status is not None:
                status.poll()
            if time.monotonic() - last_line >= period:
                _show(plant.status_line(), live)
                last_line = time.monotonic()
            time.sleep(max(0.0, min(step, duration_s - (time.monotonic() - started))) if duration_s else step)
    finally:
        plant.stop()
        if status is not None:
            status.poll(final=True)
        if live:
            sys.stdout.write("\n")
        console.print(plant.status_line(), markup=False, soft_wrap=True)


class StatusFile:
    """``--status-file``: the simulated drives' own state as one JSON document, replaced atomically.

    Sampled every STATUS_FILE_POLL_S; rewritten when a drive's CiA 402 state, NMT state or error code
    changes, at least every STATUS_FILE_REFRESH_S, and at exit (``"final": true``). Times are wall-clock
    ``time.time()`` (comparable with other processes and with the kernel's CAN timestamps); per drive,
    ``state_since`` is when its current state was first sampled, ``enabled_at`` / ``left_enabled_at`` when
    it last entered / left OPERATION ENABLED (resolution: the sampling period).
    """

    def __init__(self, path: Path, plant: SimulatedPlant):
        self.path = path
        self.plant = plant
        self._key: tuple | None = None
        self._written = 0.0
        self._seen: dict[int, dict] = {}  # node -> {state, state_since, enabled_at, left_enabled_at}
        path.parent.mkdir(parents=True, exist_ok=True)

    def poll(self, final: bool = False) -> None:
        s = self.plant.status()
        now = time.time()
        for d in s.drives:
            seen = self._seen.setdefault(d.node_id, {"state": None, "state_since": now, "enabled_at": None,
                                                      "left_enabled_at": None})
            if d.state != seen["state"]:
                if d.state == State.OPERATION_ENABLED:
                    seen["enabled_at"] = now
                elif seen["state"] == State.OPERATION_ENABLED:
                    seen["left_enabled_at"] = now
                seen["state"], seen["state_since"] = d.state, now
        key = tuple((d.state, d.nmt_state, d.error_code) for d in s.drives)
        if not final and key == self._key and now - self._written < STATUS_FILE_REFRESH_S:
            return
        self._key, self._written = key, now
        drives = []
        for d in s.drives:
            seen = self._seen[d.node_id]
            drives.append(dataclasses.asdict(d) | {"state": d.state.name, "state_since": seen["state_since"],
                                                   "enabled_at": seen["enabled_at"],
                                                   "left_enabled_at": seen["left_enabled_at"]})
        doc = {"written_at": now, "pid": os.getpid(), "final": final, "t_s": s.t_s, "scenario_t_s": s.scenario_t_s,
               "syncs": s.syncs, "imu_samples": s.imu_samples, "active_faults": list(s.active_faults),
               "fast": s.fast, "drives": drives}
        write_atomic(self.path, json.dumps(doc, indent=1), durable=final)  # fsynced once, at the end


def _show(line: str, live: bool) -> None:
    if live:
        sys.stdout.write("\r" + line + "\x1b[K")
        sys.stdout.flush()
    else:
        console.print(line, markup=False, soft_wrap=True)


def register(app: typer.Typer) -> None:
    app.command("plant")(plant_command)
