"""`crawlerbench probe`: which CANopen nodes are on the bus, and do they match the profile."""

from __future__ import annotations

import json

import typer
from rich.table import Table

from ..bus import BusSendError, TraceError, connect_network
from ..config import load_profile
from ..devices.od_check import default_cycle_ms, require_od_file
from ..devices.probe import ProbeResult, probe
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, TRACE_OPTION, bus_settings
from .common import EXIT_BUS, EXIT_FAIL, EXIT_OK, UserError, console, guarded


def _hex(value: int | None) -> str:
    return "-" if value is None else f"0x{value:08X}"


def _table(result: ProbeResult, where: str) -> Table:
    table = Table(title=f"CANopen nodes on {where}")
    for col in ("node", "kind", "vendor", "product", "revision", "NMT state", "profile", "note"):
        table.add_column(col)
    for n in result.nodes:
        verdict = "-" if n.matches is None else ("[green]match[/]" if n.matches else "[red]MISMATCH[/]")
        table.add_row(str(n.node_id), n.kind, _hex(n.vendor_id), _hex(n.product_code), _hex(n.revision),
                      n.nmt_state or "-", verdict if n.expected is None else f"{verdict} ({n.expected})", n.note)
    return table


@guarded
def probe_command(
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    profile: str | None = typer.Option(None, "--profile", help="Profile name or path (default lab-crawler)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    timeout: float = typer.Option(1.0, "--timeout", help="Seconds to listen for answers (0.05..30)."),
    all_ids: bool = typer.Option(
        False, "--all", help="Ask every node ID 1..127 (paced for the transmit queue), not only the profile's."
    ),
    od: str | None = typer.Option(None, "--od", help="The drives' EDS/DCF: checked before the bus is opened."),
    trace: str | None = TRACE_OPTION,
) -> None:
    """Scan the bus; exit 0 when every profile node is present and matches, 1 otherwise, 3 without a bus."""
    if not 0.05 <= timeout <= 30:
        raise UserError(f"--timeout: expected seconds in 0.05..30, found {timeout:g}")
    loaded = load_profile(profile)
    prof = loaded.doc
    require_od_file(prof, loaded.path, od, default_cycle_ms(prof))
    settings = bus_settings(interface, channel, bitrate, prof)
    try:
        network = connect_network(settings, trace)
    except TraceError as exc:
        raise UserError(f"--trace: {exc}") from None
    try:
        result = probe(network, prof, timeout_s=timeout, all_ids=all_ids)
    except BusSendError as exc:
        raise UserError(f"{settings.describe()}: {exc}", EXIT_BUS) from None
    finally:
        network.disconnect()
    if as_json:
        doc = result.to_dict() | {"bus": {"interface": settings.interface, "channel": settings.channel,
                                          "bitrate": settings.bitrate, "origin": settings.origin}}
        typer.echo(json.dumps(doc, indent=2))
    else:
        console.print(_table(result, settings.describe()))
        for line in result.missing:
            console.print(f"missing: {line}", markup=False)
        if result.send_retries:
            console.print(f"transmit queue full: {result.send_retries} send(s) retried", markup=False)
        console.print("all profile nodes present" if result.complete else "incomplete", markup=False)
    raise typer.Exit(EXIT_OK if result.complete else EXIT_FAIL)


def register(app: typer.Typer) -> None:
    app.command("probe")(probe_command)
