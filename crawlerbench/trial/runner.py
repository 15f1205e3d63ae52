"""One trial end to end: choose the plant, bring the drives up, run the loop, stop safely, write
the record, signals, trace and plots.

Order matters for safety: every input (profile, scenario, setup, controller, rate) is validated
before the bus is opened, the operator confirms before drives are enabled on hardware, and from
the first NMT start on, every exit path runs the bench's safe stop.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import shutil
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from ..bus import BusSettings
from ..bus.inprocess import INTERFACE as INPROCESS
from ..bus.open import BusOpenError, open_bus
from ..config import check_run, load_profile, load_scenario
from ..config.profile import Profile
from ..config.run_options import with_torque_limit
from ..config.scenario import Scenario
from ..control.factory import CONTROLLER_NAMES, make_controller
from ..devices.bench import Bench, BringUpError, cycle_ms_for, stop_record
from ..devices.epos4 import DriveError
from ..devices.od_check import require_od_file
from ..errors import CrawlerbenchError
from ..protocol import objects as od
from ..protocol.busload import MAX_LOAD, bus_load, max_rate_hz
from ..runtime.interrupts import EmergencyStop, Interrupted, InterruptGuard, interrupt_guard, signal_name
from ..runtime.live import LiveState, LiveView
from ..runtime.loop import (
    COMPLETED,
    INTERRUPTED,
    TERMINATED,
    LoopOutcome,
    LoopSettings,
    StopRequest,
    run_loop,
    stop_drives,
)
from ..runtime.realtime import SchedulerInfo, apply_realtime, restore_normal
from ..runtime.signals import SignalRecorder
from ..runtime.timing import OverrunPolicy
from .metrics import compute_metrics
from .plots import plot_trial
from .record import (
    RunDirClaim,
    RunDirError,
    check_run_dir,
    claim_run_dir,
    default_run_dir,
    software_info,
    write_error_log,
    write_outputs,
)
from .verdict import evaluate as evaluate_verdict

PlantChoice = Literal["auto", "hw", "sim"]
SIM_MARKER_TEXT = "crawlerbench-sim"


class TrialError(CrawlerbenchError):
    """A trial that cannot start for a reason the operator can act on (exit code attached)."""


@dataclass
class RunOptions:
    setup: str = "3wd"
    ctrl: str = "pid"
    scenario: str = "nom"
    profile: str | None = None
    plant: PlantChoice = "auto"
    bus: BusSettings | None = None  # resolved -i/-c/-b (command line > env > config file > profile)
    rate_hz: float | None = None
    duration_s: float | None = None
    fast: bool = False
    seed: int = 0
    out: Path | None = None
    out_new: bool = False  # --out-new: an existing --out gets a new folder DIR-N beside it
    runs_root: Path = Path("runs")
    no_input: bool = False
    yes: bool = False
    torque_nm: float | None = None
    torque_limit_nm: float | None = None  # --torque-limit-nm: lowers the setup's limit for this run only
    operator: str | None = None
    station: str | None = None
    realtime: bool = True
    live: bool = False
    trace_suffix: str = ".log"
    overrun_max_consecutive: int = 5
    plots: bool = True
    faults: list = field(default_factory=list)
    confirm: Callable[[str], bool] | None = None  # asks the operator; None = never ask
    # Plugs for tests and tools (OpenHTF-style): wrap the controller, see the simulated plant.
    controller_wrapper: Callable[[object], object] | None = None
    on_plant: Callable[[object], None] | None = None
    sim_record: bool = False
    say: Callable[[str], None] = print
    steps: object | None = None  # trial.steps.StepRunner: operator steps before / after (None: none asked)
    od_file: str | None = None  # --od: the drives' EDS/DCF (else the profile's can.drive.od_file)


@dataclass
class TrialResult:
    record: dict
    out_dir: Path
    exit_code: int


def _vcan_available(channel: str) -> bool:
    return channel.startswith("vcan") and Path(f"/sys/class/net/{channel}").exists()


def sim_bus_settings(requested: BusSettings, lockstep: bool = False) -> BusSettings:
    """Where the simulated plant lives: on vcan when SocketCAN is there (the kernel's CAN path is
    exercised), else in this process on a channel of its own: python-can's virtual bus in real time (a
    notifier thread at each end, like a wire), the in-process bus in lock-step (bus/inprocess.py: the
    same frames handed over in the sender's thread)."""
    if requested.interface == "socketcan" and requested.channel.startswith("vcan") and _vcan_available(
        requested.channel
    ):
        return requested
    if requested.interface == "socketcan" and Path("/sys/class/net/vcan0").exists():
        return BusSettings(interface="socketcan", channel="vcan0", bitrate=requested.bitrate,
                           origin={"interface": "simulated plant", "channel": "vcan0 exists"})
    if requested.interface in ("virtual", INPROCESS):
        return requested
    channel = f"crawlerbench-sim-{os.getpid()}-{time.monotonic_ns()}"
    if lockstep:
        return BusSettings(interface=INPROCESS, channel=channel, bitrate=requested.bitrate,
                           origin={"interface": "simulated plant, lock-step (no SocketCAN)", "channel": "generated"})
    return BusSettings(interface="virtual", channel=channel, bitrate=requested.bitrate,
                       origin={"interface": "simulated plant (no SocketCAN)", "channel": "generated"})


def _nodes_answering(settings: BusSettings, profile: Profile) -> tuple[list[int], list[int]]:
    """(answering, expected) drive node IDs on the bus: one SDO request each and a short listen."""
    from ..devices.occupancy import nodes_answering

    expected = [d.node_id.value for d in profile.drivetrains]
    bus = open_bus(settings)
    try:
        return nodes_answering(bus, expected, timeout_s=0.3), expected
    finally:
        bus.shutdown()


def _is_simulated_drive(bench: Bench) -> bool:
    """A simulated drive says so in 0x5FFF; a real EPOS4 has no such object (SDO abort)."""
    for drive in bench.drives:
        try:
            raw = drive.node.sdo.upload(od.SIM_MARKER, 0)
        except Exception:
            continue
        if raw.rstrip(b"\x00").decode(errors="ignore") == SIM_MARKER_TEXT:
            return True
    return False


@dataclass
class TrialPlan:
    """Every input of a trial, validated; nothing is opened to make it."""

    profile: Profile
    scenario: Scenario
    prof_loaded: object
    scen_loaded: object
    rate_hz: float
    bus_load: float
    duration_s: float
    controller: object
    requested: BusSettings
    driven: tuple[bool, bool, bool]
    steps_before: list | None = None


@dataclass
class TrialRun:
    """What one trial opened and learned, for the stop, the clean-up and the record."""

    record: dict
    claim: RunDirClaim
    plant_kind: str | None = None
    master_bus: BusSettings | None = None
    sim_plant: object | None = None
    bench: Bench | None = None
    recorder: SignalRecorder | None = None
    outcome: LoopOutcome | None = None
    sched: SchedulerInfo = field(default_factory=SchedulerInfo)
    exit_code: int = 0
    emergency: bool = False  # a second signal before the loop: stop at once, unconfirmed

    @property
    def out_dir(self) -> Path:
        return self.claim.path


def run_trial(opts: RunOptions) -> TrialResult:
    """validate → choose the plant → run on the bench → finish the record.

    Raises TrialError (or ConfigError / BusOpenError) before anything moved, leaving no folder; from the
    claim of the run folder on, every signal, fault and exception ends in a record (runtime/interrupts.py).
    """
    with interrupt_guard() as guard:
        try:
            guard.begin_trial()
            plan = validate(opts)
            if opts.steps is not None:  # nothing is opened yet: an abort leaves nothing behind
                plan.steps_before = opts.steps.before(plan.scenario, plan.profile, opts.setup, opts.ctrl,  # type: ignore[attr-defined]
                                                      plan.duration_s)
            guard.enter("claim")  # a signal here is kept and acted on once the folder is made
            run = _claim_run(opts, plan)
            try:
                guard.enter("open")
                guard.raise_pending()
                choose_plant(opts, plan, run)
                run_on_bench(opts, plan, run, guard)
            except (TrialError, BusOpenError):  # refused before anything was enabled: no half-made folder
                run.claim.release()
                if run.claim.created:
                    shutil.rmtree(run.out_dir, ignore_errors=True)
                raise
            except KeyboardInterrupt as exc:  # choosing the plant: nothing opened that is still open
                _note_interrupt(run, exc, "before bring-up (no drive was touched)")
            return finish_record(opts, plan, run, guard)
        finally:
            guard.enter("between")


def validate(opts: RunOptions) -> TrialPlan:
    """Every input checked before the bus is touched (TrialError / ConfigError, exit 2)."""
    prof_l = with_torque_limit(load_profile(opts.profile), opts.setup, opts.torque_limit_nm)
    scen_l = load_scenario(opts.scenario)
    profile: Profile = prof_l.doc
    scenario: Scenario = scen_l.doc
    check_run(prof_l, scen_l, opts.setup, rate_hz=opts.rate_hz, duration_s=opts.duration_s, torque_nm=opts.torque_nm)
    if opts.setup not in profile.setups:
        raise TrialError(f"--setup: expected one of {', '.join(profile.setups)}, found {opts.setup!r}")
    if opts.ctrl not in CONTROLLER_NAMES:
        raise TrialError(f"--ctrl: expected one of {', '.join(CONTROLLER_NAMES)}, found {opts.ctrl!r}")
    rate_hz = float(opts.rate_hz if opts.rate_hz is not None else profile.controllers.rate_hz.value)
    load = _check_rate(opts, profile, prof_l.path, rate_hz)
    duration_s = float(opts.duration_s if opts.duration_s is not None else scenario.duration_s)
    if not duration_s > 0:
        raise TrialError(f"--duration: expected a positive number of seconds, found {duration_s:g}")
    if round(duration_s * rate_hz) < 1:  # a run of no cycle would measure nothing (and must never pass)
        raise TrialError(f"--duration: expected at least one loop period ({1 / rate_hz:g} s at {rate_hz:g} Hz), "
                         f"found {duration_s:g} s")
    if opts.fast and opts.plant == "hw":
        raise TrialError("--fast: lock-step exists only for the simulated plant; drop --fast or use --plant sim")
    if opts.out is not None:
        try:
            check_run_dir(Path(opts.out), new=opts.out_new)  # refused before anything is opened
        except RunDirError as exc:
            raise TrialError(str(exc), exc.exit_code) from None
    controller = make_controller(opts.ctrl, profile, opts.setup, scenario, torque_nm=opts.torque_nm)
    if opts.controller_wrapper is not None:
        controller = opts.controller_wrapper(controller)
    requested = opts.bus or BusSettings(interface=profile.can.interface, channel=profile.can.channel,
                                        bitrate=profile.can.bitrate.value)
    driven = tuple(d in profile.setup(opts.setup).driven for d in (1, 2, 3))
    return TrialPlan(profile=profile, scenario=scenario, prof_loaded=prof_l, scen_loaded=scen_l, rate_hz=rate_hz,
                     bus_load=load, duration_s=duration_s, controller=controller, requested=requested,
                     driven=driven)  # type: ignore[arg-type]


def _check_rate(opts: RunOptions, profile: Profile, profile_path: str, rate_hz: float) -> float:
    """A rate with a whole-ms period (0x60C2:01) that fits the bus and the drives' OD file; returns the
    worst-case bus load."""
    try:
        cycle_ms = cycle_ms_for(rate_hz)
    except ValueError as exc:
        raise TrialError(f"--rate: {exc}") from None
    require_od_file(profile, profile_path, opts.od_file, cycle_ms)  # ConfigError: one line per mismatch
    bitrate = (opts.bus.bitrate if opts.bus and opts.bus.bitrate else None) or profile.can.bitrate.value
    load = bus_load(rate_hz, bitrate, profile.sensors.imu_rate_hz.value)
    if load > MAX_LOAD:
        raise TrialError(
            f"--rate: {rate_hz:g} Hz needs {load:.0%} of a {bitrate / 1e6:g} Mbit/s bus (worst case); expected a "
            f"rate up to {max_rate_hz(bitrate, profile.sensors.imu_rate_hz.value):.0f} Hz (bus load <= {MAX_LOAD:.0%})")
    return load


def _claim_run(opts: RunOptions, plan: TrialPlan) -> TrialRun:
    """The run folder, created and locked (a second run on it is refused, never interleaved), and the
    record's first lines: from here on every ending writes a record."""
    try:
        claim = claim_run_dir(Path(opts.out) if opts.out else default_run_dir(
            opts.runs_root, opts.setup, opts.ctrl, plan.scenario.name), new=opts.out_new or not opts.out)
    except RunDirError as exc:
        raise TrialError(str(exc), exc.exit_code) from None
    prof_l, scen_l, scenario = plan.prof_loaded, plan.scen_loaded, plan.scenario
    record: dict = {
        "setup": opts.setup, "controller": opts.ctrl, "scenario": scenario.name,
        "surface_case": scenario.surface_case, "plant": "not chosen", "bus": None,
        "rate_hz": plan.rate_hz, "bus_load_worst": round(plan.bus_load, 3), "duration_s": plan.duration_s,
        "fast": opts.fast, "seed": opts.seed,
        "torque_limit_nm": plan.profile.setup(opts.setup).torque_limit_nm.model_dump(exclude_none=True),
        "started_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "operator": opts.operator, "station": opts.station, "software": software_info(),
        "profile": {"name": plan.profile.name, "path": prof_l.path, "sha256": prof_l.sha256},  # type: ignore[attr-defined]
        "scenario_file": {"name": scenario.name, "path": scen_l.path, "sha256": scen_l.sha256},  # type: ignore[attr-defined]
        "files": {"signals": "signals.csv", "trace": f"trace{opts.trace_suffix}"},
    }
    if plan.steps_before is not None:
        record["operator_steps"] = {"before": plan.steps_before, "after": []}
    return TrialRun(record=record, claim=claim)


def choose_plant(opts: RunOptions, plan: TrialPlan, run: TrialRun) -> None:
    """Hardware when every drive answers, the simulated plant when none does (or --plant sim); mixed
    hardware and --plant hw without drives are refused (exit 3). Never falls back under --plant hw."""
    requested, kind, banner = plan.requested, "hardware", ""
    if opts.plant == "sim":
        kind, banner = "sim", "simulated plant (--plant sim)"
    else:
        try:
            answering, expected = _nodes_answering(requested, plan.profile)
        except BusOpenError as exc:
            if opts.plant == "hw":
                raise
            answering, expected = [], []
            kind, banner = "sim", f"no CAN hardware reachable ({exc}); using the SIMULATED plant"
        missing = sorted(set(expected) - set(answering))
        if opts.plant == "hw" and missing:
            raise TrialError(
                f"--plant hw: node(s) {', '.join(map(str, missing))} do not answer on {requested.describe()}; "
                "check power, wiring and node IDs (`crawlerbench probe`)", exit_code=3)
        if opts.plant == "auto" and answering and missing:
            raise TrialError(
                f"only node(s) {', '.join(map(str, answering))} answer on {requested.describe()}; "
                f"{', '.join(map(str, missing))} are missing. Mixed hardware is never simulated around: "
                "fix the bus or choose --plant sim on a bus without the robot", exit_code=3)
        if not answering and kind == "hardware":
            kind, banner = "sim", f"no drives answer on {requested.describe()}; using the SIMULATED plant"
    if kind == "hardware" and opts.fast:
        raise TrialError("--fast: lock-step exists only for the simulated plant, and hardware answered")
    run.plant_kind, run.master_bus = kind, requested
    if kind == "sim":
        run.master_bus = sim_bus_settings(requested, lockstep=opts.fast)
        banner = f"{banner}; plant on {run.master_bus.describe()}" + (" (lock-step)" if opts.fast else "")
    run.record["plant"] = kind
    run.record["bus"] = {"interface": run.master_bus.interface, "channel": run.master_bus.channel,
                         "bitrate": run.master_bus.bitrate}
    if banner:
        _say(opts, f"[plant] {banner}")


def run_on_bench(opts: RunOptions, plan: TrialPlan, run: TrialRun, guard: InterruptGuard) -> None:
    """Open the bench, confirm on hardware, bring the drives up, run the loop. Every ending (fault,
    signal, exception) passes the ``finally``: the drives are stopped where they were touched."""
    try:
        _open_bench(opts, plan, run)
        guard.enter("bring-up")
        guard.drives_live = True
        if opts.realtime:  # before bring-up: the full collection behind gc.freeze() can take 0.3 s on a slow
            run.sched = apply_realtime()  # machine, which must not fall between two heartbeat checks
            for w in run.sched.warnings:
                _say(opts, f"[loop] warning: {w}")
        assert run.bench is not None
        run.bench.bring_up()
        run.recorder = SignalRecorder(run.out_dir / "signals.csv", capacity=max(4096, int(plan.rate_hz * 8)))
        run.outcome = _loop(opts, plan, run, guard)
    except (BringUpError, DriveError) as exc:
        run.record["stop_reason"], run.record["stop_detail"] = "bring_up_failed", str(exc)
        run.exit_code = 1
    except KeyboardInterrupt as exc:  # a signal while opening or bringing up (raise phases)
        run.emergency = isinstance(exc, EmergencyStop)
        _note_interrupt(run, exc, "during bring-up" if guard.phase == "bring-up" else
                        "before bring-up (no drive was touched)")
    except (TrialError, BusOpenError):
        raise
    except Exception as exc:  # anything else before the loop took over (a malformed SDO answer, ...)
        run.record["stop_reason"] = "bring_up_failed"
        run.record["stop_detail"] = f"{type(exc).__name__}: {exc}"
        write_error_log(run.record, run.out_dir, traceback.format_exc())
        run.exit_code = 1
    finally:
        _shut_down(opts, run, guard)


def _open_bench(opts: RunOptions, plan: TrialPlan, run: TrialRun) -> None:
    """Start the simulated plant (if chosen), open the bench, and on hardware ask before enabling."""
    profile = plan.profile
    assert run.master_bus is not None
    if run.plant_kind == "sim":
        from ..sim.plant import SimulatedPlant

        _warm_model(opts, plan)

        run.sim_plant = SimulatedPlant(profile, opts.setup, plan.scenario, open_bus(run.master_bus), fast=opts.fast,
                                       seed=opts.seed, faults=list(opts.faults), record=opts.sim_record)
        if opts.on_plant is not None:
            opts.on_plant(run.sim_plant)
        run.sim_plant.start()  # type: ignore[attr-defined]
    run.bench = Bench.open(run.master_bus, profile, opts.setup, trace_path=run.out_dir / run.record["files"]["trace"],
                           rate_hz=plan.rate_hz)
    if opts.fast:
        run.bench.use_lockstep()
    if run.plant_kind == "hardware" and _is_simulated_drive(run.bench):
        run.plant_kind = run.record["plant"] = "sim"
        _say(opts, "[plant] the drives on this bus report themselves as SIMULATED; recorded as plant: sim")
    if run.plant_kind == "hardware" and not opts.yes:
        if opts.no_input or opts.confirm is None:
            raise TrialError("on hardware the drives are enabled only after confirmation: "
                             "pass --yes to confirm non-interactively", exit_code=2)
        nodes = ", ".join(str(profile.node_id(d)) for d in profile.setup(opts.setup).driven)
        if not opts.confirm(f"Enable drives {nodes} ({opts.setup}, {opts.ctrl}) and move the crawler?"):
            raise TrialError("not confirmed by the operator; nothing was enabled", exit_code=1)


def _warm_model(opts: RunOptions, plan: TrialPlan) -> None:
    """Load the model's compiled kernels now, on a throw-away plant: loading them on the simulated
    plant's first SYNC, in this process, holds the interpreter long enough for bring-up's SDO requests
    to time out on a loaded machine."""
    from ..model.params import plant_params
    from ..model.plant import CrawlerPlant

    with contextlib.suppress(Exception):  # only a warm-up: the real plant reports any real problem
        CrawlerPlant(plant_params(plan.profile, opts.setup, plan.scenario), batch=1).step(
            np.zeros((1, 3)), 1.0 / plan.rate_hz, np.ones((1, 3)))


def _loop(opts: RunOptions, plan: TrialPlan, run: TrialRun, guard: InterruptGuard) -> LoopOutcome:
    scenario, profile, bench = plan.scenario, plan.profile, run.bench
    assert bench is not None and run.recorder is not None
    cfg = LoopSettings(
        rate_hz=plan.rate_hz, duration_s=plan.duration_s, reference_rad_s=scenario.reference_rad_s,
        start_angle_rad=scenario.start_angle_rad, driven=plan.driven,
        wheel_radius_m=profile.crawler.wheel_radius_m.value,
        contact_radius_m=profile.crawler.member_diameter_m.value / 2,
        lockstep=opts.fast, overrun=OverrunPolicy(max_consecutive=opts.overrun_max_consecutive),
    )
    live_state = LiveState(title=f"{opts.setup} · {opts.ctrl} · {scenario.name} · {run.plant_kind}",
                           total_s=plan.duration_s, reference_rad_s=scenario.reference_rad_s, driven=plan.driven,
                           status="running", drive_states=bench.drive_states)
    stop = StopRequest()
    guard.stop = stop
    guard.enter("loop")  # from here a signal is a stop request the loop honours at the next cycle
    with LiveView(live_state, enabled=opts.live):
        return run_loop(bench, plan.controller, cfg, run.recorder, stop, live=live_state, guard=guard)  # type: ignore[arg-type]


def _note_interrupt(run: TrialRun, exc: KeyboardInterrupt, where: str) -> None:
    """A signal ended the trial before its loop: the record says which and where; exit 130."""
    name = signal_name(exc.signum) if isinstance(exc, Interrupted) else "Ctrl-C"
    run.record["stop_reason"] = exc.reason if isinstance(exc, Interrupted) else INTERRUPTED
    run.record["stop_detail"] = f"{name} {where}"
    run.exit_code = 130


def _shut_down(opts: RunOptions, run: TrialRun, guard: InterruptGuard) -> None:
    """Stop the drives where bring-up had started them, then close the bench, the plant and signals.csv."""
    if opts.realtime:
        restore_normal()
    bench = run.bench
    if bench is not None and bench.started:  # bring-up failed or was interrupted half way
        report, path = stop_drives(bench, guard, emergency=run.emergency)
        run.record["safe_stop"] = stop_record(report)
        run.record["stop_path"] = path
    elif bench is not None and guard.drives_live and run.outcome is None:  # bring-up began, no drive started
        run.record["safe_stop"] = stop_record(bench.release())
        run.record["stop_path"] = ["no drive was started: NMT pre-operational, heartbeat consumer released"]
    guard.drives_live = False
    guard.enter("record")
    if bench is not None:
        run.record["malformed_frames"] = bench.malformed_frames()
        run.record["bench"] = bench.wire_report()  # bit 12 drops, RPDO order before SYNC
        bench.close()
    if run.sim_plant is not None:
        run.record["sim_final"] = _sim_final_state(run.sim_plant)
        run.sim_plant.stop()  # type: ignore[attr-defined]
    if run.recorder is not None:
        run.record["signals_lost"] = run.recorder.close()


def finish_record(opts: RunOptions, plan: TrialPlan, run: TrialRun, guard: InterruptGuard) -> TrialResult:
    """Operator steps after, the loop's outcome, metrics and verdict into the record; written before
    the plots, and again with them. Exit 130 when any signal came, whatever the phase."""
    record, scenario = run.record, plan.scenario
    record["finished_at"] = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    if opts.steps is not None:  # after the safe stop; a signal ends the questions, never the record
        try:
            guard.enter("after-steps")
            record["operator_steps"]["after"] = opts.steps.after(  # type: ignore[attr-defined]
                scenario, plan.profile, opts.setup, opts.ctrl, plan.duration_s)
        except KeyboardInterrupt:
            pass  # StepRunner.after marks what was left unanswered; a signal before it leaves the list empty
        finally:
            guard.enter("record")
    outcome = run.outcome
    record["loop"] = {**(outcome.timing if outcome else {}), "scheduler": run.sched.as_dict(),
                      "overrun_policy": OverrunPolicy(max_consecutive=opts.overrun_max_consecutive).describe()}
    if outcome is not None:
        _outcome_into_record(record, outcome, run.out_dir)
    else:
        record.setdefault("cycles", 0)
    record["interrupts"] = guard.event_records  # the guard's live list: a signal until the last write is in it
    reason = record.get("stop_reason", COMPLETED)
    exit_code = run.exit_code or (0 if reason == COMPLETED else (130 if reason in (INTERRUPTED, TERMINATED) else 1))
    try:  # the record first, then the plots (and the record again with them): never lost to a plot
        exit_code = write_outputs(
            record, run.out_dir, recorder=run.recorder,
            trace=run.bench.network.trace if run.bench is not None else None,
            metrics=lambda sig: metrics_from_signals(sig, plan.driven, plan.profile.drive.torque_continuous_nm.value),
            verdict=lambda rec: _verdict(rec, scenario), plots=_plotter(opts, plan, run, guard), exit_code=exit_code)
    finally:
        run.claim.release()
    return TrialResult(record=record, out_dir=run.out_dir, exit_code=130 if guard.interrupted else exit_code)


def _outcome_into_record(record: dict, outcome: LoopOutcome, out_dir: Path) -> None:
    report = outcome.stop_report
    record["cycles"] = outcome.cycles
    record["stop_reason"] = outcome.stop_reason
    record["stop_detail"] = outcome.stop_detail
    record["stop_path"] = outcome.stop_path
    record["sync_at_stop"] = outcome.sync_at_stop
    record["safe_stop"] = stop_record(report)  # type: ignore[arg-type]
    if outcome.traceback_text and not isinstance(outcome.exception, KeyboardInterrupt):
        write_error_log(record, out_dir, outcome.traceback_text)


def _verdict(record: dict, scenario: Scenario) -> tuple[str, dict]:
    """The scenario's verdict; a run in which no control cycle ran is aborted, never a pass."""
    verdict, detail = evaluate_verdict(record, scenario.limits, scenario.duration_s)
    if not record.get("cycles") and verdict != "aborted":
        verdict, detail = "aborted", {**detail, "reason": "no control cycle ran: nothing was measured"}
    return verdict, detail


def _plotter(opts: RunOptions, plan: TrialPlan, run: TrialRun, guard: InterruptGuard) -> Callable | None:
    """The plots, in their own phase: a signal skips them (the record is already written) rather than
    delaying the exit; an interrupted trial is not plotted at all."""
    if not opts.plots:
        return None
    title = f"{opts.setup} · {opts.ctrl} · {plan.scenario.name} ({run.plant_kind})"
    wheels = plan.profile.setup(opts.setup).driven

    def plots(sig: dict, done: list) -> None:
        if guard.interrupted:
            run.record["files"]["plots_skipped"] = "interrupted"
            return
        try:
            guard.enter("plots")
            plot_trial(sig, run.out_dir, title, wheels, done)
        except KeyboardInterrupt:
            run.record["files"]["plots_skipped"] = "interrupted"
        finally:
            guard.enter("record")

    return plots


def _say(opts: RunOptions, text: str) -> None:
    """The operator's messages; a closed stdout (`... | head`) or terminal never stops a trial (Rich
    answers a broken pipe with SystemExit(1), after pointing stdout at /dev/null)."""
    with contextlib.suppress(OSError, SystemExit):
        opts.say(text)


def metrics_from_signals(sig: dict[str, np.ndarray], driven: tuple[bool, ...],
                         torque_nominal_nm: float | None = None) -> dict:
    """The record's metrics, computed from signals.csv alone (so anyone can recompute them); the nominal
    torque normalises Eq. 41's MEACI (trial/metrics.py)."""
    stack = lambda f: np.stack([sig[f"wheel{w}_{f}"] for w in (1, 2, 3)], axis=-1)  # noqa: E731
    m = compute_metrics(
        t_s=sig["t_s"], reference_rad_s=sig["reference_rad_s"], crawler_angle_rad=sig["crawler_angle_rad"],
        crawler_rate_rad_s=sig["crawler_rate_rad_s"], slip=stack("slip"), torque_nm=stack("torque_cmd_nm"),
        wheel_speed_rad_s=stack("speed_rad_s"), driven=list(driven), torque_nominal_nm=torque_nominal_nm,
    )
    return m.as_dict() if hasattr(m, "as_dict") else dict(m.__dict__)


def _sim_final_state(plant: object) -> dict:
    try:
        import dataclasses

        status = plant.status()  # type: ignore[attr-defined]
        return dataclasses.asdict(status) if dataclasses.is_dataclass(status) else {"status": str(status)}
    except Exception as exc:
        return {"error": str(exc)}
