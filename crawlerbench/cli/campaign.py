"""`crawlerbench campaign`: the paper's test matrix as scripted trials, resumable, with a summary."""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, Task, TextColumn, TimeElapsedColumn
from rich.prompt import Prompt
from rich.text import Text

from ..campaign.plan import CAMPAIGN_FILE, TRIALS_DIR, CampaignError, PlannedTrial
from ..campaign.run import CampaignHooks, CampaignOptions, check_resume_matrix, prepare, run_campaign, trial_state
from ..config import SETUP_NAMES, load_profile
from ..control.factory import CONTROLLER_NAMES
from ..report.markdown import summary_markdown
from ..trial.record import read_record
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
) -> None:
    """Run the Table 7 matrix in the paper's order; writes one folder per trial, campaign.json, summary.md."""
    setup_list = split_names(setups, SETUP_NAMES, "--setups") if setups is not None else None
    ctrl_list = split_names(ctrls, CONTROLLER_NAMES, "--ctrls") if ctrls is not None else None
    scenario_list = split_names(scenarios, None, "--scenarios") if scenarios is not None else None
    if plant is not None:
        check_choice(plant, PLANTS, "--plant")
    if repeat is not None and repeat < 1:
        raise UserError(f"--repeat: expected a whole number >= 1, found {repeat}")
    cfile = out / CAMPAIGN_FILE
    if resume and cfile.is_file():
        # the plan is the campaign's: options that would change it are refused, the rest are taken from it
        try:
            doc = read_record(cfile)
        except ValueError as exc:
            raise UserError(f"{cfile}: not valid JSON: {exc}") from None
        given = {"setups": setup_list, "ctrls": ctrl_list, "scenarios": scenario_list, "repeat": repeat,
                 "seed": seed, "duration_s": duration}
        try:
            check_resume_matrix(doc, given)
        except CampaignError as exc:
            raise UserError(str(exc), exc.exit_code) from None
        m = doc.get("matrix", {})
        setup_list, ctrl_list, scenario_list = m["setups"], m["ctrls"], m["scenarios"]
        repeat, seed, duration = m["repeat"], m["seed"], m["duration_s"]
        plant = plant if plant is not None else doc.get("plant", "auto")
        fast = fast if fast is not None else bool(doc.get("fast", False))
        profile = profile if profile is not None else doc.get("profile")
    setup_list = setup_list or list(DEFAULT_SETUPS)
    ctrl_list = ctrl_list or list(DEFAULT_CTRLS)
    scenario_list = scenario_list or list(DEFAULT_SCENARIOS)
    repeat = repeat or 1
    seed = seed or 0
    plant = plant or "auto"
    fast = bool(fast)
    prof = load_profile(profile).doc
    settings = bus_settings(interface, channel, bitrate, prof)

    eta: dict = {"wall_per_s": None, "remaining_s": 0.0, "trial_t0": None, "done_s": 0.0, "wall": 0.0}
    progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                        EtaColumn(eta), console=console, transient=False)
    task = progress.add_task("campaign", total=1)
    live = {"on": False}

    def pause() -> None:
        if live["on"]:
            progress.stop()
            live["on"] = False

    def resume_live() -> None:
        if not live["on"] and console.is_terminal:
            progress.start()
            live["on"] = True

    def say(text: str) -> None:
        progress.console.print(text, markup=False, highlight=False, soft_wrap=True)

    runner = StepRunner(no_input=no_input, prompter=None if no_input else Prompter(console), say=say,
                        pause=pause, resume=resume_live)

    def confirm(question: str) -> bool:
        pause()
        try:
            return typer.confirm(question, default=False)
        finally:
            resume_live()

    def decide(why: str, trial: PlannedTrial) -> str:
        pause()
        try:
            console.print(f"\n[bold red]SAFETY STOP[/] in {trial.name}: {why}")
            console.print("Check the crawler and the drives before going on.")
            answer = Prompt.ask("[r]etry this trial, [c]ontinue with the next, [s]top the campaign",
                                choices=["r", "c", "s"], console=console)
            return {"r": "retry", "c": "continue"}.get(answer, "stop")
        finally:
            resume_live()

    planned: dict = {}

    def started(trial: PlannedTrial, n: int, total: int) -> None:
        if not planned:
            planned["total"] = total
            progress.update(task, total=total, completed=n - 1)
        eta["trial_t0"] = time.monotonic()
        progress.console.print(f"[bold]── trial {n}/{total}: {trial.name}[/]", highlight=False, soft_wrap=True)
        progress.update(task, description=f"[{n}/{total}] {trial.setup} · {trial.ctrl} · {trial.scenario_name}")
        resume_live()

    def finished(trial: PlannedTrial, rec: dict | None, wall_s: float) -> None:
        eta["done_s"] += trial.duration_s
        eta["wall"] += wall_s
        eta["wall_per_s"] = eta["wall"] / eta["done_s"] if eta["done_s"] > 0 else None
        eta["remaining_s"] = max(0.0, eta["remaining_s"] - trial.duration_s)
        eta["trial_t0"] = None
        progress.advance(task)
        r = rec or {}
        m = r.get("metrics") or {}
        verdict = str(r.get("verdict", "?")).upper()
        colour = {"PASS": "green", "FAIL": "red", "ABORTED": "yellow"}.get(verdict, "white")
        why = (r.get("verdict_detail") or {}).get("reason", "")
        line = (f"[{colour}]{verdict:7s}[/] {trial.name}  dist {m.get('distance_rad') or 0:.3f} rad  "
                f"|slip| {m.get('mean_abs_slip') or 0:.3f}  IAE {m.get('iae') or 0:.4f}  ({wall_s:.1f} s)")
        progress.console.print(line, highlight=False, soft_wrap=True)
        if verdict != "PASS" and why:
            progress.console.print(f"        {why}", markup=False, highlight=False, soft_wrap=True)

    opts = CampaignOptions(
        setups=setup_list, ctrls=ctrl_list, scenarios=scenario_list, out=out, repeat=repeat, resume=resume,
        no_input=no_input, yes=yes, fast=fast, plant=plant, bus=settings, profile=profile, seed=seed,
        duration_s=duration, realtime=realtime, plots=plots, operator=operator, station=station,
    )
    hooks = CampaignHooks(steps=runner, say=say, confirm=None if no_input else confirm,
                          decide=None if no_input else decide, trial_started=started, trial_finished=finished)
    try:
        # the ETA needs the remaining scenario seconds: plan first (prepare validates, writes nothing)
        _doc, plan = prepare(opts)
        eta["remaining_s"] = sum(p.duration_s for p in plan
                                 if trial_state(out / TRIALS_DIR / p.name)[0] != "finished")
        result = run_campaign(opts, hooks)
    except CampaignError as exc:
        raise UserError(str(exc), exc.exit_code) from None
    finally:
        pause()
    (out / "summary.md").write_text(summary_markdown(result.summary), encoding="utf-8")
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
    raise typer.Exit(result.exit_code)


def register(app: typer.Typer) -> None:
    app.command("campaign")(campaign)
