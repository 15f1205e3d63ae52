"""`crawlerbench commission`: read the drives, compare with the profile, write a profile from them."""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path

import typer
from rich.table import Table

from ..bus import BusSendError, BusSettings, TraceError, connect_network
from ..config import Profile, load_profile
from ..devices.commission import READS, Commissioning, commission, fmt_value, profile_updates, where
from ..devices.od_check import default_cycle_ms, require_od_file
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, TRACE_OPTION, bus_settings
from .common import EXIT_BUS, EXIT_FAIL, EXIT_OK, UserError, check_positive, console, guarded
from .profile_out import refuse_existing


def _table(result: Commissioning, profile: Profile, where_: str) -> Table:
    table = Table(title=f"Drives on {where_} vs profile {profile.name}")
    table.add_column("object")
    table.add_column("profile")
    for r in result.readings:
        table.add_column(f"node {r.node_id} (dt {r.drivetrain})")
    ident = profile.can.drive
    for read in READS:
        want = getattr(ident, read.field).value if read.field else None
        cells = []
        for r in result.readings:
            if not r.answered and read.key not in r.values:
                cells.append("-")
            elif read.key in r.absent:
                cells.append("absent")
            else:
                value = r.values.get(read.key)
                same = read.field is None or want is None or round(float(want)) == value
                cells.append(fmt_value(read, value) if same else f"[yellow]{fmt_value(read, value)}[/]")
        profile_cell = fmt_value(read, want) if read.field else ""
        table.add_row(f"{where(read)} {read.text}", profile_cell, *cells)
    return table


def _doc(result: Commissioning, settings: BusSettings, profile_path: str, written: Path | None,
         updates: dict) -> dict:
    return {
        "ok": result.ok, "written": str(written) if written else None, "profile": profile_path,
        "bus": {"interface": settings.interface, "channel": settings.channel, "bitrate": settings.bitrate},
        "missing": result.missing, "problems": result.problems, "notes": result.notes, "changes": result.changes,
        "nodes": [{"node_id": r.node_id, "drivetrain": r.drivetrain, "answered": r.answered, "error": r.error,
                   "values": r.values, "absent": r.absent} for r in result.readings],
        "updates": {k: {"value": v, "source": s} for k, (v, s, _) in updates.items()},
    }


def _report(result: Commissioning, written: Path | None, n_updates: int, out: Path | None) -> None:
    for prefix, lines in (("missing", result.missing), ("problem", result.problems), ("note", result.notes),
                          ("differs from the profile", result.changes)):
        for line in lines:
            console.print(f"{prefix}: {line}", markup=False, soft_wrap=True)
    if result.missing:
        console.print("not written: drive(s) missing", markup=False)
    elif result.problems:
        console.print("not written: the drives disagree or cannot be used", markup=False)
    elif written is not None:
        console.print(f"wrote {written}: {n_updates} can.drive value(s) from the drives", markup=False, soft_wrap=True)
    elif not result.changes:
        console.print("drives agree with each other and with the profile", markup=False)
    else:
        console.print("drives agree with each other; --out FILE writes a profile with their values", markup=False,
                      soft_wrap=True)


@guarded
def commission_command(
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    profile: str | None = typer.Option(None, "--profile", help="Profile to start from (default lab-crawler)."),
    out: Path | None = typer.Option(None, "--out", help="Write a profile with the drives' values to this file."),
    force: bool = typer.Option(False, "--force", help="Overwrite --out if it exists."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    timeout: float | None = typer.Option(None, "--timeout", help="SDO timeout per read, s (default: the profile's)."),
    od: str | None = typer.Option(None, "--od", help="The drives' EDS/DCF: checked before the bus is opened."),
    trace: str | None = TRACE_OPTION,
) -> None:
    """Read identity, motor data and scaling from each drive; exit 0 agreed (and written), 1 the drives
    disagree, 3 bus or drives missing, 2 bad input. Reads only: nothing is configured or enabled."""
    check_positive(timeout, "--timeout")
    loaded = load_profile(profile)
    prof = loaded.doc
    require_od_file(prof, loaded.path, od, default_cycle_ms(prof))
    refuse_existing(out, force)
    settings = bus_settings(interface, channel, bitrate, prof)
    try:
        network = connect_network(settings, trace)
    except TraceError as exc:
        raise UserError(f"--trace: {exc}") from None
    try:
        result = commission(network, prof, timeout_s=timeout)
    except BusSendError as exc:
        raise UserError(f"{settings.describe()}: {exc}", EXIT_BUS) from None
    finally:
        network.disconnect()
    updates = profile_updates(result, _dt.date.today().isoformat()) if result.ok else {}
    written = None
    if result.ok and out is not None:
        from ..config.edit import set_sourced, write_profile_atomically  # ruamel.yaml only when writing

        text = set_sourced(Path(loaded.path).read_text(encoding="utf-8"), ("can", "drive"), updates, loaded.path)
        write_profile_atomically(out, text)
        written = out
    if as_json:
        typer.echo(json.dumps(_doc(result, settings, loaded.path, written, updates), indent=2))
    else:
        console.print(_table(result, prof, settings.describe()))
        _report(result, written, len(updates), out)
    raise typer.Exit(EXIT_BUS if result.missing else EXIT_FAIL if result.problems else EXIT_OK)


def register(app: typer.Typer) -> None:
    app.command("commission")(commission_command)
