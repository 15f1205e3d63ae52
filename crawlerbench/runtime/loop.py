"""The fixed-rate control loop and the one safe-stop path every exit goes through.

Per cycle: wait for the absolute deadline → read (latest TPDO / IMU values, watchdog verdicts) →
control (pure) → write (RPDOs, SYNC, master heartbeat, all sent by this thread) → hand the sample
to the signals writer. Nothing else happens in the cycle: no SDO, no file or terminal I/O.

Every way out — the end of the trial, a stop request (Ctrl-C, SIGTERM), a watchdog fault, too many
overruns, a limiter fault, an exception anywhere — leaves through ``finally`` into
``io.safe_stop()``, whose first act is a zero-torque RPDO + SYNC, then quick stop / disable
confirmed by statusword, then NMT pre-operational.
"""

from __future__ import annotations

import threading
import traceback
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..control.base import Controller, Measurement
from ..model.traction import slip_ratio
from ..runtime.signals import COL, SignalRecorder, wheel_col
from .live import LiveState
from .timing import DeadlineClock, LatenessStats, OverrunPolicy

# Stop reasons, as written to the record's stop_reason.
COMPLETED = "completed"
INTERRUPTED = "interrupted"
TERMINATED = "terminated"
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


def run_loop(
    io: BenchIO,
    controller: Controller,
    cfg: LoopSettings,
    recorder: SignalRecorder,
    stop: StopRequest,
    live: LiveState | None = None,
) -> LoopOutcome:
    """Run the trial's cycles; always ends in ``io.safe_stop()``. Never raises for faults."""
    dt = 1.0 / cfg.rate_hz
    n = cfg.cycles
    clock = DeadlineClock(dt)
    stats = LatenessStats(n)
    tolerance = cfg.overrun.tolerance_s if cfg.overrun.tolerance_s is not None else dt
    driven = np.array(cfg.driven, dtype=bool)
    controller.reset(1)
    zero = np.zeros(3)
    torque_cmd = zero.copy()
    theta = cfg.start_angle_rad
    rate_buf = np.zeros(1)
    angle_buf = np.zeros(1)
    speed_buf = np.zeros((1, 3))
    meas_torque_buf = np.zeros((1, 3))
    # one Measurement over preallocated buffers, refilled every cycle (no allocation in the loop)
    meas = Measurement(t_s=0.0, crawler_rate_rad_s=rate_buf, crawler_angle_rad=angle_buf,
                       wheel_speed_rad_s=speed_buf, torque_nm=meas_torque_buf)
    contact_speed = np.zeros(3)
    outcome = LoopOutcome(cycles=0, stop_reason=COMPLETED, stop_detail="", timing={})
    k = 0
    try:
        clock.start()
        while k < n:
            lateness = 0.0 if cfg.lockstep else clock.wait()
            if stop.requested:
                outcome.stop_reason, outcome.stop_detail = stop.reason or INTERRUPTED, stop.detail
                break
            # read
            m = io.read()
            if m.faults:  # type: ignore[attr-defined]
                outcome.stop_reason = FAULT
                outcome.stop_detail = "; ".join(m.faults)  # type: ignore[attr-defined]
                break
            t_s = k * dt
            rate = m.crawler_rate_rad_s  # type: ignore[attr-defined]
            if k > 0:
                theta += rate * dt
            rate_buf[0] = rate
            angle_buf[0] = theta
            speed_buf[0] = m.wheel_speed_rad_s  # type: ignore[attr-defined]
            meas_torque_buf[0] = m.torque_nm  # type: ignore[attr-defined]
            # control
            meas.t_s = t_s
            out = controller.update(meas, dt)
            if out.fault.any():
                io.write(zero)
                outcome.stop_reason = LIMITER_FAULT
                outcome.stop_detail = "controller produced a non-finite torque; zero torque commanded"
                break
            torque_cmd = out.torque_nm[0]
            # write
            io.write(torque_cmd)
            # record (numbers into a preallocated row; the writer thread does the I/O)
            row = recorder.row()
            row[COL["cycle"]] = k
            row[COL["t_s"]] = t_s
            row[COL["reference_rad_s"]] = cfg.reference_rad_s
            row[COL["crawler_rate_rad_s"]] = rate
            row[COL["crawler_angle_rad"]] = theta
            contact_speed.fill(cfg.contact_radius_m * rate)
            lam = slip_ratio(cfg.wheel_radius_m * speed_buf[0], contact_speed, 1e-4)
            for w in range(3):
                row[wheel_col(w + 1, "speed_rad_s")] = speed_buf[0, w]
                row[wheel_col(w + 1, "slip")] = lam[w]
                row[wheel_col(w + 1, "torque_cmd_nm")] = torque_cmd[w]
                row[wheel_col(w + 1, "torque_meas_nm")] = meas_torque_buf[0, w]
                row[wheel_col(w + 1, "supervisor")] = float(out.supervisor_on[0, w])
            row[COL["lateness_ms"]] = lateness * 1e3
            recorder.commit()
            if live is not None:
                live.elapsed_s = t_s
                live.crawler_rate_rad_s = rate
                live.crawler_angle_rad = theta
                live.torque_nm[:] = torque_cmd
                live.speed_rad_s[:] = speed_buf[0]
                live.slip[:] = np.where(driven, lam, 0.0)
                live.supervisor[:] = out.supervisor_on[0]
                live.lateness_ms = lateness * 1e3
                live.overruns = stats.overruns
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
        outcome.exception = exc
        outcome.traceback_text = traceback.format_exc()
        if isinstance(exc, KeyboardInterrupt):
            outcome.stop_reason, outcome.stop_detail = INTERRUPTED, "Ctrl-C"
        else:
            outcome.stop_reason = EXCEPTION
            outcome.stop_detail = f"{type(exc).__name__}: {exc}"
    finally:
        outcome.cycles = k
        outcome.sync_at_stop = getattr(io, "cycle_index", None)
        outcome.stop_path.append("zero torque + SYNC")
        try:
            outcome.stop_report = io.safe_stop()
        except KeyboardInterrupt:  # second Ctrl-C during the orderly stop: get out now
            io.emergency_stop()
            outcome.stop_path.append("emergency: zero torque + disable voltage, unconfirmed (second Ctrl-C)")
            outcome.stop_report = None
        outcome.stop_path.extend(["quick stop / disable (statusword-confirmed)", "NMT pre-operational"])
        outcome.timing = stats.summary()
        wall_s = clock.clock() - clock.t0
        outcome.timing["wall_s"] = round(wall_s, 4)
        outcome.timing["speed_vs_real_time"] = round(k * dt / wall_s, 3) if wall_s > 0 else None
        if live is not None:
            live.status = f"stopped: {outcome.stop_reason}"
            live.torque_nm[:] = 0.0  # what the drives now apply
            live.drive_state = io.drive_states()
    return outcome
