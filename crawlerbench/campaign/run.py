"""Running a campaign: prepare or resume the folder, run each planned trial, pause for the operator on a safety stop."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..clock import utc_now_iso as now_iso
from ..config import load_profile, load_scenario
from ..trial.record import RecordLostError, RunDirError, lock_folder, write_json_atomic
from ..trial.records import RecordFileError, TrialRecord, load_record
from ..trial.runner import RunOptions, TrialResult, run_trial
from .files import CampaignFile, CampaignTrial, Matrix, Session, check_inside, load_campaign_file
from .plan import CAMPAIGN_FILE, TRIALS_DIR, CampaignError, PlannedTrial, plan_campaign
from .summary import campaign_entries, rebuild_summary

RERUN_STOP_REASONS = ("interrupted", "terminated")  # stopped by the operator: not a result, run again


SAFETY_STOPS = ("fault", "limiter_fault", "exception", "overruns", "bring_up_failed")


def move_aside(path: Path, tag: str) -> Path:
    """Rename a trial folder to ``<name>.<tag>-N`` (first free N): data is kept, never deleted.
    Only ever a real folder (never a symlink: renaming one would leave its target where it is)."""
    if path.is_symlink():
        raise CampaignError(f"{path}: is a symlink: a trial folder is set aside only when it is a folder")
    n = 1
    while (target := path.with_name(f"{path.name}.{tag}-{n}")).exists():
        n += 1
    path.rename(target)
    return target


def needs_operator(record: TrialRecord | dict) -> str | None:
    """Why this trial's stop needs the operator before the campaign goes on (None: it does not)."""
    rec = TrialRecord.of(record)
    if rec.plant != "hardware":
        return None
    reason = rec.stop_reason
    problems = list(rec.safe_stop.problems) if rec.safe_stop else []
    if reason in SAFETY_STOPS or problems:
        detail = rec.stop_detail or ""
        text = f"safety stop on hardware: {reason}" + (f" ({detail})" if detail else "")
        if problems:
            text += f"; safe stop problems: {'; '.join(map(str, problems))}"
        return text
    return None




@dataclass
class CampaignOptions:
    setups: list[str]
    ctrls: list[str]
    scenarios: list[str]
    out: Path
    repeat: int = 1
    resume: bool = False
    no_input: bool = False
    yes: bool = False
    fast: bool = False
    plant: str = "auto"
    bus: object | None = None  # BusSettings
    profile: str | None = None
    seed: int = 0
    duration_s: float | None = None
    realtime: bool = True
    plots: bool = True
    operator: str | None = None
    station: str | None = None
    workers: int = 1  # trials side by side (campaign/parallel.py): only --plant sim --fast, nobody asked
    dask: str | None = None  # or on the Dask scheduler at this address


@dataclass
class CampaignHooks:
    """How the campaign talks to the operator and the screen (the CLI gives Rich versions)."""

    steps: object  # trial.steps.StepRunner
    say: Callable[[str], None] = print
    confirm: Callable[[str], bool] | None = None  # drives enable on hardware; None: never asks
    decide: Callable[[str, PlannedTrial], str] | None = None  # after a safety stop: continue | retry | stop
    trial_started: Callable[[PlannedTrial, int, int], None] = lambda _t, _i, _n: None
    trial_finished: Callable[[PlannedTrial, dict | None, float], None] = lambda _t, _r, _w: None


@dataclass
class CampaignResult:
    exit_code: int
    status: str
    message: str
    summary: dict
    path: Path
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)


MATRIX_KEYS = ("setups", "ctrls", "scenarios", "repeat", "seed", "duration_s")

Stop = tuple[str, str, int]  # (campaign status, message, exit code)


def _matrix(opts: CampaignOptions) -> Matrix:
    return Matrix(setups=list(opts.setups), ctrls=list(opts.ctrls), scenarios=list(opts.scenarios),
                  repeat=opts.repeat, seed=opts.seed, duration_s=opts.duration_s)


def _check_options(opts: CampaignOptions) -> None:
    profile = load_profile(opts.profile).doc
    for s in opts.setups:
        if s not in profile.setups:
            raise CampaignError(f"--setups: expected names among {', '.join(profile.setups)}, found {s!r}")
    if opts.repeat < 1:
        raise CampaignError(f"--repeat: expected a whole number >= 1, found {opts.repeat}")
    if opts.duration_s is not None and not opts.duration_s > 0:
        raise CampaignError(f"--duration: expected a positive number of seconds, found {opts.duration_s:g}")
    if opts.fast and opts.plant == "hw":
        raise CampaignError("--fast: lock-step exists only for the simulated plant; drop --fast or use --plant sim")
    from .parallel import parallel_refusal, wants_parallel

    if wants_parallel(opts.workers, opts.dask) and (why := parallel_refusal(opts)) is not None:
        raise CampaignError(why)  # on hardware, or someone would be asked: one trial at a time


def load_for_resume(out: Path) -> CampaignFile:
    """campaign.json of an earlier campaign, checked as untrusted input (types, version, folders inside)."""
    if not (out / CAMPAIGN_FILE).exists() and not (out / CAMPAIGN_FILE).is_symlink():
        raise CampaignError(f"--resume: {out / CAMPAIGN_FILE} not found: expected the folder of an earlier campaign")
    doc = load_campaign_file(out)
    check_inside(out, doc)
    return doc


def prepare(opts: CampaignOptions) -> tuple[CampaignFile, list[PlannedTrial]]:
    """Validate and plan (fresh), or load the plan (resume); nothing is written before it is valid."""
    out = Path(opts.out)
    _check_options(opts)
    if opts.resume:
        doc = load_for_resume(out)
        plan = [t.planned() for t in doc.trials]
        for spec in dict.fromkeys(p.scenario for p in plan):
            load_scenario(spec)  # still there and valid
        return doc, plan
    if (out / CAMPAIGN_FILE).exists():
        raise CampaignError(f"--out {out}: holds a campaign already: pass --resume to continue it, "
                            "or choose another folder")
    if out.exists() and any(out.iterdir()):
        raise CampaignError(f"--out {out}: exists and is not empty: choose a new folder")
    plan = plan_campaign(opts.setups, opts.ctrls, opts.scenarios, opts.repeat, opts.seed, opts.duration_s)
    doc = CampaignFile(
        created_at=now_iso(), updated_at=now_iso(), matrix=_matrix(opts), plant=opts.plant, fast=opts.fast,
        profile=opts.profile, status="planned", message="", sessions=[],
        trials=[CampaignTrial(**p.as_dict(), dir=f"{TRIALS_DIR}/{p.name}", status="pending") for p in plan])
    return doc, plan


def check_resume_matrix(doc: CampaignFile, given: dict) -> None:
    """A resume with matrix options that differ from the plan is refused (it would mix campaigns)."""
    for key in MATRIX_KEYS:
        planned = getattr(doc.matrix, key)
        if key in given and given[key] is not None and given[key] != planned:
            raise CampaignError(f"--resume: --{key.replace('_s', '').replace('_', '-')} {given[key]!r} differs from "
                                f"the campaign's {planned!r}: drop the option to resume, or use a new --out")


def trial_state(trial_dir: Path) -> tuple[str, TrialRecord | None]:
    """finished | stopped-by-operator | interrupted (a folder without a record) | pending (no folder)."""
    rec_path = trial_dir / "record.json"
    if rec_path.is_file() and not rec_path.is_symlink():
        try:
            rec = load_record(rec_path)
        except RecordFileError as exc:
            raise CampaignError(f"{exc} (move the trial folder away by hand, then resume)") from None
        if rec.stop_reason in RERUN_STOP_REASONS:
            return "stopped-by-operator", rec
        return "finished", rec
    return ("interrupted", None) if trial_dir.exists() or trial_dir.is_symlink() else ("pending", None)


def _sort_trials(doc: CampaignFile, plan: list[PlannedTrial], out: Path,
                 hooks: CampaignHooks) -> tuple[list[PlannedTrial], list[str]]:
    """(to run, already finished). Every state is read before any folder is set aside: a refusal renames nothing."""
    states = [(p, doc.trial(p.name), *trial_state(out / doc.trial(p.name).dir)) for p in plan]
    todo: list[PlannedTrial] = []
    skipped: list[str] = []
    for p, t, state, rec in states:
        if state == "finished" and rec is not None:
            t.status, t.verdict, t.stop_reason = "finished", rec.verdict, rec.stop_reason
            skipped.append(p.name)
            continue
        if state in ("interrupted", "stopped-by-operator"):
            aside = move_aside(out / t.dir, "interrupted")
            t.set_aside.append(str(aside.relative_to(out)))
            hooks.say(f"[campaign] {p.name}: {'killed' if state == 'interrupted' else 'stopped'} mid-trial "
                      f"earlier; its data is kept in {aside.relative_to(out)}, running it again")
        t.status = "pending"
        todo.append(p)
    return todo, skipped


def _save(out: Path, doc: CampaignFile) -> None:
    write_json_atomic(out / CAMPAIGN_FILE, doc)


def _run_options(opts: CampaignOptions, hooks: CampaignHooks, p: PlannedTrial, tdir: Path) -> RunOptions:
    return RunOptions(
        setup=p.setup, ctrl=p.ctrl, scenario=p.scenario, profile=opts.profile, plant=opts.plant,  # type: ignore[arg-type]
        bus=opts.bus, duration_s=opts.duration_s, fast=opts.fast, seed=p.seed, out=tdir,  # type: ignore[arg-type]
        no_input=opts.no_input, yes=opts.yes, operator=opts.operator, station=opts.station,
        realtime=opts.realtime, live=False, plots=opts.plots, confirm=hooks.confirm, say=hooks.say,
        steps=hooks.steps,
    )


def _start_failure(p: PlannedTrial, exc: BaseException) -> Stop:
    """Why the campaign stops when a trial raised instead of returning a record."""
    from ..trial.steps import StepsAborted

    if isinstance(exc, StepsAborted):
        return "stopped", f"{p.name}: {exc}", 130
    if isinstance(exc, KeyboardInterrupt | EOFError):
        what = "end of input" if isinstance(exc, EOFError) else "interrupted"
        hint = " (pass --no-input to take the scenarios' defaults)" if isinstance(exc, EOFError) else ""
        return "interrupted", f"{p.name}: {what}{hint}; anything it wrote is kept and re-run on --resume", 130
    if isinstance(exc, RecordLostError):  # the trial ran, its record.json could not be written (full disk)
        return "stopped", f"{p.name}: {exc}", exc.exit_code
    code = getattr(exc, "exit_code", 2)  # TrialError, BusOpenError, ConfigError: nothing moved
    text = "; ".join(exc.problems) if hasattr(exc, "problems") else str(exc)
    return "stopped", f"{p.name}: cannot start: {text}", code


def _after_trial(opts: CampaignOptions, hooks: CampaignHooks, p: PlannedTrial, t: CampaignTrial,
                 rec: TrialRecord, out: Path) -> tuple[Stop | None, bool]:
    """(stop the campaign?, run this trial again?) after a trial that wrote its record."""
    # exit 130: a signal came in some phase of the trial (its safe stop too): never start another
    if (rec.stop_reason in RERUN_STOP_REASONS or t.exit_code == 130
            or getattr(hooks.steps, "interrupted", False)):
        return ("interrupted", f"{p.name}: stopped by the operator ({rec.stop_reason}); resume with --resume",
                130), False
    why = needs_operator(rec)
    if not why:
        return None, False
    if opts.no_input or hooks.decide is None:
        return ("stopped", f"{p.name}: {why}; inspect the crawler, then resume", 1), False
    choice = hooks.decide(why, p)
    if choice not in ("retry", "continue"):
        return ("stopped", f"{p.name}: {why}; stopped by the operator", 1), False
    if choice == "retry":
        aside = move_aside(out / t.dir, "failed")
        t.set_aside.append(str(aside.relative_to(out)))
    hooks.steps.forget_mechanical_state()  # type: ignore[attr-defined]
    return None, choice == "retry"


def _run_one(opts: CampaignOptions, hooks: CampaignHooks, run_fn: Callable[[RunOptions], TrialResult],
             doc: CampaignFile, p: PlannedTrial, number: tuple[int, int]) -> tuple[Stop | None, bool]:
    """One trial: mark it running, run it, store how it went; (stop?, retry?) as ``_after_trial``."""
    out = Path(opts.out)
    t = doc.trial(p.name)
    hooks.steps.trial_name = p.name  # type: ignore[attr-defined]
    hooks.trial_started(p, *number)
    t.status, t.started_at = "running", now_iso()
    _save(out, doc)
    t0 = time.monotonic()
    try:
        result = run_fn(_run_options(opts, hooks, p, out / t.dir))
    except (KeyboardInterrupt, EOFError, Exception) as exc:
        t.status = "pending"
        return _start_failure(p, exc), False
    wall = time.monotonic() - t0
    rec = TrialRecord.of(result.record)
    t.status, t.verdict, t.stop_reason = "finished", rec.verdict, rec.stop_reason
    t.exit_code, t.wall_s, t.finished_at = result.exit_code, round(wall, 3), now_iso()
    _save(out, doc)
    hooks.trial_finished(p, result.record, wall)
    return _after_trial(opts, hooks, p, t, rec, out)


def _run_all(opts: CampaignOptions, hooks: CampaignHooks, run_fn: Callable[[RunOptions], TrialResult],
             doc: CampaignFile, todo: list[PlannedTrial], done_before: int) -> tuple[Stop, list[str]]:
    """Run the trials in order until one stops the campaign; a retry runs the same trial again."""
    from .parallel import run_parallel, wants_parallel

    if wants_parallel(opts.workers, opts.dask):
        return run_parallel(opts, hooks, doc, todo, done_before,
                            lambda p: _run_options(opts, hooks, p, Path(opts.out) / doc.trial(p.name).dir))
    ran: list[str] = []
    i = 0
    try:  # Ctrl-C between trials (plots, files): the trials on disk stay as they are
        while i < len(todo):
            stop, retry = _run_one(opts, hooks, run_fn, doc, todo[i], (done_before + len(ran) + 1, len(doc.trials)))
            if stop is not None:
                if doc.trial(todo[i].name).status == "finished":
                    ran.append(todo[i].name)
                return stop, ran
            if not retry:
                ran.append(todo[i].name)
                i += 1
    except KeyboardInterrupt:
        return ("interrupted", "interrupted between trials; continue with --resume", 130), ran
    return ("complete", "", 0), ran


def run_campaign(opts: CampaignOptions, hooks: CampaignHooks,
                 run_fn: Callable[[RunOptions], TrialResult] = run_trial) -> CampaignResult:
    """Run (or resume) a campaign; returns its exit code: 0 all pass, 1 any fail/stop, 130 interrupted."""
    doc, plan = prepare(opts)
    out = Path(opts.out)
    (out / TRIALS_DIR).mkdir(parents=True, exist_ok=True)
    try:  # one campaign per folder: a second one (--resume) would set aside the trial the first is running
        lock = lock_folder(out, "campaign")
    except RunDirError as exc:
        raise CampaignError(str(exc), exc.exit_code) from None
    try:
        if opts.resume:
            doc, plan = prepare(opts)  # read again under the lock: what the other campaign left
        doc.sessions.append(Session(started_at=now_iso(), resume=opts.resume, no_input=opts.no_input))
        todo, skipped = _sort_trials(doc, plan, out, hooks)
        doc.status = "running"
        _save(out, doc)
        if opts.resume and hasattr(hooks.steps, "forget_mechanical_state"):
            hooks.steps.forget_mechanical_state()  # nobody knows what was changed by hand meanwhile
        (status, message, exit_code), ran = _run_all(opts, hooks, run_fn, doc, todo, len(skipped))
        doc.status, doc.message = status, message
        doc.sessions[-1].finished_at = now_iso()
        _save(out, doc)
        summary = rebuild_summary(out)
    finally:
        lock.release()
    if status == "complete":
        _, entries = campaign_entries(out)
        if any(rec is None or TrialRecord.of(rec).verdict != "pass" for _, rec in entries):
            exit_code = max(exit_code, 1)
    return CampaignResult(exit_code=exit_code, status=status, message=message, summary=summary, path=out,
                          ran=ran, skipped=skipped)
