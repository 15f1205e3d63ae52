"""The bench's devices as one unit: the network, the three EPOS4 drives, the IMU and the watchers.

The run loop calls ``cycle(torque_nm)`` once per period; that call sends one RPDO per drive, the SYNC
(empty: the EPOS4 consumes SYNC without a counter) and, when due, the master heartbeat — nothing is
sent by a background task, so a stalled loop falls silent and the drives' heartbeat consumers stop the
motors. Values come back from the TPDOs answering the previous SYNC (one cycle of latency).

All three drives of the profile are set up and streamed even when a setup drives only some of them:
undriven drives get 0 ‰ with controlword "disable voltage" (they stay switch-on disabled) but still
report position and speed, and a missing undriven drive is still a fault, since the crawler has it.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import canopen
import numpy as np

from ..bus.network import connect_network
from ..bus.settings import BusSettings
from ..config.profile import Profile
from ..protocol.cobid import COB_NMT, COB_SYNC
from ..protocol.nmt import NMT_START
from ..protocol.od_table import INTERPOLATION_PERIOD_MS
from .cia402 import Cia402Timeout, Goal
from .epos4 import DriveError, DriveMismatchError, Epos4Drive
from .imu import Imu
from .watchers import Emcy, EmcyWatcher, HeartbeatWatcher, MasterHeartbeat


class BringUpError(DriveError):
    """The bench could not reach torque streaming; the message says which device and why."""


@dataclass(frozen=True)
class BenchMeasurement:
    """One cycle's view of the devices, SI units at the wheel shaft, wheels indexed by drivetrain - 1."""

    t_s: float
    cycle_index: int
    torque_nm: np.ndarray
    wheel_speed_rad_s: np.ndarray
    wheel_angle_rad: np.ndarray
    command_permille: np.ndarray
    statusword: tuple[int | None, int | None, int | None]
    drive_stale: np.ndarray
    crawler_rate_rad_s: float
    imu_age_s: float
    imu_stale: bool
    faults: tuple[str, ...]
    emcy: tuple[Emcy, ...]

    @property
    def ok(self) -> bool:
        return not self.faults


@dataclass
class StopReport:
    """What ``safe_stop`` achieved: per node, whether a fresh statusword confirmed the drive is off."""

    confirmed: dict[int, bool] = field(default_factory=dict)
    final_state: dict[int, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    ramp_s: dict[int, float | None] = field(default_factory=dict)  # quick-stopped drives: their ramp's duration
    errors: dict[int, list[str]] = field(default_factory=dict)  # per node (0 = the bus): steps that raised

    @property
    def all_confirmed(self) -> bool:
        return all(self.confirmed.values())


def stop_record(report: StopReport | None) -> dict:
    """A record's ``safe_stop``: per node confirmed / final state / its ramp / the steps that raised, and
    all problems; None is the emergency path (nothing waited for, nothing confirmed)."""
    if report is None:
        report = StopReport(problems=["emergency stop: unconfirmed"])
    return {"confirmed": report.confirmed, "final_state": report.final_state, "problems": report.problems,
            "errors": report.errors, "ramp_s": report.ramp_s}


def _stop_rpdo(drive: Epos4Drive, now: float) -> None:
    with contextlib.suppress(Cia402Timeout):  # a goal not reached in time is judged by the confirmation
        drive.send_rpdo(now)


def cycle_ms_for(rate_hz: float) -> int:
    """0x60C2:01 takes whole milliseconds: the loop rate must have one."""
    period_ms = 1000.0 / rate_hz
    low, high = INTERPOLATION_PERIOD_MS  # 0x60C2:01 is U8 0..100 on maxon's DCF (a file given: checked too)
    if not (low <= round(period_ms) <= high and abs(period_ms - round(period_ms)) < 1e-9):
        raise ValueError(
            f"loop rate {rate_hz:g} Hz: expected a rate whose period is a whole number of ms in {low}..{high} "
            "(0x60C2:01), e.g. 10, 50, 100, 200, 250, 500"
        )
    return round(period_ms)


class Bench:
    """Owns the drives, IMU and watchers on one network; optionally the network itself (``open``)."""

    def __init__(
        self,
        network: canopen.Network,
        profile: Profile,
        setup: str,
        *,
        rate_hz: float | None = None,
        transition_timeout_s: float | None = None,
        imu_required: bool = True,
        clock: Callable[[], float] = time.monotonic,
        owns_network: bool = False,
    ):
        self.network = network
        self.profile = profile
        self.setup_name = setup
        self.rate_hz = float(rate_hz if rate_hz is not None else profile.controllers.rate_hz.value)
        self.cycle_ms = cycle_ms_for(self.rate_hz)
        self.period_s = self.cycle_ms / 1000.0
        self.imu_required = imu_required
        self._clock = clock
        self._owns_network = owns_network
        can_cfg = profile.can
        if transition_timeout_s is None:
            transition_timeout_s = can_cfg.transition_timeout_s.value
        driven = set(profile.setup(setup).driven)
        self.drives: list[Epos4Drive] = [
            Epos4Drive(network, profile.node_id(dt), profile, setup, driven=dt in driven,
                       transition_timeout_s=transition_timeout_s, clock=clock)
            for dt in (1, 2, 3)
        ]
        self.node_ids = [d.node_id for d in self.drives]
        self.imu = Imu(network, can_cfg.imu, can_cfg.imu_stale_s.value, clock=clock)
        self.heartbeats = HeartbeatWatcher(
            network, {n: can_cfg.master_consumer_timeout_ms.value / 1000.0 for n in self.node_ids}, clock=clock
        )
        self.emcy = EmcyWatcher(network, [*self.node_ids, can_cfg.imu_node_id.value], clock=clock)
        self.master_heartbeat = MasterHeartbeat(
            network.send_message, can_cfg.master_node_id.value, can_cfg.master_heartbeat_ms.value / 1000.0
        )
        self.cycle_index = 0
        self.running = False  # brought up: stale TPDOs / IMU count as faults
        self.started = False  # drives were NMT-started: safe_stop is due on exit
        self._closed = False
        self._pending_faults: list[str] = []  # found while writing, reported by the next read()
        self._sent = np.zeros(3, dtype=np.int32)
        self._marks = [0, 0, 0]
        self._marks2 = [0, 0, 0]
        self.lockstep = False  # set by the runner for a lock-step simulated plant: watchdogs count cycles
        # Lock-step runs the plant as fast as the CPU allows, so the wall-clock heartbeats (both ways)
        # compete with it for the GIL: the runner widens their timeouts there (use_lockstep()).
        self.heartbeat_scale = 1.0
        self._imu_samples_seen = 0
        self._imu_still_cycles = 0
        self._imu_stale_cycles = max(2, math.ceil(can_cfg.imu_stale_s.value * self.rate_hz))
        self._zero = np.zeros(3)
        self._init_wire_checks()

    def _init_wire_checks(self) -> None:
        # RPDO-before-SYNC order: confirmed from the bus's echo of own frames where it gives one
        self.rpdo_order: dict = {"checked": False, "why": "the bus does not echo own frames "
                                 "(receive_own_messages off): the RPDOs' order before the SYNC is not confirmed"}
        self._echo_seen = 0
        self._echo_target = 0
        self._echo = threading.Event()
        self._handover = threading.Event()  # set by the first write() after bring-up: the loop took over

    @classmethod
    def open(cls, settings: BusSettings, profile: Profile, setup: str, *, trace_path: str | Path | None = None,
             **kwargs: object) -> Bench:
        """Open the bus (BusOpenError), start the network with an optional trace, build the bench.

        On SocketCAN the kernel echoes the bench's own frames once they are on the wire (unless the
        user's bus config says ``receive_own_messages: false``): the RPDO-before-SYNC order is then
        confirmed every cycle. The trace ignores the echoes (it records what the master sends)."""
        if settings.interface == "socketcan" and "receive_own_messages" not in settings.extra:
            settings = replace(settings, extra={**settings.extra, "receive_own_messages": True})
        network = connect_network(settings, trace_path)
        try:
            bench = cls(network, profile, setup, owns_network=True, **kwargs)  # type: ignore[arg-type]
        except Exception:
            network.disconnect()
            raise
        if settings.extra.get("receive_own_messages"):
            bench.check_rpdo_order()
        return bench

    def check_rpdo_order(self) -> None:
        """The bus echoes own frames (SocketCAN ``receive_own_messages``: the kernel echoes a frame once it
        was sent): each cycle's SYNC then waits for its RPDOs' echoes, so a controller that sends by ID
        priority cannot let the SYNC (0x80) overtake them; a cycle whose echoes are late is counted."""
        self.rpdo_order = {"checked": True, "cycles": 0, "late": 0}
        self._echo_seen = self._echo_target = 0
        for drive in self.drives:
            self.network.subscribe(drive.rpdo_cob, self._on_rpdo_echo)

    def _on_rpdo_echo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        self._echo_seen += 1  # counts since the check began, so a late echo counts for its own cycle
        if self._echo_seen >= self._echo_target:
            self._echo.set()

    def _await_rpdo_echoes(self) -> None:
        order = self.rpdo_order
        order["cycles"] += 1
        if self._echo_seen < self._echo_target and not self._echo.wait(0.2 * self.period_s):
            order["late"] += 1
            self._echo_seen = self._echo_target  # a lost echo must not make every later cycle wait

    def _keep_heartbeat(self) -> None:
        """From the end of bring-up to the loop's first ``write``, the master heartbeat goes on (the runner
        sets up its recorder and live view in between, and the drives' consumers must not time out).
        Bounded by ``can.bring_up_timeout_s``: a program that hangs before its loop still falls silent."""
        deadline = self._clock() + self.profile.can.bring_up_timeout_s.value
        step = self.master_heartbeat.period_s / 4
        while not self._handover.wait(step) and self._clock() < deadline:
            with contextlib.suppress(Exception):
                self.master_heartbeat.poll(self._clock())

    def use_lockstep(self, heartbeat_scale: float = 3.0) -> None:
        """A lock-step simulated plant: IMU staleness in cycles, heartbeat timeouts widened both ways."""
        self.lockstep = True
        self.heartbeat_scale = heartbeat_scale
        self.heartbeats.timeouts_s = {n: t * heartbeat_scale for n, t in self.heartbeats.timeouts_s.items()}

    # ---- bring-up -----------------------------------------------------------------------------
    def bring_up(self, timeout_s: float | None = None) -> None:
        """Identify, check, configure and start every drive, then cycle until torque may stream.

        Raises DriveMismatchError (identity/scaling differs), DriveError (SDO), BringUpError (state
        machine, mode display, bit 12, IMU silent). After it returns, call ``cycle`` every period.
        """
        if timeout_s is None:
            timeout_s = self.profile.can.bring_up_timeout_s.value
        problems: list[str] = []
        for drive in self.drives:
            drive.identify()
            try:
                drive.check_identity()
            except DriveError as exc:
                problems.append(str(exc))
        if problems:
            raise DriveMismatchError("; ".join(problems))
        for drive in self.drives:
            drive.configure(self.cycle_ms, self.heartbeat_scale)
        if self.profile.can.imu.kind == "canopen-tpdo":
            self.network.send_message(COB_NMT, bytes([NMT_START, self.profile.can.imu_node_id.value]))  # NMT start IMU
        self.started = True
        for drive in self.drives:
            drive.start()
        now = self._clock()
        for drive in self.drives:
            drive.machine.set_goal(Goal.ENABLED if drive.driven else Goal.DISABLED, now)
        self.heartbeats.arm(now)
        deadline = now + timeout_s
        while True:
            m = self._paced_cycle(self._zero)
            # EMCYs are kept in m.emcy / emcy.history: a stored fault is cleared by the fault reset,
            # and one that persists shows up as a state-machine timeout
            emcy_lines = {str(e) for e in m.emcy}
            hard = [f for f in m.faults if f not in emcy_lines]
            if hard:
                raise BringUpError("; ".join(hard))
            pending = self._bring_up_pending(m)
            if not pending:
                self.running = True
                self._handover.clear()
                threading.Thread(target=self._keep_heartbeat, name="bench-heartbeat-handover", daemon=True).start()
                return
            if self._clock() > deadline:
                raise BringUpError(f"not ready after {timeout_s:g} s: " + "; ".join(pending))

    def _bring_up_pending(self, m: BenchMeasurement) -> list[str]:
        pending = []
        for drive in self.drives:
            ok = drive.ready_for_torque if drive.driven else drive.statusword is not None and drive.machine.reached
            if not ok:
                pending.append(drive.not_ready_reason())
        if self.imu_required and m.imu_stale:
            f = self.profile.can.imu
            pending.append(
                f"IMU: no sample at CAN ID 0x{f.can_id:03X} (framing {f.kind}) within {self.imu.stale_s:g} s; "
                "check can.imu in the profile (a candump of the sensor shows its framing)"
            )
        return pending

    def _paced_cycle(self, torque_nm: Sequence[float] | np.ndarray) -> BenchMeasurement:
        start = self._clock()
        m = self.cycle(torque_nm)
        rest = self.period_s - (self._clock() - start)
        if rest > 0:
            time.sleep(rest)
        return m

    # ---- the cycle path -----------------------------------------------------------------------
    def cycle(self, torque_nm: Sequence[float] | np.ndarray) -> BenchMeasurement:
        """One period in one call: ``write(torque_nm)`` then ``read()``.

        ``torque_nm``: wheel-shaft Nm for drivetrains 1..3, shape (3,) or (1, 3); undriven wheels get 0.
        The values returned answer the previous SYNC (one cycle of latency).
        """
        self.write(torque_nm)
        return self.read()

    def write(self, torque_nm: Sequence[float] | np.ndarray) -> None:
        """Send this period's RPDO per drive, the SYNC and (when due) the master heartbeat."""
        torque = np.asarray(torque_nm, dtype=float).reshape(-1)
        if torque.shape != (3,):
            raise ValueError(f"torque_nm: expected 3 wheel torques, found shape {torque.shape}")
        self._handover.set()
        now = self._clock()
        if self.rpdo_order["checked"]:
            self._echo.clear()
            # echoes beyond the count are of frames no cycle waits for (the stop's RPDOs, an echo that came
            # after its cycle gave up): dropped before this cycle's RPDOs go out, so they confirm nothing
            self._echo_seen = min(self._echo_seen, self._echo_target)
            self._echo_target += len(self.drives)  # this cycle's RPDOs
        for i, drive in enumerate(self.drives):
            was_streaming = drive.streaming
            drive.write_torque(float(torque[i]))
            try:
                self._sent[i] = drive.send_rpdo(now)
            except Cia402Timeout as exc:
                self._sent[i] = 0
                self._pending_faults.append(str(exc))
            if was_streaming and drive.machine.goal is Goal.ENABLED and not drive.ready_for_torque:
                self._pending_faults.append("left torque streaming: " + drive.not_ready_reason())
                drive.streaming = False
            if drive.bit12_clear_cycles > drive.stale_cycles:
                self._pending_faults.append(
                    f"node {drive.node_id}: statusword bit 12 (drive follows the command value) clear for "
                    f"{drive.bit12_clear_cycles} cycles while enabled (limit {drive.stale_cycles})")
                drive.bit12_clear_cycles = 0
            self._marks[i] = drive.tpdo1_count
            self._marks2[i] = drive.tpdo2_count
        if self.rpdo_order["checked"]:
            self._await_rpdo_echoes()
        self.network.send_message(COB_SYNC, b"")
        self.master_heartbeat.poll(now)
        self.cycle_index += 1

    def wait_responses(self, timeout_s: float) -> bool:
        """Lock-step: wait until every drive answered the last SYNC with TPDO1 and TPDO2; False on timeout."""
        deadline = self._clock() + timeout_s
        while True:
            for d in self.drives:
                d.rx_event.clear()
            if not any(d.tpdo1_count == self._marks[i] or d.tpdo2_count == self._marks2[i]
                       for i, d in enumerate(self.drives)):
                return True
            left = deadline - self._clock()
            if left <= 0:
                return False
            waiting = next(d for i, d in enumerate(self.drives)
                           if d.tpdo1_count == self._marks[i] or d.tpdo2_count == self._marks2[i])
            waiting.rx_event.wait(left)

    def read(self) -> BenchMeasurement:
        """Latest TPDO and IMU values and every watchdog verdict; sends nothing. Call once per period."""
        now = self._clock()
        faults: list[str] = self._pending_faults
        self._pending_faults = []
        faults.extend(self.heartbeats.check(now))
        events = tuple(self.emcy.drain())
        faults.extend(str(e) for e in events if not e.is_reset)
        torque = np.empty(3)
        speed = np.empty(3)
        angle = np.empty(3)
        stale = np.zeros(3, dtype=bool)
        words: list[int | None] = []
        for i, drive in enumerate(self.drives):
            stale[i] = drive.update_staleness()
            if stale[i] and self.running:
                faults.append(f"node {drive.node_id}: no TPDO1 for {drive.missed_cycles} cycles "
                              f"(limit {drive.stale_cycles})")
            s = drive.sample()
            torque[i] = drive.scaling.permille_to_torque_nm(s.torque_permille)
            speed[i] = drive.scaling.rpm_to_wheel_rad_s(s.velocity_rpm)
            angle[i] = drive.scaling.increments_to_wheel_rad(s.position_inc)
            words.append(s.statusword)
        imu = self.imu.read(now)
        # Judged in cycles, not by the sample's wall-clock age: a master that wakes late (GC, a busy CPU,
        # lock-step time that is not wall time) sees an old sample through no fault of the IMU, and its
        # notifier thread may not have caught up yet. Counting reads without a new sample blames the IMU
        # only for silence it had the chance to break; at the paper's 50 Hz it trips as the age would.
        if imu.samples != self._imu_samples_seen:
            self._imu_samples_seen, self._imu_still_cycles = imu.samples, 0
        else:
            self._imu_still_cycles += 1
        imu_stale = imu.samples == 0 or self._imu_still_cycles > self._imu_stale_cycles
        if imu_stale and self.imu_required and self.running:
            # in cycles and loop time: in lock-step a cycle is one plant period, not wall time
            faults.append(f"IMU: no sample for {self._imu_still_cycles} cycles "
                          f"({self._imu_still_cycles * self.period_s:.3f} s of loop time; limit "
                          f"{self._imu_stale_cycles} cycles = {self.imu.stale_s:g} s)")
        return BenchMeasurement(
            t_s=now, cycle_index=self.cycle_index, torque_nm=torque, wheel_speed_rad_s=speed, wheel_angle_rad=angle,
            command_permille=self._sent.copy(), statusword=(words[0], words[1], words[2]), drive_stale=stale,
            crawler_rate_rad_s=imu.rate_rad_s, imu_age_s=imu.age_s, imu_stale=imu_stale, faults=tuple(faults),
            emcy=events,
        )

    def wire_report(self) -> dict:
        """For the record: statusword bit 12 drops per node (transient ones; a persistent one is a fault)
        and whether the RPDOs' order before each SYNC was confirmed on the wire."""
        return {"bit12_drops": {d.node_id: d.bit12_drops for d in self.drives}, "rpdo_order": dict(self.rpdo_order)}

    def drive_states(self) -> list[str]:
        """CiA 402 state of each drive (drivetrains 1..3) as last decoded."""
        return [d.machine.state.value for d in self.drives]

    # ---- the one way down ---------------------------------------------------------------------
    def safe_stop(self, timeout_s: float = 1.0) -> StopReport:
        """Zero torque → quick stop (enabled drives), waiting for each drive's own ramp to end (speed
        below ``can.standstill_rpm``, at most ``can.quick_stop_timeout_s``) → disable voltage on every
        drive, confirmed by a fresh statusword where the node answers → NMT pre-operational → 0x1016:01 = 0
        on answering drives (the master's heartbeat stops now).

        Never raises an Exception: each step of each drive runs on its own, so one drive's error (a bus
        error, a corrupted frame's KeyError, anything) is recorded under that drive in the report and
        the other drives' steps still run. A BaseException (the second Ctrl-C) is left to the caller,
        whose answer is ``emergency_stop``.
        """
        report = StopReport()
        self._handover.set()
        self.running = False
        self.started = False
        self._attempt(report, None, "watchers", self._disarm_watchers)
        for drive in self.drives:
            drive.command_permille = 0
            drive.streaming = False
        now = self._clock()
        for drive in self.drives:
            self._attempt(report, drive.node_id, "quick stop", lambda d=drive: d.begin_stop(now))
        can_cfg = self.profile.can
        standstill = can_cfg.standstill_rpm.value
        self._cycle_until_reached(now + max(can_cfg.quick_stop_timeout_s.value, timeout_s / 2), report,
                                  lambda d, t: d.stop_settled(standstill, t))
        for drive in self.drives:
            if drive.quick_stopping:
                report.ramp_s[drive.node_id] = None if drive.stop_ramp_s is None else round(drive.stop_ramp_s, 4)
                if drive.stop_ramp_s is None:
                    report.problems.append(
                        f"node {drive.node_id}: quick-stop ramp not seen to end within "
                        f"{can_cfg.quick_stop_timeout_s.value:g} s (state '{drive.machine.state.value}'); "
                        "disable voltage sent")
        now = self._clock()
        for drive in self.drives:
            self._attempt(report, drive.node_id, "disable voltage",
                          lambda d=drive: d.machine.set_goal(Goal.DISABLED, now))
        confirmed = self._cycle_until_reached(now + timeout_s / 2, report)
        for drive in self.drives:
            self._finish_drive(drive, drive.node_id in confirmed, report)
        return report

    def release(self) -> StopReport:
        """Bring-up ended before any drive was NMT-started: nothing moves, but a configured drive watches
        the master's heartbeat; NMT pre-operational and 0x1016:01 = 0 on each, each on its own."""
        report = StopReport()
        for drive in self.drives:
            self._attempt(report, drive.node_id, "NMT pre-operational", drive.enter_pre_operational)
            if self._attempt(report, drive.node_id, "heartbeat consumer release", drive.release_master_watch) is False:
                report.problems.append(f"node {drive.node_id}: heartbeat consumer 0x1016:01 not cleared")
        return report

    def _disarm_watchers(self) -> None:
        self.heartbeats.disarm()
        self.emcy.drain()

    def _finish_drive(self, drive: Epos4Drive, confirmed: bool, report: StopReport) -> None:
        """One drive's end of the stop: the confirmation verdict, NMT pre-operational, 0x1016:01 = 0."""
        node = drive.node_id
        report.confirmed[node] = confirmed
        report.final_state[node] = drive.machine.state.value
        if not confirmed:
            report.problems.append(f"node {node}: disable not confirmed by statusword "
                                   f"(last state '{drive.machine.state.value}')")
        self._attempt(report, node, "NMT pre-operational", drive.enter_pre_operational)
        if not drive.stale:
            released = self._attempt(report, node, "heartbeat consumer release", drive.release_master_watch)
            if released is False:
                report.problems.append(f"node {node}: heartbeat consumer 0x1016:01 not cleared")

    @staticmethod
    def _attempt(report: StopReport, node: int | None, step: str, fn: Callable[[], object]) -> object:
        """Run one stop step; any Exception is recorded (once per node and step) and None returned."""
        try:
            return fn()
        except Exception as exc:
            text = f"{step}: {type(exc).__name__}: {exc}"
            errors = report.errors.setdefault(node if node is not None else 0, [])
            if text not in errors:
                errors.append(text)
                report.problems.append(f"{'bus' if node is None else f'node {node}'}: {text}")
            return None

    def emergency_stop(self) -> None:
        """The second Ctrl-C: zero torque and disable voltage on every drive at once, no confirmation
        awaited (the operator asked to get out now). Never raises."""
        self._handover.set()
        self.running = False
        self.started = False
        now = self._clock()
        for drive in self.drives:
            drive.command_permille = 0
            drive.streaming = False
            with contextlib.suppress(Exception):
                drive.machine.set_goal(Goal.DISABLED, now)
        for _ in range(2):
            for drive in self.drives:
                with contextlib.suppress(Exception):
                    drive.send_rpdo(now)
            with contextlib.suppress(Exception):
                self.network.send_message(COB_SYNC, b"")
        for drive in self.drives:
            with contextlib.suppress(Exception):
                drive.enter_pre_operational()

    def _send_stop_cycle(self, now: float, report: StopReport) -> None:
        """One period of the stop: each drive's RPDO (zero torque, the stop controlword), SYNC, heartbeat."""
        for drive in self.drives:
            self._attempt(report, drive.node_id, "RPDO", lambda d=drive: _stop_rpdo(d, now))
        self._attempt(report, None, "SYNC", lambda: self.network.send_message(COB_SYNC, b""))
        self._attempt(report, None, "master heartbeat", lambda: self.master_heartbeat.poll(now))

    def _cycle_until_reached(self, deadline_s: float, report: StopReport,
                             done: Callable[[Epos4Drive, float], bool] | None = None) -> set[int]:
        marks = {d.node_id: d.tpdo1_count for d in self.drives}
        confirmed: set[int] = set()
        while True:
            start = self._clock()
            self._send_stop_cycle(start, report)
            now = self._clock()
            confirmed = {d.node_id for d in self.drives
                         if self._attempt(report, d.node_id, "confirmation",
                                          lambda d=d, now=now: done(d, now) if done is not None else
                                          d.tpdo1_count > marks[d.node_id] and d.machine.reached)}
            if len(confirmed) == len(self.drives) or self._clock() > deadline_s:
                return confirmed
            rest = self.period_s - (self._clock() - start)
            if rest > 0:
                time.sleep(rest)

    def malformed_frames(self) -> dict[str, int]:
        """Frames ignored or padded because their length was wrong, by node and kind (only non-zero)."""
        counts: dict[str, int] = {}
        for drive in self.drives:
            for kind, n in drive.malformed.items():
                counts[f"node {drive.node_id} {kind}"] = n
        for node, n in self.emcy.malformed.items():
            counts[f"node {node} EMCY"] = n
        for node, n in self.heartbeats.malformed.items():
            counts[f"node {node} heartbeat"] = n
        counts["IMU"] = self.imu.malformed
        return {k: v for k, v in counts.items() if v}

    def close(self) -> None:
        """Release subscriptions; disconnect the network when the bench opened it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.imu.close()
        self.emcy.close()
        self.heartbeats.close()
        for drive in self.drives:
            drive.close()
        if self._owns_network:
            self.network.disconnect()

    def __enter__(self) -> Bench:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self.started:
                self.safe_stop()
        finally:
            self.close()
