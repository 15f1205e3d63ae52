"""Jog: one drive at a time, a short small torque pulse, and which way it really moved the crawler.

The pulse goes through the bench's own unit conversion, so a positive pulse moves the crawler the
positive way exactly when the profile's ``direction`` for that drivetrain is right. The drive's own
encoder cannot show that (a motor turns its encoder the way of its torque however it is mounted); the
other wheels, rolled by the crawler, can: ``resolve_directions``. Every path out of a jog ends in the bench's
safe stop (zero torque, quick stop and its ramp, disable voltage); a second Ctrl-C during that stop
disables at once.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import FailedError
from .bench import Bench, StopReport, stop_record
from .epos4 import DriveError

MIN_ANGLE_RAD = 0.0005  # wheel travel that counts as motion: 0.04 motor turns through 494:1, some 160
# increments at 4096 per turn (a clamped crawler barely moves for one wheel at 10 % torque: 0.0017 rad)


class JogError(FailedError):
    """A jog that could not be done (fault during the pulse, drive refused); the message says why."""


@dataclass
class JogResult:
    """One drive's pulse: what was commanded, what the wheel did, and what the profile should say."""

    drivetrain: int
    node_id: int
    torque_nm: float
    pulse_s: float
    angle_rad: float = 0.0  # wheel travel during pulse + settle, in the profile's frame
    others_rad: dict[int, float] = field(default_factory=dict)  # the other wheels' travel (drivetrain -> rad)
    peak_speed_rad_s: float = 0.0  # largest |speed| seen, signed, in the profile's frame
    profile_direction: int = 1
    polarity: int | None = None  # 0x3000:04 bit 0 on the drive (None: no such object)
    measured_direction: int | None = None  # the direction the profile should hold; None: no motion
    problems: list[str] = field(default_factory=list)
    stop: dict = field(default_factory=dict)

    @property
    def agrees(self) -> bool:
        return self.measured_direction is not None and self.measured_direction == self.profile_direction

    def verdict(self) -> str:
        where = f"drivetrain {self.drivetrain} (node {self.node_id})"
        if self.problems:
            return f"{where}: not measured: {'; '.join(self.problems)}"
        if self.measured_direction is None:
            return (f"{where}: the other wheels did not move (under {MIN_ANGLE_RAD} rad; own wheel "
                    f"{self.angle_rad:+.4f} rad): raise --fraction, or check brake and clamp")
        if self.agrees:
            return f"{where}: agrees with the profile (direction {self.profile_direction:+d})"
        return (f"{where}: DISAGREES: positive torque moved the crawler backwards; profile direction "
                f"{self.profile_direction:+d}, measured {self.measured_direction:+d}")

    def as_dict(self) -> dict:
        return {"drivetrain": self.drivetrain, "node_id": self.node_id, "torque_nm": self.torque_nm,
                "pulse_s": self.pulse_s, "angle_rad": self.angle_rad, "peak_speed_rad_s": self.peak_speed_rad_s,
                "others_rad": self.others_rad,
                "profile_direction": self.profile_direction, "polarity": self.polarity,
                "measured_direction": self.measured_direction, "agrees": self.agrees, "problems": self.problems,
                "verdict": self.verdict(), "safe_stop": self.stop}


def stop_bench(bench: Bench) -> StopReport | None:
    """The bench's safe stop; a second Ctrl-C during it disables at once (None: unconfirmed)."""
    try:
        return bench.safe_stop()
    except KeyboardInterrupt:
        bench.emergency_stop()
        return None


def _paced(bench: Bench, torque: np.ndarray, cycles: int, result: JogResult, index: int) -> None:
    """``cycles`` bench periods at ``torque``; tracks the wheel; raises JogError on any bench fault."""
    next_t = time.monotonic()
    for _ in range(cycles):
        m = bench.cycle(torque)
        if m.faults:
            raise JogError("; ".join(m.faults))
        speed = float(m.wheel_speed_rad_s[index])
        if abs(speed) > abs(result.peak_speed_rad_s):
            result.peak_speed_rad_s = speed
        next_t += bench.period_s
        rest = next_t - time.monotonic()
        if rest > 0:
            time.sleep(rest)
        else:
            next_t = time.monotonic()


Stopper = Callable[[Bench], "StopReport | None"]


def jog_one(bench: Bench, drivetrain: int, torque_nm: float, pulse_s: float, settle_s: float = 0.3,
            stop: Stopper = stop_bench) -> JogResult:
    """Bring the bench up with only ``drivetrain`` enabled, pulse it, stop safely; the bench is left stopped.

    Raises DriveError / BringUpError from the bring-up (nothing moved) and JogError for a fault during the
    pulse (after the safe stop). ``stop`` is the way down (the CLI's: the signal guard's, as in ``run``).
    """
    index = drivetrain - 1
    drive = bench.drives[index]
    result = JogResult(drivetrain, drive.node_id, torque_nm, pulse_s,
                       profile_direction=drive.scaling.direction, polarity=drive.polarity)
    for d in bench.drives:
        d.driven = d is drive
    report: StopReport | None = None
    try:
        bench.bring_up()
        zero = np.zeros(3)
        _paced(bench, zero, 3, result, index)  # a position from after the bring-up
        start = bench.read().wheel_angle_rad.copy()
        result.peak_speed_rad_s = 0.0
        pulse = zero.copy()
        pulse[index] = torque_nm
        _paced(bench, pulse, max(1, round(pulse_s / bench.period_s)), result, index)
        _paced(bench, zero, max(1, round(settle_s / bench.period_s)), result, index)
        travel = bench.read().wheel_angle_rad - start
        result.angle_rad = float(travel[index])
        result.others_rad = {k + 1: float(travel[k]) for k in range(3) if k != index}
    finally:
        if bench.started:
            report = stop(bench)
            result.stop = stop_record(report)
    return result


def resolve_directions(results: list[JogResult]) -> list[str]:
    """Which drivetrains are mirrored, from how the *other* wheels turned during each pulse.

    A motor always turns its own encoder the way of its torque, so its own wheel cannot tell a mirrored
    mounting; the crawler it moves rolls the other wheels, whose travel in the profile's frame has the
    sign c_j·c_k (c = +1 where the profile's direction is right). The signs c that explain the most of
    those readings are taken, and of a solution and its negation the one in which most drivetrains are
    right (an all-wrong profile looks like an all-right one to the encoders). Sets each result's
    ``measured_direction``; returns lines for readings the solution does not explain.
    """
    readings = [(r.drivetrain, j, 1 if x > 0 else -1) for r in results if not r.problems
                for j, x in r.others_rad.items() if abs(x) >= MIN_ANGLE_RAD]
    if not readings:
        return []
    best: tuple[int, int, tuple[int, ...]] | None = None
    for bits in range(8):
        c = tuple(-1 if bits >> i & 1 else 1 for i in range(3))
        score = (sum(c[k - 1] * c[j - 1] == sign for k, j, sign in readings), sum(c))
        if best is None or score > best[:2]:
            best = (*score, c)
    assert best is not None
    c = best[2]
    seen = {k for k, _, _ in readings}
    for r in results:
        if r.drivetrain in seen:
            r.measured_direction = r.profile_direction * c[r.drivetrain - 1]
    return [f"pulse on drivetrain {k}: wheel {j} turned {'+' if sign > 0 else '-'}, not as the others imply"
            for k, j, sign in readings if c[k - 1] * c[j - 1] != sign]


def missing_drives(bench: Bench) -> list[str]:
    """One line per drive that does not answer an SDO read of its identity (nothing is written)."""
    lines = []
    for drive in bench.drives:
        try:
            drive.identify()
        except DriveError as exc:
            lines.append(str(exc))
    return lines


def adopt_drive_polarity(bench: Bench, say: Callable[[str], None]) -> None:
    """Jog measures under the drive's own polarity: where 0x3000:04 differs from the profile, say so and
    expect the drive's value (the written profile records it with the measured direction)."""
    for drive in bench.drives:
        found = drive.read_polarity()
        if found is not None and found != drive.expected_polarity:
            say(f"node {drive.node_id}: 0x3000:04 polarity is {found} on the drive, {drive.expected_polarity} in "
                "the profile: the direction is measured with the drive's setting")
            drive.expected_polarity = found
