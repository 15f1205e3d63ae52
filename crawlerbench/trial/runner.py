"""One trial end to end: choose the plant, bring the drives up, run the loop, stop safely, write
the record, signals, trace and plots.

Order matters for safety: every input (profile, scenario, setup, controller, rate) is validated
before the bus is opened, the operator confirms before drives are enabled on hardware, and from
the first NMT start on, every exit path runs the bench's safe stop.
"""

from __future__ import annotations

import datetime as dt
import os
import shutil
import signal
import threading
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
from ..config.scenario import Scenario
from ..control.factory import CONTROLLER_NAMES, make_controller
from ..devices.bench import Bench, BringUpError, StopReport, cycle_ms_for
from ..devices.epos4 import DriveError
from ..devices.od_check import require_od_file
from ..protocol import objects as od
from ..protocol.busload import MAX_LOAD, bus_load, max_rate_hz
from ..runtime.live import LiveState, LiveView
from ..runtime.loop import COMPLETED, INTERRUPTED, TERMINATED, LoopSettings, StopRequest, run_loop
from ..runtime.realtime import SchedulerInfo, apply_realtime, restore_normal
from ..runtime.signals import SignalRecorder
from ..runtime.timing import OverrunPolicy
from .metrics import compute_metrics
from .plots import plot_trial
from .record import (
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


class TrialError(Exception):
    """A trial that cannot start for a reason the operator can act on (exit code attached)."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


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


def run_trial(opts: RunOptions) -> TrialResult:
    """Run one trial; raises TrialError (or ConfigError / BusOpenError) before anything moved."""
    # 1. validate every input before touching the bus
    prof_l = load_profile(opts.profile)
    scen_l = load_scenario(opts.scenario)
    profile: Profile = prof_l.doc
    scenario: Scenario = scen_l.doc
    check_run(prof_l, scen_l, opts.setup, rate_hz=opts.rate_hz, duration_s=opts.duration_s, torque_nm=opts.torque_nm)
    if opts.setup not in profile.setups:
        raise TrialError(f"--setup: expected one of {', '.join(profile.setups)}, found {opts.setup!r}")
    if opts.ctrl not in CONTROLLER_NAMES:
        raise TrialError(f"--ctrl: expected one of {', '.join(CONTROLLER_NAMES)}, found {opts.ctrl!r}")
    rate_hz = float(opts.rate_hz if opts.rate_hz is not None else profile.controllers.rate_hz.value)
    try:
        cycle_ms = cycle_ms_for(rate_hz)
    except ValueError as exc:
        raise TrialError(f"--rate: {exc}") from None
    require_od_file(profile, prof_l.path, opts.od_file, cycle_ms)  # ConfigError: one line per mismatch
    bitrate = (opts.bus.bitrate if opts.bus and opts.bus.bitrate else None) or profile.can.bitrate.value
    load = bus_load(rate_hz, bitrate, profile.sensors.imu_rate_hz.value)
    if load > MAX_LOAD:
        raise TrialError(
            f"--rate: {rate_hz:g} Hz needs {load:.0%} of a {bitrate / 1e6:g} Mbit/s bus (worst case); expected a "
            f"rate up to {max_rate_hz(bitrate, profile.sensors.imu_rate_hz.value):.0f} Hz (bus load <= {MAX_LOAD:.0%})")
    duration_s = float(opts.duration_s if opts.duration_s is not None else scenario.duration_s)
    if not duration_s > 0:
        raise TrialError(f"--duration: expected a positive number of seconds, found {duration_s:g}")
    if opts.fast and opts.plant == "hw":
        raise TrialError("--fast: lock-step exists only for the simulated plant; drop --fast or use --plant sim")
    if opts.out is not None:
        try:
            check_run_dir(Path(opts.out), new=opts.out_new)  # refused before anything is opened
        except RunDirError as exc:
            raise TrialError(str(exc), exc.exit_code) from None
    controller = make_controller(opts.ctrl, profile, opts.setup, scenario, torque_nm=opts.torque_nm)
    if opts.controller_wrapper is not None:
        controller = opts.controller_wrapper(controller)  # type: ignore[assignment]
    requested = opts.bus or BusSettings(interface=profile.can.interface, channel=profile.can.channel,
                                        bitrate=profile.can.bitrate.value)

    # operator steps before the trial: nothing is opened yet, so an abort leaves nothing behind
    steps_before = opts.steps.before(scenario, profile, opts.setup, opts.ctrl, duration_s) if opts.steps else None  # type: ignore[attr-defined]

    # 2. which plant answers
    plant_kind = "hardware"
    banner = ""
    if opts.plant == "sim":
        plant_kind = "sim"
        banner = "simulated plant (--plant sim)"
    else:
        try:
            answering, expected = _nodes_answering(requested, profile)
        except BusOpenError as exc:
            if opts.plant == "hw":
                raise
            answering, expected = [], []
            banner = f"no CAN hardware reachable ({exc}); using the SIMULATED plant"
            plant_kind = "sim"
        else:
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
            if not answering:
                plant_kind = "sim"
                banner = f"no drives answer on {requested.describe()}; using the SIMULATED plant"
    if plant_kind == "hardware" and opts.fast:
        raise TrialError("--fast: lock-step exists only for the simulated plant, and hardware answered")
    master_bus = requested
    sim_plant = None
    if plant_kind == "sim":
        master_bus = sim_bus_settings(requested, lockstep=opts.fast)
        from ..sim.plant import SimulatedPlant

        sim_plant = SimulatedPlant(profile, opts.setup, scenario, open_bus(master_bus), fast=opts.fast,
                                   seed=opts.seed, faults=list(opts.faults), record=opts.sim_record)
        if opts.on_plant is not None:
            opts.on_plant(sim_plant)
        banner = f"{banner}; plant on {master_bus.describe()}" + (" (lock-step)" if opts.fast else "")
    if banner:
        opts.say(f"[plant] {banner}")

    # 3. where the results go (created only now that the inputs are valid)
    try:  # created and locked: a second run on this folder is refused, never interleaved
        claim = claim_run_dir(Path(opts.out) if opts.out else default_run_dir(
            opts.runs_root, opts.setup, opts.ctrl, scenario.name), new=opts.out_new or not opts.out)
    except RunDirError as exc:
        if sim_plant is not None:
            sim_plant.stop()
        raise TrialError(str(exc), exc.exit_code) from None
    out_dir, created_out_dir = claim.path, claim.created
    trace_file = out_dir / f"trace{opts.trace_suffix}"
    started_at = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    driven = tuple(d in profile.setup(opts.setup).driven for d in (1, 2, 3))
    record: dict = {
        "setup": opts.setup, "controller": opts.ctrl, "scenario": scenario.name,
        "surface_case": scenario.surface_case,
        "plant": plant_kind, "bus": {"interface": master_bus.interface, "channel": master_bus.channel,
                                     "bitrate": master_bus.bitrate},
        "rate_hz": rate_hz, "bus_load_worst": round(load, 3), "duration_s": duration_s, "fast": opts.fast,
        "seed": opts.seed,
        "started_at": started_at, "operator": opts.operator, "station": opts.station,
        "software": software_info(),
        "profile": {"name": profile.name, "path": prof_l.path, "sha256": prof_l.sha256},
        "scenario_file": {"name": scenario.name, "path": scen_l.path, "sha256": scen_l.sha256},
        "files": {"signals": "signals.csv", "trace": trace_file.name},
    }
    if steps_before is not None:
        record["operator_steps"] = {"before": steps_before, "after": []}
    stop = StopRequest()
    sched = SchedulerInfo()
    outcome = None
    bench: Bench | None = None
    recorder: SignalRecorder | None = None
    exit_code = 0
    previous_handlers: dict[int, object] = {}
    refused = False
    try:
        if sim_plant is not None:
            sim_plant.start()
        bench = Bench.open(master_bus, profile, opts.setup, trace_path=trace_file, rate_hz=rate_hz)
        if opts.fast:
            bench.use_lockstep()
        if plant_kind == "hardware" and _is_simulated_drive(bench):
            plant_kind = record["plant"] = "sim"
            opts.say("[plant] the drives on this bus report themselves as SIMULATED; recorded as plant: sim")
        if plant_kind == "hardware" and not opts.yes:
            if opts.no_input or opts.confirm is None:
                raise TrialError("on hardware the drives are enabled only after confirmation: "
                                 "pass --yes to confirm non-interactively", exit_code=2)
            nodes = ", ".join(str(profile.node_id(d)) for d in profile.setup(opts.setup).driven)
            if not opts.confirm(f"Enable drives {nodes} ({opts.setup}, {opts.ctrl}) and move the crawler?"):
                raise TrialError("not confirmed by the operator; nothing was enabled", exit_code=1)
        if opts.realtime:  # before bring-up: the full collection behind gc.freeze() can take 0.3 s on a slow
            sched = apply_realtime()  # machine, which must not fall between two heartbeat checks
            for w in sched.warnings:
                opts.say(f"[loop] warning: {w}")
        bench.bring_up()
        recorder = SignalRecorder(out_dir / "signals.csv", capacity=max(4096, int(rate_hz * 8)))
        cfg = LoopSettings(
            rate_hz=rate_hz, duration_s=duration_s, reference_rad_s=scenario.reference_rad_s,
            start_angle_rad=scenario.start_angle_rad, driven=driven,  # type: ignore[arg-type]
            wheel_radius_m=profile.crawler.wheel_radius_m.value,
            contact_radius_m=profile.crawler.member_diameter_m.value / 2,
            lockstep=opts.fast, overrun=OverrunPolicy(max_consecutive=opts.overrun_max_consecutive),
        )
        live_state = LiveState(title=f"{opts.setup} · {opts.ctrl} · {scenario.name} · {plant_kind}",
                               total_s=duration_s, reference_rad_s=scenario.reference_rad_s, driven=driven,
                               status="running", drive_states=bench.drive_states)
        previous_handlers = _install_signal_handlers(stop)
        with LiveView(live_state, enabled=opts.live):
            outcome = run_loop(bench, controller, cfg, recorder, stop, live=live_state)
    except (BringUpError, DriveError) as exc:
        record["stop_reason"] = "bring_up_failed"
        record["stop_detail"] = str(exc)
        exit_code = 1
    except KeyboardInterrupt:  # Ctrl-C before the loop's own handler took over (during bring-up)
        record["stop_reason"], record["stop_detail"] = INTERRUPTED, "Ctrl-C during bring-up"
        exit_code = 130
    except TrialError:  # refused before anything was enabled: leave no half-made run folder behind
        refused = True
        raise
    except Exception as exc:  # anything else before the loop took over (a malformed SDO answer, ...)
        record["stop_reason"] = "bring_up_failed"
        record["stop_detail"] = f"{type(exc).__name__}: {exc}"
        (out_dir / "error.log").write_text(traceback.format_exc())
        record["files"]["error"] = "error.log"
        exit_code = 1
    finally:
        if opts.realtime:
            restore_normal()
        _restore_signal_handlers(previous_handlers)
        if bench is not None:
            if bench.started:  # bring-up failed half way: the drives were started, stop them
                record["safe_stop"] = stop_section(bench.safe_stop())
            record["malformed_frames"] = bench.malformed_frames()
            bench.close()
        if sim_plant is not None:
            record["sim_final"] = _sim_final_state(sim_plant)
            sim_plant.stop()
        if recorder is not None:
            record["signals_lost"] = recorder.close()
        if refused:
            claim.release()
            if created_out_dir:
                shutil.rmtree(out_dir, ignore_errors=True)

    record["finished_at"] = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    if opts.steps is not None:  # after the safe stop; never raises, so the record is always written
        record["operator_steps"]["after"] = opts.steps.after(scenario, profile, opts.setup, opts.ctrl, duration_s)  # type: ignore[attr-defined]
    record["loop"] = {**(outcome.timing if outcome else {}), "scheduler": sched.as_dict(),
                      "overrun_policy": OverrunPolicy(max_consecutive=opts.overrun_max_consecutive).describe()}
    if outcome is not None:
        report = outcome.stop_report
        record["cycles"] = outcome.cycles
        record["stop_reason"] = outcome.stop_reason
        record["stop_detail"] = outcome.stop_detail
        record["stop_path"] = outcome.stop_path
        record["sync_at_stop"] = outcome.sync_at_stop
        record["safe_stop"] = (
            stop_section(report) if report is not None
            else {"confirmed": {}, "final_state": {}, "problems": ["emergency stop: unconfirmed"], "errors": {}}
        )
        if outcome.traceback_text and outcome.stop_reason != INTERRUPTED:
            write_error_log(record, out_dir, outcome.traceback_text)
    else:
        record.setdefault("cycles", 0)
    reason = record.get("stop_reason", COMPLETED)
    if exit_code == 0:
        exit_code = 0 if reason == COMPLETED else (130 if reason in (INTERRUPTED, TERMINATED) else 1)
    title = f"{opts.setup} · {opts.ctrl} · {scenario.name} ({plant_kind})"
    wheels = profile.setup(opts.setup).driven
    try:  # the record first, then the plots (and the record again with them): never lost to a plot
        exit_code = write_outputs(
            record, out_dir, recorder=recorder, trace=bench.network.trace if bench is not None else None,
            metrics=lambda sig: metrics_from_signals(sig, driven, profile.drive.torque_continuous_nm.value),
            verdict=lambda rec: evaluate_verdict(rec, scenario.limits, scenario.duration_s),
            plots=(lambda sig, done: plot_trial(sig, out_dir, title, wheels, done)) if opts.plots else None,
            exit_code=exit_code)
    finally:
        claim.release()
    return TrialResult(record=record, out_dir=out_dir, exit_code=exit_code)


def stop_section(report: StopReport) -> dict:
    """The record's safe_stop: per node confirmed / final state / the steps that raised; all problems."""
    return {"confirmed": report.confirmed, "final_state": report.final_state, "problems": report.problems,
            "errors": report.errors}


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


def _install_signal_handlers(stop: StopRequest) -> dict[int, object]:
    """First Ctrl-C: stop safely and save. Second: raise at once (the loop's finally zeroes torque
    and disables). SIGTERM: stop safely. Only possible from the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    presses = {"n": 0}

    def on_sigint(signum: int, frame: object) -> None:
        presses["n"] += 1
        if presses["n"] == 1:
            stop.request(INTERRUPTED, "Ctrl-C")
        else:
            raise KeyboardInterrupt

    def on_sigterm(signum: int, frame: object) -> None:
        stop.request(TERMINATED, "SIGTERM")

    previous = {signal.SIGINT: signal.getsignal(signal.SIGINT), signal.SIGTERM: signal.getsignal(signal.SIGTERM)}
    signal.signal(signal.SIGINT, on_sigint)
    signal.signal(signal.SIGTERM, on_sigterm)
    return previous


def _restore_signal_handlers(previous: dict[int, object]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)  # type: ignore[arg-type]
