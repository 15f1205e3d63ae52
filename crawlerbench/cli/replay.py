"""`crawlerbench replay`: play a recorded CAN trace onto a bus (decoder regression tests, demos)."""

from __future__ import annotations

import typer

from ..bus.open import open_bus
from ..config import load_profile
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import UserError, check_positive, console, guarded


@guarded
def replay(
    trace: str = typer.Argument(..., help="CAN trace (.log candump as written by `crawlerbench run`, .asc, .blf)"),
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    speed: float = typer.Option(1.0, "--speed", help="time scale: 2 plays twice as fast, 0.5 half as fast"),
    max_gap_s: float = typer.Option(60.0, "--max-gap", help="shorten recorded silences longer than this [s]"),
    profile: str | None = typer.Option(None, "--profile", help="profile for the default bus (its can: section)"),
) -> None:
    """Send every frame of TRACE onto the bus with its recorded relative timing."""
    from ..identify.replay import TraceReadError, check_trace, replay_trace

    check_positive(speed, "--speed")
    check_positive(max_gap_s, "--max-gap")
    try:
        summary = check_trace(trace)
    except TraceReadError as exc:
        raise UserError(str(exc)) from None
    settings = bus_settings(interface, channel, bitrate, load_profile(profile).doc)
    bus = open_bus(settings)
    try:
        console.print(f"[replay] {summary.frames} frames over {summary.duration_s:.3f} s onto "
                      f"{settings.describe()} at x{speed:g}")
        stats = replay_trace(trace, bus, speed=speed, max_gap_s=max_gap_s)
    except TraceReadError as exc:
        raise UserError(str(exc)) from None
    finally:
        bus.shutdown()
    extra = f", {stats.skipped_error_frames} error frame(s) not sent" if stats.skipped_error_frames else ""
    console.print(f"[replay] sent {stats.sent} frames in {stats.wall_s:.3f} s{extra}")


def register(app: typer.Typer) -> None:
    app.command("replay")(replay)
