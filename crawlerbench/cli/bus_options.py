"""The CAN bus options every bus command shares (-i/-c/-b, --trace), and their resolution."""

from __future__ import annotations

import typer

from ..bus import BusSettings, BusSettingsError, resolve_bus_settings
from ..config.profile import Profile
from .common import UserError

INTERFACE_OPTION = typer.Option(
    None, "-i", "--interface", help="python-can interface (socketcan, virtual, pcan, ...); env CAN_INTERFACE."
)
CHANNEL_OPTION = typer.Option(None, "-c", "--channel", help="CAN channel (can0, vcan0, ...); env CAN_CHANNEL.")
BITRATE_OPTION = typer.Option(None, "-b", "--bitrate", help="Bit rate in bit/s; env CAN_BITRATE.")
TRACE_OPTION = typer.Option(
    None, "--trace", help="Write a raw CAN trace: .log (candump, default), .blf or .asc by suffix."
)


def bus_settings(interface: str | None, channel: str | None, bitrate: int | None, profile: Profile) -> BusSettings:
    """Command line > env > python-can config file > the profile's can: section."""
    if bitrate is not None and bitrate <= 0:
        raise UserError(f"--bitrate: expected a positive integer in bit/s, found {bitrate}")
    try:
        return resolve_bus_settings(
            interface, channel, bitrate,
            default_interface=profile.can.interface, default_channel=profile.can.channel,
            default_bitrate=profile.can.bitrate.value,
        )
    except BusSettingsError as exc:
        raise UserError(str(exc)) from None
