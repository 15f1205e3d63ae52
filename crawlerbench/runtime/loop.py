"""The fixed-rate control loop and the one safe-stop path every exit goes through.

Per cycle: wait for the absolute deadline → read (latest TPDO / IMU values, watchdog verdicts) →
control (pure) → write (RPDOs, SYNC, master heartbeat, all sent by this thread) → hand the sample
to the signals writer. Nothing else happens in the cycle: no SDO, no file or terminal I/O.

Every way out — the end of the trial, a stop request (a signal: runtime/interrupts.py), a watchdog
fault, too many overruns, a limiter fault, an exception anywhere — leaves through ``finally`` into
``stop_drives`` → ``io.safe_stop()``, whose first act is a zero-torque RPDO + SYNC, then quick stop /
disable confirmed by statusword, then NMT pre-operational.
"""

from __future__ import annotations

import contextlib
import threading
import traceback
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..control.base import Controller, Measurement
from ..model.traction import slip_ratio
from ..runtime.signals import COL, SignalRecorder, wheel_col
from .interrupts import INTERRUPTED, EmergencyStop, Interrupted, InterruptGuard
from .interrupts import TERMINATED as TERMINATED  # re-exported with INTERRUPTED: the record's signal stop reasons
from .live import LiveState
from .timing import DeadlineClock, LatenessStats, OverrunPolicy

# Stop reasons, as written to the record's stop_reason (INTERRUPTED, TERMINATED: from a signal).
COMPLETED = "completed"
FAULT = "fault"
OVERRUNS = "overruns"
LIMITER_FAULT = "limiter_fault"
EXCEPTION = "exception"


class StopRequest:
    """Set from a signal handler or another thread; the first reason wins."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason: str | None = None
        self.detail = ""

    def request(self, reason: str, detail: str = "") -> None:
        if not self._event.is_set():
            self.reason, self.detail = reason, detail
            self._event.set()

    @property
    def requested(self) -> bool:
        return self._event.is_set()


class BenchIO(Protocol):
    """What the loop needs from the devices (implemented by devices.bench.Bench)."""

    def read(self) -> object: ...

    def write(self, torque_nm: np.ndarray) -> None: ...

    def wait_responses(self, timeout_s: float) -> bool: ...

    def safe_stop(self, timeout_s: float = 1.0) -> object: ...

    def drive_states(self) -> list[str]: ...

    def emergency_stop(self) -> None: ...


@dataclass(frozen=True)
class LoopSettings:
    rate_hz: float
    duration_s: float
    reference_rad_s: float
    start_angle_rad: float
    driven: tuple[bool, bool, bool]
    wheel_radius_m: float
    contact_radius_m: float
    lockstep: bool = False
    overrun: OverrunPolicy = field(default_factory=OverrunPolicy)
    lockstep_timeout_s: float = 0.1

    @property
    def cycles(self) -> int:
        return round(self.duration_s * self.rate_hz)


@dataclass
class LoopOutcome:
    cycles: int
    stop_reason: str
    stop_detail: str
    timing: dict
    stop_report: object = None
    stop_path: list[str] = field(default_factory=list)
    exception: BaseException | None = None
    traceback_text: str = ""
    samples_lost: int = 0
    sync_at_stop: int | None = None  # SYNCs sent when the stop began (the next one carries zero torque)


class _CycleWork:
    """One cycle's read → control → write → record, over buffers made once (nothing allocated per cycle)."""

    def __init__(self, io: BenchIO, controller: Controller, cfg: LoopSettings, recorder: SignalRecorder,
                 live: LiveState | None, stats: LatenessStats):
        self.io, self.controller, self.cfg, self.recorder = io, controller, cfg, recorder
        self.live, self.stats = live, stats
        self.dt = 1.0 / cfg.rate_hz
        self.driven = np.array(cfg.driven, dtype=bool)
        self.zero = np.zeros(3)
        self.theta = cfg.start_angle_rad
        self.rate_buf = np.zeros(1)
        self.angle_buf = np.zeros(1)
        self.speed_buf = np.zeros((1, 3))
        self.torque_buf = np.zeros((1, 3))
        # one Measurement over preallocated buffers, refilled every cycle (no allocation in the loop)
        self.meas = Measurement(t_s=0.0, crawler_rate_rad_s=self.rate_buf, crawler_angle_rad=self.angle_buf,
                                wheel_speed_rad_s=self.speed_buf, torque_nm=self.torque_buf)
        self.contact_speed = np.zeros(3)
        controller.reset(1)

    def cycle(self, k: int, lateness: float, outcome: LoopOutcome) -> bool:
        """Cycle ``k``; False when it ended the run (the reason is in ``outcome``)."""
        m = self.io.read()
        if m.faults:  # type: ignore[attr-defined]
            outcome.stop_reason, outcome.stop_detail = FAULT, "; ".join(m.faults)  # type: ignore[attr-defined]
            return False
        rate = m.crawler_rate_rad_s  # type: ignore[attr-defined]
        if k > 0:
            self.theta += rate * self.dt
        self.rate_buf[0] = rate
        self.angle_buf[0] = self.theta
        self.speed_buf[0] = m.wheel_speed_rad_s  # type: ignore[attr-defined]
        self.torque_buf[0] = m.torque_nm  # type: ignore[attr-defined]
        self.meas.t_s = k * self.dt
        out = self.controller.update(self.meas, self.dt)
        if out.fault.any():
            self.io.write(self.zero)
            outcome.stop_reason = LIMITER_FAULT
            outcome.stop_detail = "controller produced a non-finite torque; zero torque commanded"
            return False
        self.io.write(out.torque_nm[0])
        lam = self._record(k, out, lateness)
        if self.live is not None:
            self._show(k, out, lam, lateness)
        return True

    def _record(self, k: int, out: object, lateness: float) -> np.ndarray:
        """Numbers into a preallocated row; the writer thread does the I/O. Returns the wheels' slip."""
        cfg, torque_cmd, rate = self.cfg, out.torque_nm[0], self.rate_buf[0]  # type: ignore[attr-defined]
        row = self.recorder.row()
        row[COL["cycle"]] = k
        row[COL["t_s"]] = k * self.dt
        row[COL["reference_rad_s"]] = cfg.reference_rad_s
        row[COL["crawler_rate_rad_s"]] = rate
        row[COL["crawler_angle_rad"]] = self.theta
        self.contact_speed.fill(cfg.contact_radius_m * rate)
        lam = slip_ratio(cfg.wheel_radius_m * self.speed_buf[0], self.contact_speed, 1e-4)
        for w in range(3):
            row[wheel_col(w + 1, "speed_rad_s")] = self.speed_buf[0, w]
            row[wheel_col(w + 1, "slip")] = lam[w]
            row[wheel_col(w + 1, "torque_cmd_nm")] = torque_cmd[w]
            row[wheel_col(w + 1, "torque_meas_nm")] = self.torque_buf[0, w]
            row[wheel_col(w + 1, "supervisor")] = float(out.supervisor_on[0, w])  # type: ignore[attr-defined]
        row[COL["lateness_ms"]] = lateness * 1e3
        self.recorder.commit()
        return lam

    def _show(self, k: int, out: object, lam: np.ndarray, lateness: float) -> None:
        live = self.live
        assert live is not None
        live.elapsed_s = k * self.dt
        live.crawler_rate_rad_s = self.rate_buf[0]
        live.crawler_angle_rad = self.theta
        live.torque_nm[:] = out.torque_nm[0]  # type: ignore[attr-defined]
        live.speed_rad_s[:] = self.speed_buf[0]
        live.slip[:] = np.where(self.driven, lam, 0.0)
        live.supervisor[:] = out.supervisor_on[0]  # type: ignore[attr-defined]
        live.lateness_ms = lateness * 1e3
        live.overruns = self.stats.overruns


def run_loop(
    io: BenchIO,
    controller: Controller,
    cfg: LoopSettings,
    recorder: SignalRecorder,
    stop: StopRequest,
    live: LiveState | None = None,
    guard: InterruptGuard | None = None,
) -> LoopOutcome:
    """Run the trial's cycles; always ends in ``stop_drives`` (the safe stop). Never raises for faults."""
    dt = 1.0 / cfg.rate_hz
    clock = DeadlineClock(dt)
    stats = LatenessStats(cfg.cycles)
    tolerance = cfg.overrun.tolerance_s if cfg.overrun.tolerance_s is not None else dt
    work = _CycleWork(io, controller, cfg, recorder, live, stats)
    outcome = LoopOutcome(cycles=0, stop_reason=COMPLETED, stop_detail="", timing={})
    k = 0
    try:
        clock.start()
        while k < cfg.cycles:
            lateness = 0.0 if cfg.lockstep else clock.wait()
            if stop.requested:
                outcome.stop_reason, outcome.stop_detail = stop.reason or INTERRUPTED, stop.detail
                break
            if not work.cycle(k, lateness, outcome):
                break
            k += 1
            if cfg.lockstep:
                # the next read's watchdogs name a node that did not answer; waiting longer would
                # starve the master heartbeat the drives watch
                io.wait_responses(cfg.lockstep_timeout_s)
                continue
            # a cycle overruns when its work is not done by the next cycle's deadline
            overrun = clock.clock() - clock.deadline() > tolerance
            if stats.add(lateness, overrun) >= cfg.overrun.max_consecutive:
                outcome.stop_reason = OVERRUNS
                outcome.stop_detail = (f"{cfg.overrun.max_consecutive} consecutive cycles overran their period "
                                       f"({dt * 1e3:g} ms)")
                break
            stats.skipped_slots += clock.advance(skip_to_now=overrun)
    except BaseException as exc:
        _note_exception(outcome, exc)
    finally:
        outcome.cycles = k
        outcome.sync_at_stop = getattr(io, "cycle_index", None)
        outcome.stop_report, outcome.stop_path = stop_drives(
            io, guard, emergency=isinstance(outcome.exception, EmergencyStop))
        _finish(outcome, stats, clock, k * dt, live, io)
    return outcome


def _note_exception(outcome: LoopOutcome, exc: BaseException) -> None:
    outcome.exception = exc
    outcome.traceback_text = traceback.format_exc()
    if isinstance(exc, Interrupted):
        outcome.stop_reason, outcome.stop_detail = exc.reason, str(exc)
    elif isinstance(exc, KeyboardInterrupt):
        outcome.stop_reason, outcome.stop_detail = INTERRUPTED, "Ctrl-C"
    else:
        outcome.stop_reason = EXCEPTION
        outcome.stop_detail = f"{type(exc).__name__}: {exc}"


def _finish(outcome: LoopOutcome, stats: LatenessStats, clock: DeadlineClock, run_s: float,
            live: LiveState | None, io: BenchIO) -> None:
    outcome.timing = stats.summary()
    wall_s = clock.clock() - clock.t0
    outcome.timing["wall_s"] = round(wall_s, 4)
    outcome.timing["speed_vs_real_time"] = round(run_s / wall_s, 3) if wall_s > 0 else None
    if live is not None:
        live.status = f"stopped: {outcome.stop_reason}"
        live.torque_nm[:] = 0.0  # what the drives now apply
        with contextlib.suppress(Exception):
            live.drive_state = io.drive_states()


def stop_drives(io: BenchIO, guard: InterruptGuard | None, emergency: bool = False) -> tuple[object, list[str]]:
    """The one way down: the orderly safe stop, or, on a second signal (before or during it), zero torque
    and disable voltage at once. Returns (the stop report or None when unconfirmed, the stop path)."""
    path = ["zero torque + SYNC"]
    report = None
    try:
        if guard is not None:
            guard.enter("safe-stop")
            guard.stopping = True
            emergency = emergency or guard.emergency_requested
        if not emergency:
            report = io.safe_stop()
            path += ["quick stop / disable (statusword-confirmed)", "NMT pre-operational"]
    except KeyboardInterrupt:  # the second signal (EmergencyStop), or Ctrl-C where no guard is installed
        emergency, report = True, None
    finally:
        if guard is not None:
            guard.stopping = False
    if emergency:
        if guard is not None:
            guard.emergency = True  # a third signal changes nothing
        io.emergency_stop()
        path += ["emergency: zero torque + disable voltage, unconfirmed (second signal)", "NMT pre-operational"]
    if guard is not None:
        guard.drives_live = False
        guard.hold("safe-stop")
    return report, path
