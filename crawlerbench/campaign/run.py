"""Running a campaign: prepare or resume the folder, run each planned trial, pause for the operator on a safety stop."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..config import load_profile, load_scenario
from ..trial.record import RecordLostError, read_record, write_json_atomic
from ..trial.runner import RunOptions, TrialResult, run_trial
from .plan import CAMPAIGN_FILE, TRIALS_DIR, CampaignError, PlannedTrial, now_iso, plan_campaign
from .summary import campaign_entries, rebuild_summary

RERUN_STOP_REASONS = ("interrupted", "terminated")  # stopped by the operator: not a result, run again


SAFETY_STOPS = ("fault", "limiter_fault", "exception", "overruns", "bring_up_failed")


def move_aside(path: Path, tag: str) -> Path:
    """Rename a trial folder to ``<name>.<tag>-N`` (first free N): data is kept, never deleted."""
    n = 1
    while (target := path.with_name(f"{path.name}.{tag}-{n}")).exists():
        n += 1
    path.rename(target)
    return target


def needs_operator(record: dict) -> str | None:
    """Why this trial's stop needs the operator before the campaign goes on (None: it does not)."""
    if record.get("plant") != "hardware":
        return None
    reason = record.get("stop_reason")
    problems = list((record.get("safe_stop") or {}).get("problems") or [])
    if reason in SAFETY_STOPS or problems:
        detail = record.get("stop_detail") or ""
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


def _matrix(opts: CampaignOptions) -> dict:
    return {"setups": list(opts.setups), "ctrls": list(opts.ctrls), "scenarios": list(opts.scenarios),
            "repeat": opts.repeat, "seed": opts.seed, "duration_s": opts.duration_s}


def prepare(opts: CampaignOptions) -> tuple[dict, list[PlannedTrial]]:
    """Validate and plan (fresh), or load the plan (resume); nothing is written before it is valid."""
    out = Path(opts.out)
    cfile = out / CAMPAIGN_FILE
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
    if opts.resume:
        if not cfile.is_file():
            raise CampaignError(f"--resume: {cfile} not found: expected the folder of an earlier campaign")
        doc = read_record(cfile)
        if doc.get("kind") != "crawlerbench-campaign":
            raise CampaignError(f"{cfile}: kind: expected 'crawlerbench-campaign', found {doc.get('kind')!r}")
        plan = [PlannedTrial(**{k: t[k] for k in PlannedTrial.__dataclass_fields__}) for t in doc["trials"]]
        for spec in dict.fromkeys(p.scenario for p in plan):
            load_scenario(spec)  # still there and valid
        return doc, plan
    if cfile.exists():
        raise CampaignError(f"--out {out}: holds a campaign already: pass --resume to continue it, "
                            "or choose another folder")
    if out.exists() and any(out.iterdir()):
        raise CampaignError(f"--out {out}: exists and is not empty: choose a new folder")
    plan = plan_campaign(opts.setups, opts.ctrls, opts.scenarios, opts.repeat, opts.seed, opts.duration_s)
    doc = {
        "kind": "crawlerbench-campaign", "version": 1, "created_at": now_iso(), "updated_at": now_iso(),
        "matrix": _matrix(opts), "plant": opts.plant, "fast": opts.fast, "profile": opts.profile,
        "status": "planned", "message": "", "sessions": [],
        "trials": [{**p.as_dict(), "dir": f"{TRIALS_DIR}/{p.name}", "status": "pending", "verdict": None,
                    "stop_reason": None, "exit_code": None, "wall_s": None, "set_aside": []} for p in plan],
        "summary": None,
    }
    return doc, plan


def check_resume_matrix(doc: dict, given: dict) -> None:
    """A resume with matrix options that differ from the plan is refused (it would mix campaigns)."""
    planned = doc.get("matrix", {})
    for key in MATRIX_KEYS:
        if key in given and given[key] is not None and given[key] != planned.get(key):
            raise CampaignError(f"--resume: --{key.replace('_s', '').replace('_', '-')} {given[key]!r} differs from "
                                f"the campaign's {planned.get(key)!r}: drop the option to resume, or use a new --out")


def trial_state(trial_dir: Path) -> tuple[str, dict | None]:
    rec_path = trial_dir / "record.json"
    if rec_path.is_file():
        rec = read_record(rec_path)
        if rec.get("stop_reason") in RERUN_STOP_REASONS:
            return "stopped-by-operator", rec
        return "finished", rec
    return ("interrupted", None) if trial_dir.exists() else ("pending", None)


def run_campaign(opts: CampaignOptions, hooks: CampaignHooks,
                 run_fn: Callable[[RunOptions], TrialResult] = run_trial) -> CampaignResult:
    """Run (or resume) a campaign; returns its exit code: 0 all pass, 1 any fail/stop, 130 interrupted."""
    from ..trial.steps import StepsAborted

    doc, plan = prepare(opts)
    out = Path(opts.out)
    cfile = out / CAMPAIGN_FILE
    (out / TRIALS_DIR).mkdir(parents=True, exist_ok=True)
    doc["sessions"].append({"started_at": now_iso(), "resume": opts.resume, "no_input": opts.no_input})
    by_name = {t["name"]: t for t in doc["trials"]}
    todo: list[PlannedTrial] = []
    skipped: list[str] = []
    for p in plan:
        t = by_name[p.name]
        tdir = out / t["dir"]
        state, rec = trial_state(tdir)
        if state == "finished" and rec is not None:
            t.update(status="finished", verdict=rec.get("verdict"), stop_reason=rec.get("stop_reason"))
            skipped.append(p.name)
            continue
        if state in ("interrupted", "stopped-by-operator"):
            aside = move_aside(tdir, "interrupted")
            t.setdefault("set_aside", []).append(str(aside.relative_to(out)))
            hooks.say(f"[campaign] {p.name}: {'killed' if state == 'interrupted' else 'stopped'} mid-trial "
                      f"earlier; its data is kept in {aside.relative_to(out)}, running it again")
        t["status"] = "pending"
        todo.append(p)
    doc["status"] = "running"
    write_json_atomic(cfile, doc)
    if opts.resume and hasattr(hooks.steps, "forget_mechanical_state"):
        hooks.steps.forget_mechanical_state()  # nobody knows what was changed by hand meanwhile

    status, message, exit_code = "complete", "", 0
    ran: list[str] = []
    i = 0
    try:  # Ctrl-C between trials (plots, files): the trials on disk stay as they are
        while i < len(todo):
            p = todo[i]
            t = by_name[p.name]
            tdir = out / t["dir"]
            hooks.steps.trial_name = p.name  # type: ignore[attr-defined]
            hooks.trial_started(p, len(skipped) + len(ran) + 1, len(plan))
            t.update(status="running", started_at=now_iso())
            write_json_atomic(cfile, doc)
            run_opts = RunOptions(
                setup=p.setup, ctrl=p.ctrl, scenario=p.scenario, profile=opts.profile, plant=opts.plant,  # type: ignore[arg-type]
                bus=opts.bus, duration_s=opts.duration_s, fast=opts.fast, seed=p.seed, out=tdir,  # type: ignore[arg-type]
                no_input=opts.no_input, yes=opts.yes, operator=opts.operator, station=opts.station,
                realtime=opts.realtime, live=False, plots=opts.plots, confirm=hooks.confirm, say=hooks.say,
                steps=hooks.steps,
            )
            t0 = time.monotonic()
            try:
                result = run_fn(run_opts)
            except StepsAborted as exc:
                t["status"] = "pending"
                status, message, exit_code = "stopped", f"{p.name}: {exc}", 130
                break
            except (KeyboardInterrupt, EOFError) as exc:
                t["status"] = "pending"
                what = "end of input" if isinstance(exc, EOFError) else "interrupted"
                hint = " (pass --no-input to take the scenarios' defaults)" if isinstance(exc, EOFError) else ""
                status = "interrupted"
                message = f"{p.name}: {what}{hint}; anything it wrote is kept and re-run on --resume"
                exit_code = 130
                break
            except RecordLostError as exc:  # the trial ran, its record.json could not be written (full disk)
                t["status"] = "pending"
                status, message, exit_code = "stopped", f"{p.name}: {exc}", exc.exit_code
                break
            except Exception as exc:  # TrialError, BusOpenError, ConfigError: nothing moved
                t["status"] = "pending"
                code = getattr(exc, "exit_code", 2)
                text = "; ".join(exc.problems) if hasattr(exc, "problems") else str(exc)
                status, message, exit_code = "stopped", f"{p.name}: cannot start: {text}", code
                break
            wall = time.monotonic() - t0
            rec = result.record
            t.update(status="finished", verdict=rec.get("verdict"), stop_reason=rec.get("stop_reason"),
                     exit_code=result.exit_code, wall_s=round(wall, 3), finished_at=now_iso())
            ran.append(p.name)
            write_json_atomic(cfile, doc)
            hooks.trial_finished(p, rec, wall)
            if rec.get("stop_reason") in RERUN_STOP_REASONS or getattr(hooks.steps, "interrupted", False):
                status = "interrupted"
                message = f"{p.name}: stopped by the operator ({rec.get('stop_reason')}); resume with --resume"
                exit_code = 130
                break
            why = needs_operator(rec)
            if why:
                if opts.no_input or hooks.decide is None:
                    status, message, exit_code = "stopped", f"{p.name}: {why}; inspect the crawler, then resume", 1
                    break
                choice = hooks.decide(why, p)
                if choice == "retry":
                    aside = move_aside(tdir, "failed")
                    t.setdefault("set_aside", []).append(str(aside.relative_to(out)))
                    ran.pop()
                    hooks.steps.forget_mechanical_state()  # type: ignore[attr-defined]
                    continue
                if choice != "continue":
                    status, message, exit_code = "stopped", f"{p.name}: {why}; stopped by the operator", 1
                    break
                hooks.steps.forget_mechanical_state()  # type: ignore[attr-defined]
            i += 1
    except KeyboardInterrupt:
        status, message, exit_code = "interrupted", "interrupted between trials; continue with --resume", 130

    doc["status"] = status
    doc["message"] = message
    doc["sessions"][-1]["finished_at"] = now_iso()
    write_json_atomic(cfile, doc)
    summary = rebuild_summary(out)
    if status == "complete":
        _, entries = campaign_entries(out)
        if any(rec is None or rec.get("verdict") != "pass" for _, rec in entries):
            exit_code = max(exit_code, 1)
    return CampaignResult(exit_code=exit_code, status=status, message=message, summary=summary, path=out,
                          ran=ran, skipped=skipped)
