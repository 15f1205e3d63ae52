"""`crawlerbench imu-sniff`: listen, list the periodic frames, find the IMU's rate field, propose `can.imu`.

Schedule: still (``--still-s``), motion (``--motion-s``), still again (half as long). The motion is a
jog of the crawler by the bench itself (``--jog``: every driven wheel at ``--fraction`` of the setup's
limit; the crawler rate from the wheel speeds is the reference), or the operator turning the sensor
or the crawler (``--rate R``: about R rad/s, its sign the positive way; without it the fields are only
ranked and the scale stays unknown). ``--no-input`` follows the schedule without prompts.
Exit 0: a field tracks the motion (and ``--out`` was written); 1: none does, or no reference;
2: bad input; 3: bus or drives missing.
"""

from __future__ import annotations

import datetime as dt
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import numpy as np
import typer

from ..bus import connect_network
from ..config import load_profile
from ..config.profile import Profile
from ..devices.bench import Bench
from ..devices.epos4 import DriveError
from ..devices.imu_sniff import Candidate, candidates, periodic_ids, sampled_reference, step_reference, tracks
from ..devices.jog import JogError, missing_drives
from ..protocol import cobid
from ..protocol.nmt import NMT_START
from ..runtime.interrupts import InterruptGuard, interrupt_guard
from ..runtime.loop import stop_drives
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import EXIT_BUS, EXIT_FAIL, EXIT_OK, UserError, check_setup, console, err_console, guarded
from .profile_out import refuse_existing, write_profile
from .trial_options import PROFILE_OPTION

Say = Callable[[str], None]
SCALE_SPREAD_WARN = 0.03  # a scale known to worse than ±3 % (one standard error) is said so


class _Collector(can.Listener):
    """Every data frame the bus delivers, with its monotonic reception time."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, int, bytes]] = []

    def on_message_received(self, msg: can.Message) -> None:
        if not (msg.is_error_frame or msg.is_remote_frame):
            self.frames.append((time.monotonic(), msg.arbitration_id, bytes(msg.data)))


def _own_ids(prof: Profile) -> set[int]:
    """The IDs of the drives, the master and the protocol itself: never the IMU's rate."""
    ids = {cobid.COB_SYNC, cobid.COB_NMT, cobid.COB_HEARTBEAT + prof.can.master_node_id.value}
    for k in (1, 2, 3):
        n = prof.node_id(k)
        ids |= {cobid.emcy(n), cobid.heartbeat(n), cobid.sdo_response(n), cobid.sdo_request(n)}
        ids |= {base + n for base in (*cobid.COB_TPDO, *cobid.COB_RPDO)}
    return ids


def _least_slipping(wheel_speed_rad_s: np.ndarray) -> float:
    """The crawler's rate as the wheels see it: a driven wheel slips forward (it turns faster than it
    rolls), so the slowest wheel is the closest to rolling; the mean would carry every wheel's slip into
    the fitted IMU scale (seen: 12 % with the mean, on the simulated crawler at half the 3wd limit)."""
    return float(wheel_speed_rad_s[int(np.argmin(np.abs(wheel_speed_rad_s)))])


def _jog_motion(bench: Bench, prof: Profile, setup: str, fraction: float, windows: tuple[float, float, float],
                say: Say) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float]]]:
    """Still, every driven wheel at ``fraction`` of the limit, still: the crawler rate the wheels report,
    and each phase's (start, end) in monotonic time."""
    driven = [k - 1 for k in prof.setup(setup).driven]
    torque = np.zeros(3)
    torque[driven] = fraction * prof.setup(setup).torque_limit_nm.value
    radius = prof.crawler.wheel_radius_m.value / (prof.crawler.member_diameter_m.value / 2)
    times, rates, phases = [], [], []
    bench.bring_up()
    for phase, (seconds, command) in enumerate(zip(windows, (np.zeros(3), torque, np.zeros(3)), strict=True)):
        say(["still", f"jog: {command[driven[0]]:.3g} Nm on drivetrains {prof.setup(setup).driven}", "still"][phase]
            + f" for {seconds:g} s")
        begin = time.monotonic()
        end = begin + seconds
        phases.append((begin, end))
        while time.monotonic() < end:
            start = time.monotonic()
            m = bench.cycle(command)
            if m.faults:
                raise JogError("; ".join(m.faults))
            times.append(m.t_s)
            rates.append(_least_slipping(m.wheel_speed_rad_s[driven]) * radius)
            time.sleep(max(0.0, bench.period_s - (time.monotonic() - start)))
    return np.array(times), np.array(rates), phases


def _operator_motion(windows: tuple[float, float, float], rate: float | None, prompt: bool,
                     say: Say) -> list[tuple[float, float]]:
    """The operator's schedule; each phase's (start, end) in monotonic time (a prompt waits for Enter)."""
    texts = ("keep the sensor still", "turn the sensor (or the crawler) the positive way"
             + (f" at about {rate:g} rad/s" if rate is not None else ""), "keep it still again")
    phases = []
    for seconds, text in zip(windows, texts, strict=True):
        if prompt:
            typer.prompt(f"{text} for {seconds:g} s: press Enter to start", default="", show_default=False)
        say(f"{text} ({seconds:g} s)")
        begin = time.monotonic()
        time.sleep(seconds)
        phases.append((begin, time.monotonic()))
    return phases


def _steady(motion: tuple[float, float]) -> tuple[float, float]:
    """The motion window's second half: the crawler (or the hand) has reached its rate by then."""
    return (motion[0] + 0.5 * (motion[1] - motion[0]), motion[1])


def _listen(settings: object, prof: Profile, setup: str, opts: dict, say: Say,
            guard: InterruptGuard) -> tuple[list, tuple, Callable | None, tuple]:
    """Capture the schedule's frames; returns (frames, still window, reference or None, steady motion
    window). A signal during
    the jog ends it in the safe stop (a second one: disable at once), as in ``run``."""
    windows = (opts["still_s"], opts["motion_s"], opts["still_s"] / 2)
    network = connect_network(settings)  # type: ignore[arg-type]
    collector = _Collector()
    network.notifier.add_listener(collector)
    try:
        network.send_message(cobid.COB_NMT, bytes([NMT_START, prof.can.imu_node_id.value]))
        if not opts["jog"]:
            phases = _operator_motion(windows, opts["rate"], opts["prompt"], say)
            ref = step_reference(phases[1], opts["rate"]) if opts["rate"] is not None else None
            return collector.frames, phases[0], ref, _steady(phases[1])
        bench = Bench(network, prof, setup, imu_required=False)
        try:
            missing = missing_drives(bench)
            if missing:
                raise UserError("; ".join(missing) + " (--jog needs every drive)", EXIT_BUS)
            guard.enter("bring-up")
            guard.drives_live = True
            try:
                times, rates, phases = _jog_motion(bench, prof, setup, opts["fraction"], windows, say)
            finally:
                if bench.started:
                    stop_drives(bench, guard)
                guard.drives_live = False
        finally:
            bench.close()
        return collector.frames, phases[0], sampled_reference(times, rates), _steady(phases[1])
    finally:
        network.disconnect()


def _proposal(best: Candidate, prof: Profile, how: str) -> dict:
    kind = "canopen-tpdo" if best.can_id == cobid.COB_TPDO[0] + prof.can.imu_node_id.value else "raw"
    spread = f", scale ±{100 * best.scale_rel_se:.1f} %" if np.isfinite(best.scale_rel_se) else ""
    source = (f"measured: crawlerbench imu-sniff on {dt.date.today().isoformat()} ({how}; correlation "
              f"{best.correlation:+.3f}, noise {best.noise_rad_s:.2g} rad/s{spread})")
    return best.framing(kind, source).model_dump()


def _set_imu(doc: Any, section: dict) -> None:
    """``can.imu`` = the proposal, its COB-ID written in hex as users write it."""
    from ..config.edit import hex_int

    doc["can"]["imu"] = {**section, "can_id": hex_int(section["can_id"], 3)}


def _report(ids: list, ranked: list[Candidate], say: Say) -> None:
    say("periodic frames:")
    for p in ids:
        say(f"  0x{p.can_id:03X}  {p.rate_hz:7.2f} Hz  DLC {','.join(map(str, p.dlcs))}  changing bytes "
            f"{list(p.changing) or '-'}{'  (EasyProfile stream)' if p.easyprofile else ''}")
    say("best candidates (correlation with the motion, stationary noise):")
    for c in ranked[:5]:
        say(f"  {c.describe():40s} r={c.correlation:+.3f}  noise={c.noise_rad_s:.3g} rad/s  "
            f"({c.samples} samples)")


def _check(still_s: float, motion_s: float, fraction: float, jog: bool, rate: float | None, yes: bool,
           no_input: bool) -> None:
    if not (0.5 <= still_s <= 60 and 0.5 <= motion_s <= 60):
        raise UserError(f"--still-s / --motion-s: expected seconds in 0.5..60, found {still_s:g} / {motion_s:g}")
    if not 0 < fraction <= 1:
        raise UserError(f"--fraction: expected a share of the setup's torque limit in (0, 1], found {fraction:g}")
    if jog and rate is not None:
        raise UserError("--jog and --rate: expected one reference for the motion, found both")
    if rate is not None and not (np.isfinite(rate) and rate != 0):
        raise UserError(f"--rate: expected a non-zero rate in rad/s, found {rate:g}")
    if jog and no_input and not yes:
        raise UserError("--jog moves the crawler only after confirmation: pass --yes to confirm non-interactively")


@guarded
def imu_sniff_command(
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    profile: str | None = PROFILE_OPTION,
    setup: str = typer.Option("3wd", "--setup", help="With --jog: which wheels push, and whose torque limit."),
    still_s: float = typer.Option(3.0, "--still-s", help="Seconds still before the motion (and half after it)."),
    motion_s: float = typer.Option(4.0, "--motion-s", help="Seconds of motion."),
    jog: bool = typer.Option(False, "--jog", help="Move the crawler with its drives; the wheels give the reference."),
    fraction: float = typer.Option(0.75, "--fraction", help="With --jog: share of the setup's torque limit."),
    rate: float | None = typer.Option(None, "--rate", help="The rate (rad/s) you turn the sensor at, sign = positive."),
    yes: bool = typer.Option(False, "--yes", help="With --jog: move without asking."),
    no_input: bool = typer.Option(False, "--no-input", help="Never prompt: follow the listening schedule."),
    out: Path | None = typer.Option(None, "--out", help="Write the profile with the proposed can.imu here."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out file."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Find the IMU's rate field on the bus and propose the profile's can.imu section."""
    check_setup(setup)
    _check(still_s, motion_s, fraction, jog, rate, yes, no_input)
    refuse_existing(out, force)
    prof = load_profile(profile).doc
    settings = bus_settings(interface, channel, bitrate, prof)
    target = err_console if as_json else console

    def say(line: str) -> None:
        target.print(line, markup=False, soft_wrap=True)

    if jog and not yes and not typer.confirm(f"Move the crawler: drivetrains {prof.setup(setup).driven} at "
                                             f"{fraction:g} of the {setup} limit for {motion_s:g} s?", default=False):
        raise UserError("not confirmed by the operator; nothing was enabled", EXIT_FAIL)
    opts = {"still_s": still_s, "motion_s": motion_s, "jog": jog, "rate": rate, "fraction": fraction,
            "prompt": not no_input}
    try:
        with interrupt_guard() as guard:
            frames, still, ref, steady = _listen(settings, prof, setup, opts, say, guard)
    except (DriveError, JogError) as exc:  # after the safe stop: the drives are off
        raise UserError(f"--jog stopped: {exc}", EXIT_FAIL) from None
    ids = periodic_ids(frames, exclude=_own_ids(prof))
    ranked = candidates(frames, ids, still, ref, steady)
    _report(ids, ranked, say)
    found = bool(ranked) and ref is not None and tracks(ranked[0])
    section = _proposal(ranked[0], prof, "jog" if jog else f"turned at {rate:g} rad/s") if found else None
    if section is not None:
        say("proposed can.imu: " + json.dumps(section))
        if not ranked[0].scale_rel_se <= SCALE_SPREAD_WARN:
            say(f"note: the scale is known only to ±{100 * ranked[0].scale_rel_se:.1f} % (one standard error): the "
                "motion was small against the sensor's noise; a longer --motion-s or a higher --fraction narrows it")
        if out is not None:
            write_profile(profile, out, lambda doc: _set_imu(doc, section), force)
            say(f"wrote {out}")
    else:
        say("no field tracks the motion" if ref is not None else
            "no reference for the motion (--jog or --rate): the fields are ranked, the scale is unknown")
    if as_json:
        typer.echo(json.dumps({"periodic": [p.__dict__ for p in ids], "candidates": [c.__dict__ for c in ranked[:10]],
                               "proposed": section}, indent=2, default=str))
    raise typer.Exit(EXIT_OK if section is not None else EXIT_FAIL)


def register(app: typer.Typer) -> None:
    app.command("imu-sniff")(imu_sniff_command)
