"""The simulated crawler on a CAN bus: three EPOS4 drives, the IMU and the plant model behind them.

Two clocks (docs/simulator.md):

- real time (``fast=False``): plant time is wall-clock time since ``start()``; a ticker thread advances
  the physics every ``physics_step_s`` and each SYNC first brings it up to the moment of the SYNC. This is
  the honest HIL mode: a late master sees a crawler that kept moving.
- lock-step (``fast=True``): plant time advances only on SYNC, by exactly one control period per SYNC
  (0x60C2 as written by the master, else the profile's loop rate); the first SYNC marks t = 0. Runs as fast
  as the master sends SYNC and is deterministic for a seed. Heartbeats stay on wall-clock time, since
  the master's and the drives' watchdogs are wall-clock by nature.

At each SYNC: advance the physics over the interval that ends at this SYNC with the torques that were
applied during it, latch synchronous RPDOs (the torque for the next interval), send the TPDOs. The
scenario clock (surface schedule, time faults) starts when the first drive reaches OPERATION ENABLED;
until then it reads 0.
"""

from __future__ import annotations

import contextlib
import copy
import threading
import time
from dataclasses import dataclass
from typing import Protocol

import can
import numpy as np

from ..bus.inprocess import connect
from ..config import Profile, Scenario
from ..config.scenario import Fault
from ..protocol import cobid
from .cia402 import State
from .epos4 import DriveStatus, SimulatedEpos4
from .epos4_od import od_from_file
from .faults import DEFAULT_DRIVE_FAULT_CODE, DEFAULT_EMCY_CODE, FaultGate, FaultSchedule, describe
from .imu import ImuDecoys, SimulatedImu
from .wire import SimNetwork

SHORT_STATE = {
    State.NOT_READY: "NRDY", State.SWITCH_ON_DISABLED: "SOD", State.READY_TO_SWITCH_ON: "RTSO",
    State.SWITCHED_ON: "SO", State.OPERATION_ENABLED: "OE", State.QUICK_STOP_ACTIVE: "QSA",
    State.FAULT_REACTION_ACTIVE: "FRA", State.FAULT: "FAULT",
}


class Physics(Protocol):
    """What the plant needs from the crawler model (sim/physics.py wraps crawlerbench.model)."""

    theta_rad: float
    theta_dot_rad_s: float
    omega_rad_s: np.ndarray  # (3,) wheel speeds
    wheel_angle_rad: np.ndarray  # (3,)

    def step(self, torque_nm: np.ndarray, dt_s: float, scenario_t_s: float) -> None: ...

    def imu_rate(self, t_s: float) -> float: ...


@dataclass(frozen=True)
class TraceRow:
    """One physics step as the plant applied it (``record=True``): the lock-step comparison uses these."""

    t_s: float
    scenario_t_s: float
    theta_rad: float
    theta_dot_rad_s: float
    omega_rad_s: tuple[float, float, float]
    torque_nm: tuple[float, float, float]


@dataclass(frozen=True)
class SyncRow:
    """The drives right after one SYNC was handled (``record=True``): state and applied wheel torque per node,
    so a safety test can say "torque was zero from SYNC k on and the drives ended disabled"."""

    sync_index: int
    t_s: float
    states: dict[int, State]
    torque_nm: dict[int, float]


@dataclass(frozen=True)
class PlantStatus:
    t_s: float
    scenario_t_s: float
    theta_rad: float
    theta_dot_rad_s: float
    syncs: int
    drives: tuple[DriveStatus, ...]
    imu_samples: int
    active_faults: tuple[str, ...]
    fast: bool


class SimulatedPlant:
    """Three simulated EPOS4 drives + the IMU + the crawler model on one python-can bus.

    ``bus`` is a python-can bus the plant uses alone (its own Notifier); it is shut down by ``stop()``
    when ``owns_bus``. ``physics`` defaults to the shared crawler model for profile/setup/scenario/seed.
    Faults come from ``scenario.faults`` plus ``faults``.
    """

    def __init__(
        self,
        profile: Profile,
        setup: str,
        scenario: Scenario,
        bus: can.BusABC,
        *,
        fast: bool = False,
        seed: int = 0,
        faults: list[Fault] | None = None,
        physics: Physics | None = None,
        owns_bus: bool = True,
        tick_s: float = 0.002,
        physics_step_s: float = 0.01,
        record: bool = False,
        imu_decoys: bool = False,  # periodic frames that are not the rate, for imu-sniff to reject
        od_file: str | None = None,
    ):
        self.profile = profile
        self.setup = setup
        self.scenario = scenario
        self.bus = bus
        self.fast = fast
        self.seed = seed
        self.owns_bus = owns_bus
        self.tick_s = tick_s
        self.physics_step_s = physics_step_s
        self.record = record
        self.trace: list[TraceRow] = []
        self.sync_log: list[SyncRow] = []
        self.lock = threading.RLock()
        self._init_faults([*scenario.faults, *(faults or [])], bus, seed)
        self.physics = physics if physics is not None else _model_physics(profile, setup, scenario, seed)
        driven = set(profile.setup(setup).driven)
        self.drives: dict[int, SimulatedEpos4] = {}
        self.od_added: list[str] = []  # objects a vendor's file lacked, taken from the built-in dictionary
        for dt in (1, 2, 3):
            node_id = profile.node_id(dt)
            od = None
            if od_file is not None:  # the drives' dictionary from a vendor's EDS/DCF (plant --od)
                od, self.od_added = od_from_file(od_file, profile, node_id)
            drive = SimulatedEpos4(profile, node_id, dt, self.network, self.lock, driven=dt in driven, od=od)
            drive.on_period_change.append(self._set_period)
            drive.on_state_change = self._check_epoch
            self.drives[node_id] = drive
        self.imu = SimulatedImu(self.network, profile.can.imu, profile.can.imu_node_id.value,
                                profile.sensors.imu_rate_hz.value, self.physics.imu_rate, self.lock,
                                heartbeat_s=profile.can.drive_heartbeat_ms.value / 1000.0)
        self.decoys = ImuDecoys(self.network, profile.can.imu_node_id.value, seed=seed) if imu_decoys else None
        self.period_s = 1.0 / profile.controllers.rate_hz.value
        self.t_s = 0.0
        self.epoch_s: float | None = None
        self.syncs = 0
        self._wall0 = 0.0
        self._last_sync_wall = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.network.subscribe(cobid.COB_SYNC, self._on_sync)

    def _init_faults(self, faults: list[Fault], bus: can.BusABC, seed: int) -> None:
        """The fault schedule (scenario and options) and the network that applies it to every frame."""
        self._check_fault_nodes(faults)
        self.gate = FaultGate(seed=seed)
        self.schedule = FaultSchedule(faults, self.gate, self._on_fault_event)
        self.network = SimNetwork(bus, self.gate)

    def _check_fault_nodes(self, faults: list[Fault]) -> None:
        nodes = {self.profile.node_id(dt) for dt in (1, 2, 3)} | {self.profile.can.imu_node_id.value}
        for f in faults:
            if f.node is not None and f.node not in nodes:
                raise ValueError(f"fault {describe(f)}: node: expected one of {sorted(nodes)}, found {f.node}")
            if f.kind in ("emcy", "drive-fault") and f.node == self.profile.can.imu_node_id.value:
                raise ValueError(f"fault {describe(f)}: node: expected a drive node, found the IMU {f.node}")

    # ---------------------------------------------------------------- life cycle
    def start(self) -> SimulatedPlant:
        """Attach to the bus, boot every device (boot-up frames), start the ticker thread."""
        self._warm_up()
        connect(self.network)
        self._wall0 = time.monotonic()
        for drive in self.drives.values():
            drive.boot()
        self.imu.boot()
        with self.lock:
            self._sync_wheels()
            self.schedule.update(0.0, self.physics.theta_rad)
        self._thread = threading.Thread(target=self._run, name="sim-plant", daemon=True)
        self._thread.start()
        return self

    def _warm_up(self) -> None:
        """One step of a copy of the physics before the clock starts: a compiled kernel's first call
        (numba loading or compiling, about 1 s) must not fall inside the plant's lock, where it would
        stall heartbeats and SDO answers during the master's bring-up."""
        with contextlib.suppress(Exception):
            copy.deepcopy(self.physics).step(np.zeros(3), self.period_s, 0.0)

    def stop(self) -> None:
        """Stop the ticker and the notifier; shut the bus down when the plant owns it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        notifier = self.network.notifier
        if notifier is not None:
            notifier.stop(1.0)
            self.network.notifier = None
        if self.owns_bus:
            self.bus.shutdown()
        self.network.bus = None

    def __enter__(self) -> SimulatedPlant:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        last_physics = last_tick = time.monotonic()
        while not self._stop.wait(self.tick_s):
            now = time.monotonic()
            if not self.fast:
                if now - last_physics >= self.physics_step_s:
                    self._advance_to(now - self._wall0)
                    last_physics = now
                self.imu.poll(now - self._wall0)
                if self.decoys is not None:
                    self.decoys.poll(now - self._wall0)
            elif now - self._last_sync_wall > 2 * self.period_s:
                # lock-step without SYNC: plant time stands still, but a drive's own reactions (the quick-stop
                # ramp after a heartbeat timeout) run on the drive's clock
                for drive in self.drives.values():
                    drive.advance(now - last_tick)
            last_tick = now
            self.network.release_due(now)
            for drive in self.drives.values():
                drive.tick(now)
            self.imu.tick(now)
            self._check_epoch()

    # ---------------------------------------------------------------- time
    @property
    def scenario_t_s(self) -> float:
        return 0.0 if self.epoch_s is None else self.t_s - self.epoch_s

    def _set_period(self, period_s: float) -> None:
        if period_s > 0:
            self.period_s = period_s

    def _check_epoch(self) -> None:
        if self.epoch_s is None and any(d.cia.state == State.OPERATION_ENABLED for d in self.drives.values()):
            with self.lock:
                self.epoch_s = self.t_s

    def _advance_to(self, t_s: float) -> None:
        with self.lock:
            while t_s - self.t_s > 1e-9:
                self._advance(min(t_s - self.t_s, self.period_s))

    def _advance(self, dt_s: float) -> None:
        torque = np.zeros(3)
        for drive in self.drives.values():
            torque[drive.drivetrain - 1] = drive.applied_torque_nm
        scenario_t = self.scenario_t_s
        self.physics.step(torque, dt_s, scenario_t)
        self.t_s += dt_s
        for drive in self.drives.values():
            drive.advance(dt_s)
        self._sync_wheels()
        if self.record:
            p = self.physics
            self.trace.append(TraceRow(self.t_s, self.scenario_t_s, float(p.theta_rad), float(p.theta_dot_rad_s),
                                       tuple(float(x) for x in p.omega_rad_s),  # type: ignore[arg-type]
                                       tuple(float(x) for x in torque)))  # type: ignore[arg-type]
        self.schedule.update(self.scenario_t_s, float(self.physics.theta_rad))

    def _sync_wheels(self) -> None:
        p = self.physics
        for drive in self.drives.values():
            i = drive.drivetrain - 1
            drive.set_wheel(float(p.omega_rad_s[i]), float(p.wheel_angle_rad[i]))

    def _on_sync(self, can_id: int, data: bytes, timestamp: float) -> None:
        self._last_sync_wall = time.monotonic()
        with self.lock:
            if self.fast:
                if self.syncs > 0:
                    self._advance(self.period_s)
                self.imu.poll(self.t_s)
                if self.decoys is not None:
                    self.decoys.poll(self.t_s)
            else:
                self._advance_to(time.monotonic() - self._wall0)
            self.syncs += 1
            for drive in self.drives.values():
                drive.on_sync()
            if self.record:
                self.sync_log.append(SyncRow(
                    self.syncs, self.t_s, {n: d.cia.state for n, d in self.drives.items()},
                    {n: d.applied_torque_nm for n, d in self.drives.items()},
                ))

    # ---------------------------------------------------------------- faults
    def _on_fault_event(self, fault: Fault) -> None:
        drive = self.drives.get(fault.node or -1)
        if drive is None:
            return
        if fault.kind == "emcy":
            drive.inject_emcy(fault.code if fault.code is not None else DEFAULT_EMCY_CODE)
        elif fault.kind == "drive-fault":
            drive.inject_fault(fault.code if fault.code is not None else DEFAULT_DRIVE_FAULT_CODE)

    # ---------------------------------------------------------------- queries
    def drive(self, node_id: int) -> SimulatedEpos4:
        return self.drives[node_id]

    def status(self) -> PlantStatus:
        with self.lock:
            return PlantStatus(
                t_s=self.t_s, scenario_t_s=self.scenario_t_s, theta_rad=float(self.physics.theta_rad),
                theta_dot_rad_s=float(self.physics.theta_dot_rad_s), syncs=self.syncs,
                drives=tuple(d.status() for d in self.drives.values()), imu_samples=self.imu.samples_sent,
                active_faults=tuple(describe(f) for f in self.schedule.active()), fast=self.fast,
            )

    def status_line(self) -> str:
        """One line for the terminal: clock, crawler state, each drive's state and torque, faults."""
        s = self.status()
        drives = " ".join(
            f"{d.node_id}:{SHORT_STATE[d.state]}{'(silent)' if d.silent else ''} {d.applied_torque_nm:+6.1f}Nm"
            for d in s.drives
        )
        faults = ", ".join(s.active_faults) or "none"
        mode = "lock-step" if s.fast else "real-time"
        return (f"t={s.scenario_t_s:7.2f}s ({mode}, {s.syncs} SYNC) θ={s.theta_rad:+.4f} rad "
                f"θ̇={s.theta_dot_rad_s:+.4f} rad/s | {drives} | IMU {s.imu_samples} | faults: {faults}")


def _model_physics(profile: Profile, setup: str, scenario: Scenario, seed: int) -> Physics:
    """The shared crawler model as the plant's physics (imported here: model/ loads numba's kernels)."""
    from .physics import ModelPhysics

    return ModelPhysics(profile, setup, scenario, seed=seed)
