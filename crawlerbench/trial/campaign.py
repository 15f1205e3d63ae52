"""Campaigns: the paper's physical test matrix (Table 7) as a sequence of scripted trials.

Order (paper Section 8.1): every setup and controller on NOM, then the test surfaces (S1, S2, then
any other scenario). Within a surface the setups follow a snake order (the setup of the previous
trial first) and each combination's repeats run back to back, so trials sharing a mechanical setup
are grouped and the operator is asked only for what changes (trial/steps.py carries the rest).

On disk (``DIR``): ``campaign.json`` (the plan, each trial's status, the summary) and
``trials/NN-<scenario>-<setup>-<ctrl>[-rK]/`` with the trial's record.json, signals.csv, trace and
plots. ``record.json`` is written atomically last, so it marks a finished trial: ``--resume``
skips those, moves a folder without one (a killed trial) aside as ``*.interrupted-N`` (never
deleting data) and runs it again; the summary is always rebuilt from the records on disk.

A failed trial (verdict or fault) does not stop the campaign, except a safety stop on hardware
(fault, limiter fault, exception, overruns, failed bring-up, an unconfirmed safe stop): then the
campaign pauses with the reason and asks the operator; with ``--no-input`` it stops, exit 1.
"""

from __future__ import annotations

import datetime as dt
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..config import load_profile, load_scenario
from ..config.scenario import Scenario
from .record import read_record, write_json_atomic
from .runner import RunOptions, TrialResult, run_trial

CAMPAIGN_FILE = "campaign.json"
TRIALS_DIR = "trials"
SURFACE_ORDER = ("NOM", "S1", "S2", "other")
RERUN_STOP_REASONS = ("interrupted", "terminated")  # stopped by the operator: not a result, run again
SAFETY_STOPS = ("fault", "limiter_fault", "exception", "overruns", "bring_up_failed")
METRIC_COLUMNS = ("mean_abs_slip", "distance_rad", "iae", "meaci")  # Table 7's |λ̄|, dist, IAE, MEACI

# Paper Table 7 (model.md §9): (controller, surface) -> setup -> (|λ̄|, distance rad, IAE, MEACI)
PAPER_TABLE7: dict[tuple[str, str], dict[str, tuple[float, float, float, float]]] = {
    ("open-loop", "NOM"): {"2wd": (0.73, 0.25, 1.38, 1.08), "3wd": (0.64, 0.80, 2.06, 2.56)},
    ("open-loop", "S1"): {"2wd": (0.89, 0.29, 1.30, 0.92), "3wd": (0.30, 1.43, 2.32, 4.12)},
    ("open-loop", "S2"): {"3wd": (0.70, 0.27, 3.32, 2.25)},
    ("pid", "NOM"): {"2wd": (0.66, 0.40, 1.36, 1.65), "3wd": (0.18, 1.27, 0.30, 3.38)},
    ("pid", "S1"): {"2wd": (0.78, 0.49, 2.46, 3.32), "3wd": (0.24, 1.55, 0.24, 3.96)},
    ("pid", "S2"): {"3wd": (0.70, 1.10, 0.37, 2.31)},
    ("slip", "NOM"): {"2wd": (0.69, 0.38, 2.32, 2.32), "3wd": (0.60, 1.30, 0.41, 3.19)},
    ("slip", "S1"): {"2wd": (0.83, 0.40, 3.38, 4.40), "3wd": (0.63, 1.47, 0.44, 3.44)},
    ("slip", "S2"): {"3wd": (0.59, 0.20, 1.20, 0.53)},
}
PAPER_ENERGY_2WD_VS_3WD_PCT = -7.04  # "2wd used 7.04 % less energy per rad than 3wd, ignoring S2"
PAPER_NOTES = {("2wd", "S2"): "the paper has no 2wd S2 trials: 2wd could not start on S2 (Section 8.2.2)"}


class CampaignError(Exception):
    """A campaign that cannot start or continue for a reason the user can fix (one line, exit code)."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class PlannedTrial:
    index: int
    name: str  # folder name under trials/
    setup: str
    ctrl: str
    scenario: str  # as given (built-in name or path)
    scenario_name: str
    surface_case: str
    repeat: int
    seed: int
    duration_s: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _surface_rank(case: str) -> int:
    return SURFACE_ORDER.index(case) if case in SURFACE_ORDER else len(SURFACE_ORDER)


def plan_campaign(setups: Sequence[str], ctrls: Sequence[str], scenarios: Sequence[str], repeat: int = 1,
                  seed: int = 0, duration_s: float | None = None) -> list[PlannedTrial]:
    """The trial order: surfaces as the paper (NOM, S1, S2, other), setups snaking, repeats together."""
    loaded: list[tuple[str, Scenario]] = [(s, load_scenario(s).doc) for s in scenarios]
    loaded.sort(key=lambda item: _surface_rank(item[1].surface_case))  # stable: given order within a case
    plan: list[PlannedTrial] = []
    order = list(setups)
    for spec, scn in loaded:
        if plan and plan[-1].setup in order:  # start where the crawler already is: fewer motor swaps
            order = [plan[-1].setup] + [s for s in order if s != plan[-1].setup]
        for setup in order:
            for ctrl in ctrls:
                for r in range(1, repeat + 1):
                    i = len(plan) + 1
                    suffix = f"-r{r}" if repeat > 1 else ""
                    plan.append(PlannedTrial(
                        index=i, name=f"{i:02d}-{scn.name}-{setup}-{ctrl}{suffix}", setup=setup, ctrl=ctrl,
                        scenario=spec, scenario_name=scn.name, surface_case=scn.surface_case, repeat=r,
                        seed=seed + r - 1, duration_s=float(duration_s if duration_s is not None else scn.duration_s),
                    ))
        order = list(reversed(order)) if len(order) > 1 else order
    return plan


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


# --------------------------------------------------------------------------------------------
# summary (Table 7 layout) and the paper's orderings, always from the records on disk


def _mean(values: list[float | None]) -> float | None:
    vals = [float(v) for v in values if isinstance(v, int | float) and math.isfinite(float(v))]
    return sum(vals) / len(vals) if vals else None


def summarize(entries: Sequence[tuple[dict, dict | None]]) -> dict:
    """Table 7 cells (controller × surface × setup, repeats averaged) from (planned trial, record) pairs."""
    setups: list[str] = []
    ctrls: list[str] = []
    scenarios: list[dict] = []
    cells: dict[tuple[str, str, str], dict] = {}
    for plan, rec in entries:
        setup, ctrl, scn = plan["setup"], plan["ctrl"], plan["scenario_name"]
        if setup not in setups:
            setups.append(setup)
        if ctrl not in ctrls:
            ctrls.append(ctrl)
        if scn not in [s["name"] for s in scenarios]:
            scenarios.append({"name": scn, "surface_case": plan["surface_case"]})
        cell = cells.setdefault((ctrl, scn, setup), {
            "ctrl": ctrl, "scenario": scn, "surface_case": plan["surface_case"], "setup": setup,
            "trials": [], "verdicts": [], "_m": []})
        cell["trials"].append(plan["name"])
        cell["verdicts"].append(rec.get("verdict") if rec else "not run")
        # an aborted trial's metrics cover only part of the trial: counted, but kept out of the averages
        if rec and rec.get("metrics") and rec.get("verdict") in ("pass", "fail"):
            cell["_m"].append(rec["metrics"])
    out_cells = []
    for cell in cells.values():
        ms = cell.pop("_m")
        cell["n"] = len(ms)
        cell["aborted"] = sum(1 for v in cell["verdicts"] if v == "aborted")
        for key in (*METRIC_COLUMNS, "energy_per_rad", "energy_j"):
            cell[key] = _mean([m.get(key) for m in ms])
        paper = PAPER_TABLE7.get((cell["ctrl"], cell["surface_case"]), {}).get(cell["setup"])
        cell["paper"] = dict(zip(METRIC_COLUMNS, paper, strict=True)) if paper else None
        cell["paper_note"] = PAPER_NOTES.get((cell["setup"], cell["surface_case"]))
        out_cells.append(cell)
    summary = {"setups": setups, "ctrls": ctrls, "scenarios": scenarios, "columns": list(METRIC_COLUMNS),
               "cells": out_cells}
    summary["energy"] = energy_comparison(out_cells)
    summary["orderings"] = orderings(out_cells, paper=paper_cells())
    return summary


def paper_cells() -> list[dict]:
    """Table 7 as summary cells, so the orderings can be checked on the paper's own numbers."""
    return [{"ctrl": c, "scenario": s, "surface_case": s, "setup": setup,
             **dict(zip(METRIC_COLUMNS, vals, strict=True))}
            for (c, s), per in PAPER_TABLE7.items() for setup, vals in per.items()]


def energy_comparison(cells: Sequence[dict]) -> dict:
    """Energy per radian per setup and the 2wd vs 3wd difference, NOM and S1 only (as the paper)."""
    by = {(c["ctrl"], c["scenario"], c["setup"]): c for c in cells}
    pairs = [(by[(c, s, "2wd")], by[(c, s, "3wd")]) for (c, s, setup) in by
             if setup == "2wd" and (c, s, "3wd") in by and by[(c, s, "2wd")]["surface_case"] in ("NOM", "S1")]
    pairs = [(a, b) for a, b in pairs if a.get("energy_per_rad") is not None and b.get("energy_per_rad") is not None]
    e2 = _mean([a["energy_per_rad"] for a, _ in pairs])
    e3 = _mean([b["energy_per_rad"] for _, b in pairs])
    per_setup: dict[str, dict[str, float | None]] = {}
    for c in cells:
        per_setup.setdefault(c["setup"], {})[c["scenario"]] = _mean(
            [x.get("energy_per_rad") for x in cells if x["setup"] == c["setup"] and x["scenario"] == c["scenario"]])
    return {
        "definition": "mean over the controller x surface cells on NOM and S1 that both setups ran of "
                      "energy_j / |distance_rad| (J/rad); difference = (2wd - 3wd) / 3wd",
        "mean_2wd_j_per_rad": e2, "mean_3wd_j_per_rad": e3, "cells_compared": len(pairs),
        "difference_2wd_vs_3wd_pct": (100.0 * (e2 - e3) / e3) if (e2 is not None and e3) else None,
        "paper_pct": PAPER_ENERGY_2WD_VS_3WD_PCT, "per_setup_and_scenario": per_setup,
    }


ORDERING_CLAIMS = (
    ("3wd-further", "3wd travels further than 2wd", "distance_rad"),
    ("3wd-tracks-better", "3wd tracks better than 2wd (lower IAE)", "iae"),
    ("open-loop-worst", "open loop tracks worst (highest IAE of the controllers)", "iae"),
    ("slip-most-effort", "slip control costs more effort than PID (higher MEACI)", "meaci"),
)


def _status(held: int, total: int) -> str:
    if total == 0:
        return "not tested"
    if held == total:
        return "holds"
    return "holds mostly" if held * 2 > total else "does not hold"


def _compare(cells: Sequence[dict]) -> dict[str, list[dict]]:
    by = {(c["ctrl"], c["scenario"], c["setup"]): c for c in cells}
    out: dict[str, list[dict]] = {cid: [] for cid, _, _ in ORDERING_CLAIMS}

    def val(c: dict | None, key: str) -> float | None:
        v = c.get(key) if c else None
        return float(v) if isinstance(v, int | float) and math.isfinite(float(v)) else None

    for (ctrl, scn, setup), c in by.items():
        if setup != "2wd":
            continue
        other = by.get((ctrl, scn, "3wd"))
        where = f"{ctrl} · {c['surface_case'] if c['surface_case'] != 'other' else scn}"
        d2, d3 = val(c, "distance_rad"), val(other, "distance_rad")
        if d2 is not None and d3 is not None:
            out["3wd-further"].append({"where": where, "a": d3, "b": d2, "holds": d3 > d2,
                                       "text": f"3wd {d3:.3g} rad vs 2wd {d2:.3g} rad"})
        i2, i3 = val(c, "iae"), val(other, "iae")
        if i2 is not None and i3 is not None:
            out["3wd-tracks-better"].append({"where": where, "a": i3, "b": i2, "holds": i3 < i2,
                                             "text": f"3wd {i3:.3g} vs 2wd {i2:.3g}"})
    groups = sorted({(c["scenario"], c["setup"]) for c in cells})
    for scn, setup in groups:
        here = {ctrl: c for (ctrl, s, st), c in by.items() if s == scn and st == setup}
        case = next(iter(here.values()))["surface_case"]
        where = f"{setup} · {case if case != 'other' else scn}"
        ol = val(here.get("open-loop"), "iae")
        rest = {k: val(c, "iae") for k, c in here.items() if k != "open-loop" and val(c, "iae") is not None}
        if ol is not None and rest:
            worst_other = max(rest.values())
            out["open-loop-worst"].append({"where": where, "a": ol, "b": worst_other, "holds": ol > worst_other,
                                           "text": f"open loop {ol:.3g} vs "
                                                   + ", ".join(f"{k} {v:.3g}" for k, v in rest.items())})
        ms, mp = val(here.get("slip"), "meaci"), val(here.get("pid"), "meaci")
        if ms is not None and mp is not None:
            out["slip-most-effort"].append({"where": where, "a": ms, "b": mp, "holds": ms > mp,
                                            "text": f"slip {ms:.4g} Nm vs PID {mp:.4g} Nm"})
    return out


def orderings(cells: Sequence[dict], paper: Sequence[dict] | None = None) -> list[dict]:
    """Which of the paper's orderings hold in these cells: per comparison and overall, computed."""
    got = _compare(cells)
    ref = _compare(paper) if paper is not None else {}
    result = []
    for cid, claim, metric in ORDERING_CLAIMS:
        comps = got[cid]
        held = sum(1 for c in comps if c["holds"])
        row = {"id": cid, "claim": claim, "metric": metric, "held": held, "total": len(comps),
               "status": _status(held, len(comps)), "comparisons": comps}
        if cid in ref:
            p_held = sum(1 for c in ref[cid] if c["holds"])
            row["paper"] = {"held": p_held, "total": len(ref[cid]), "status": _status(p_held, len(ref[cid]))}
        result.append(row)
    return result


def campaign_entries(campaign_dir: Path) -> tuple[dict, list[tuple[dict, dict | None]]]:
    """campaign.json and, per planned trial, its record on disk (None when it has none yet)."""
    campaign_dir = Path(campaign_dir)
    doc = read_record(campaign_dir / CAMPAIGN_FILE)
    entries: list[tuple[dict, dict | None]] = []
    for t in doc["trials"]:
        rec_path = campaign_dir / t["dir"] / "record.json"
        entries.append((t, read_record(rec_path) if rec_path.is_file() else None))
    return doc, entries


def rebuild_summary(campaign_dir: Path) -> dict:
    """Recompute the summary from the records on disk and store it in campaign.json."""
    doc, entries = campaign_entries(campaign_dir)
    doc["summary"] = summarize(entries)
    doc["updated_at"] = _now()
    write_json_atomic(Path(campaign_dir) / CAMPAIGN_FILE, doc)
    return doc["summary"]


# --------------------------------------------------------------------------------------------
# running


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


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
        "kind": "crawlerbench-campaign", "version": 1, "created_at": _now(), "updated_at": _now(),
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
    from .steps import StepsAborted

    doc, plan = prepare(opts)
    out = Path(opts.out)
    cfile = out / CAMPAIGN_FILE
    (out / TRIALS_DIR).mkdir(parents=True, exist_ok=True)
    doc["sessions"].append({"started_at": _now(), "resume": opts.resume, "no_input": opts.no_input})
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
            t.update(status="running", started_at=_now())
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
            except Exception as exc:  # TrialError, BusOpenError, ConfigError: nothing moved
                t["status"] = "pending"
                code = getattr(exc, "exit_code", 2)
                text = "; ".join(exc.problems) if hasattr(exc, "problems") else str(exc)
                status, message, exit_code = "stopped", f"{p.name}: cannot start: {text}", code
                break
            wall = time.monotonic() - t0
            rec = result.record
            t.update(status="finished", verdict=rec.get("verdict"), stop_reason=rec.get("stop_reason"),
                     exit_code=result.exit_code, wall_s=round(wall, 3), finished_at=_now())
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
    doc["sessions"][-1]["finished_at"] = _now()
    write_json_atomic(cfile, doc)
    summary = rebuild_summary(out)
    if status == "complete":
        _, entries = campaign_entries(out)
        if any(rec is None or rec.get("verdict") != "pass" for _, rec in entries):
            exit_code = max(exit_code, 1)
    return CampaignResult(exit_code=exit_code, status=status, message=message, summary=summary, path=out,
                          ran=ran, skipped=skipped)
