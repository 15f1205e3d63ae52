"""`crawlerbench campaign`: the paper's test matrix as scripted trials, resumable, with a summary."""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, Task, TextColumn, TimeElapsedColumn
from rich.prompt import Prompt
from rich.text import Text

from ..campaign.parallel import choose_workers
from ..campaign.plan import CAMPAIGN_FILE, TRIALS_DIR, CampaignError, PlannedTrial
from ..campaign.run import (
    CampaignHooks,
    CampaignOptions,
    CampaignResult,
    check_resume_matrix,
    load_for_resume,
    prepare,
    run_campaign,
    trial_state,
)
from ..config import SETUP_NAMES, load_profile
from ..control.factory import CONTROLLER_NAMES
from ..report.markdown import summary_markdown
from ..runtime.interrupts import interrupt_guard
from ..trial.record import write_atomic
from ..trial.records import TrialRecord
from ..trial.steps import Prompter, StepRunner
from .bus_options import BITRATE_OPTION, CHANNEL_OPTION, INTERFACE_OPTION, bus_settings
from .common import UserError, check_choice, console, guarded
from .trial_options import PLANTS

DEFAULT_SETUPS = ("2wd", "3wd")
DEFAULT_CTRLS = ("open-loop", "pid", "slip")
DEFAULT_SCENARIOS = ("nom", "s1", "s2")


def split_names(value: str, allowed: tuple[str, ...] | None, option: str) -> list[str]:
    """'a,b' -> ['a', 'b'], each checked against ``allowed`` (None: any name, e.g. scenario paths)."""
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise UserError(f"{option}: expected a comma-separated list, found {value!r}")
    if len(set(names)) != len(names):
        raise UserError(f"{option}: expected each name once, found {value!r}")
    for n in names:
        if allowed is not None:
            check_choice(n, allowed, option)
    return names


class EtaColumn(ProgressColumn):
    """Time left: the remaining planned trial seconds at the wall-clock pace measured so far."""

    def __init__(self, eta: dict):
        super().__init__()
        self.eta = eta

    def render(self, task: Task) -> Text:
        rate = self.eta.get("wall_per_s")
        if rate is None:
            return Text("left: estimating", style="dim")
        running = time.monotonic() - self.eta["trial_t0"] if self.eta.get("trial_t0") else 0.0
        left = max(0.0, rate * self.eta["remaining_s"] - running)
        m, s = divmod(int(left + 0.5), 60)
        return Text(f"left ~{m}:{s:02d}", style="cyan")


@guarded
def campaign(
    setups: str | None = typer.Option(None, "--setups", help="Comma-separated setups (default 2wd,3wd)."),
    ctrls: str | None = typer.Option(None, "--ctrls",
                                     help="Comma-separated controllers (default open-loop,pid,slip)."),
    scenarios: str | None = typer.Option(None, "--scenarios",
                                         help="Comma-separated scenario names or YAML paths (default nom,s1,s2)."),
    repeat: int | None = typer.Option(None, "--repeat", help="Trials per setup x controller x scenario (default 1)."),
    out: Path = typer.Option(..., "--out", help="Campaign folder (campaign.json, trials/, summary.md)."),
    resume: bool = typer.Option(False, "--resume", help="Continue the campaign in --out: skip finished trials."),
    profile: str | None = typer.Option(None, "--profile", help="Profile YAML (default: built-in lab-crawler)."),
    plant: str | None = typer.Option(None, "--plant", help="auto | hw | sim (as `crawlerbench run`) (default auto)."),
    interface: str | None = INTERFACE_OPTION,
    channel: str | None = CHANNEL_OPTION,
    bitrate: int | None = BITRATE_OPTION,
    duration: float | None = typer.Option(None, "--duration", help="Override every scenario's length in s "
                                                                   "(limits are then not evaluated)."),
    fast: bool | None = typer.Option(None, "--fast/--no-fast", help="Lock-step simulated plant (CI) (default no)."),
    seed: int | None = typer.Option(None, "--seed", help="Seed of the simulated noise; repeat k uses seed + k - 1 "
                                                         "(default 0)."),
    no_input: bool = typer.Option(False, "--no-input",
                                  help="Never prompt: scenario defaults (CI); hardware needs --yes."),
    yes: bool = typer.Option(False, "--yes", help="Confirm enabling the drives on hardware without a prompt."),
    operator: str | None = typer.Option(None, "--operator", help="Operator name for the records."),
    station: str | None = typer.Option(None, "--station", help="Test station for the records."),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime", help="Try SCHED_FIFO + frozen GC per trial."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write each trial's plots."),
    workers: int | None = typer.Option(None, "--workers", help="Trials side by side, in processes (0: all cores; "
                                       "default: all cores with --plant sim --fast --no-input, else 1); "
                                       "results do not depend on it."),
    dask: str | None = typer.Option(None, "--dask", help="Run the trials on the Dask scheduler at this address "
                                    "(tcp://host:8786; --plant sim --fast only); needs crawlerbench[cluster]."),
) -> None:
    """Run the Table 7 matrix in the paper's order; writes one folder per trial, campaign.json, summary.md."""
    given, stored = _given_options(setups, ctrls, scenarios, repeat, seed, duration, plant, fast, profile)
    if resume and (out / CAMPAIGN_FILE).exists():
        given, stored = _from_campaign(out, given, stored)
    prof = load_profile(stored["profile"]).doc
    opts = CampaignOptions(
        setups=given["setups"] or list(DEFAULT_SETUPS), ctrls=given["ctrls"] or list(DEFAULT_CTRLS),
        scenarios=given["scenarios"] or list(DEFAULT_SCENARIOS), out=out, repeat=given["repeat"] or 1,
        resume=resume, no_input=no_input, yes=yes, fast=bool(stored["fast"]), plant=stored["plant"] or "auto",
        bus=bus_settings(interface, channel, bitrate, prof), profile=stored["profile"], seed=given["seed"] or 0,
        duration_s=given["duration_s"], realtime=realtime, plots=plots, operator=operator, station=station,
    )
    screen = CampaignScreen(no_input)
    try:
        opts.workers, opts.dask = choose_workers(opts, workers, dask)
        # the ETA needs the remaining scenario seconds: plan first (prepare validates, writes nothing)
        _doc, plan = prepare(opts)
        screen.eta["remaining_s"] = sum(p.duration_s for p in plan
                                        if trial_state(out / TRIALS_DIR / p.name)[0] != "finished")
        with interrupt_guard():  # one handler for every trial: a signal at any moment ends the campaign
            result = run_campaign(opts, screen.hooks())
    except CampaignError as exc:
        raise UserError(str(exc), exc.exit_code) from None
    finally:
        screen.pause()
    _print_result(out, result)
    raise typer.Exit(result.exit_code)


def _given_options(setups: str | None, ctrls: str | None, scenarios: str | None, repeat: int | None,
                   seed: int | None, duration: float | None, plant: str | None, fast: bool | None,
                   profile: str | None) -> tuple[dict, dict]:
    """The matrix options as given (None: not given) and the stored ones, each checked on its own."""
    if plant is not None:
        check_choice(plant, PLANTS, "--plant")
    if repeat is not None and repeat < 1:
        raise UserError(f"--repeat: expected a whole number >= 1, found {repeat}")
    given = {"setups": split_names(setups, SETUP_NAMES, "--setups") if setups is not None else None,
             "ctrls": split_names(ctrls, CONTROLLER_NAMES, "--ctrls") if ctrls is not None else None,
             "scenarios": split_names(scenarios, None, "--scenarios") if scenarios is not None else None,
             "repeat": repeat, "seed": seed, "duration_s": duration}
    return given, {"plant": plant, "fast": fast, "profile": profile}


def _from_campaign(out: Path, given: dict, stored: dict) -> tuple[dict, dict]:
    """On --resume the plan is the campaign's: options that would change it are refused, the rest come from it."""
    try:
        doc = load_for_resume(out)
        check_resume_matrix(doc, given)
    except CampaignError as exc:
        raise UserError(str(exc), exc.exit_code) from None
    m = doc.matrix
    given = {"setups": m.setups, "ctrls": m.ctrls, "scenarios": m.scenarios, "repeat": m.repeat, "seed": m.seed,
             "duration_s": m.duration_s}
    stored = {"plant": stored["plant"] if stored["plant"] is not None else doc.plant,
              "fast": stored["fast"] if stored["fast"] is not None else doc.fast,
              "profile": stored["profile"] if stored["profile"] is not None else doc.profile}
    return given, stored


def _print_result(out: Path, result: CampaignResult) -> None:
    write_atomic(out / "summary.md", summary_markdown(result.summary))
    console.print()
    console.print(summary_markdown(result.summary, brief=True), markup=False, highlight=False, soft_wrap=True)
    skipped = f", {len(result.skipped)} already finished" if result.skipped else ""
    console.print(f"[bold]campaign {result.status}[/]: {len(result.ran)} trial(s) run{skipped}; "
                  f"{out / 'campaign.json'}, {out / 'summary.md'}")
    if result.message:
        console.print(f"[bold yellow]{result.message}[/]")
    if result.status != "complete":
        console.print(f"continue with: crawlerbench campaign --resume --out {out}", markup=False)
    console.print(f"report: crawlerbench report {out}", markup=False)


class CampaignScreen:
    """The campaign on a terminal: a Rich progress bar with ETA, prompts that pause it, a line per trial."""

    def __init__(self, no_input: bool):
        self.no_input = no_input
        self.eta: dict = {"wall_per_s": None, "remaining_s": 0.0, "trial_t0": None, "done_s": 0.0, "wall": 0.0}
        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), EtaColumn(self.eta), console=console, transient=False)
        self.task = self.progress.add_task("campaign", total=1)
        self.live = False
        self.total: int | None = None

    def hooks(self) -> CampaignHooks:
        runner = StepRunner(no_input=self.no_input, prompter=None if self.no_input else Prompter(console),
                            say=self.say, pause=self.pause, resume=self.resume_live)
        return CampaignHooks(steps=runner, say=self.say, confirm=None if self.no_input else self.confirm,
                             decide=None if self.no_input else self.decide, trial_started=self.started,
                             trial_finished=self.finished)

    def pause(self) -> None:
        if self.live:
            self.progress.stop()
            self.live = False

    def resume_live(self) -> None:
        if not self.live and console.is_terminal:
            self.progress.start()
            self.live = True

    def say(self, text: str) -> None:
        self.progress.console.print(text, markup=False, highlight=False, soft_wrap=True)

    def confirm(self, question: str) -> bool:
        self.pause()
        try:
            return typer.confirm(question, default=False)
        finally:
            self.resume_live()

    def decide(self, why: str, trial: PlannedTrial) -> str:
        self.pause()
        try:
            console.print(f"\n[bold red]SAFETY STOP[/] in {trial.name}: {why}")
            console.print("Check the crawler and the drives before going on.")
            answer = Prompt.ask("[r]etry this trial, [c]ontinue with the next, [s]top the campaign",
                                choices=["r", "c", "s"], console=console)
            return {"r": "retry", "c": "continue"}.get(answer, "stop")
        finally:
            self.resume_live()

    def started(self, trial: PlannedTrial, n: int, total: int) -> None:
        if self.total is None:
            self.total = total
            self.progress.update(self.task, total=total, completed=n - 1)
        self.eta["trial_t0"] = time.monotonic()
        self.progress.console.print(f"[bold]── trial {n}/{total}: {trial.name}[/]", highlight=False, soft_wrap=True)
        self.progress.update(self.task, description=f"[{n}/{total}] {trial.setup} · {trial.ctrl} · "
                                                    f"{trial.scenario_name}")
        self.resume_live()

    def finished(self, trial: PlannedTrial, rec: dict | None, wall_s: float) -> None:
        eta = self.eta
        eta["done_s"] += trial.duration_s
        eta["wall"] += wall_s
        eta["wall_per_s"] = eta["wall"] / eta["done_s"] if eta["done_s"] > 0 else None
        eta["remaining_s"] = max(0.0, eta["remaining_s"] - trial.duration_s)
        eta["trial_t0"] = None
        self.progress.advance(self.task)
        r = TrialRecord.of(rec) if rec else None
        m = (r.metrics if r else None) or {}
        verdict = r.verdict.upper() if r else "?"
        colour = {"PASS": "green", "FAIL": "red", "ABORTED": "yellow"}.get(verdict, "white")
        why = str(r.verdict_detail.get("reason", "")) if r else ""
        line = (f"[{colour}]{verdict:7s}[/] {trial.name}  dist {m.get('distance_rad') or 0:.3f} rad  "
                f"|slip| {m.get('mean_abs_slip') or 0:.3f}  IAE {m.get('iae') or 0:.4f}  ({wall_s:.1f} s)")
        self.progress.console.print(line, highlight=False, soft_wrap=True)
        if verdict != "PASS" and why:
            self.progress.console.print(f"        {why}", markup=False, highlight=False, soft_wrap=True)


def register(app: typer.Typer) -> None:
    app.command("campaign")(campaign)
