"""`crawlerbench sweep`: surface limits per setup + controller beside the paper's Table 6 values."""

from __future__ import annotations

import json
import time

import typer
from rich.table import Table

from ..config import SETUP_NAMES, Scenario, load_profile, load_scenario
from ..control.factory import CONTROLLER_NAMES
from ..control.slip import SWITCHING_NAMES
from ..trial.executor import DaskMissing, run_all
from ..trial.sweep import SweepCriteria, SweepTask, default_grid, run_task
from .common import UserError, check_choice, check_positive, console, guarded
from .progress import progress_bar


def _names(value: str, choices: tuple[str, ...], option: str) -> list[str]:
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise UserError(f"{option}: expected a comma-separated list of {', '.join(choices)}, found {value!r}")
    for n in names:
        check_choice(n, choices, option)
    return list(dict.fromkeys(names))


@guarded
def sweep(
    setups: str = typer.Option("2wd,3wd", "--setups", help="comma-separated setups"),
    ctrls: str = typer.Option("pid,slip", "--ctrls", help=f"comma-separated: {', '.join(CONTROLLER_NAMES)}"),
    scenario: str = typer.Option("nom", "--scenario", help="built-in scenario name or a YAML path (xi multiplies it)"),
    profile: str | None = typer.Option(None, "--profile", help="profile YAML path (default: built-in lab-crawler)"),
    switching: str | None = typer.Option(None, "--switching", help="slip law switching: sign or boundary "
                                         "(default: the profile's slip.switching)"),
    xi_min: float = typer.Option(0.30, "--xi-min", help="lowest surface scale of the grid"),
    xi_max: float = typer.Option(1.60, "--xi-max", help="highest surface scale of the grid"),
    xi_step: float = typer.Option(0.02, "--xi-step", help="grid step"),
    duration_s: float = typer.Option(10.0, "--duration", help="seconds per trial"),
    settle_s: float = typer.Option(5.0, "--settle", help="start transient excluded from the verdict [s]"),
    repeats: int = typer.Option(3, "--repeats", help="noise realisations per xi (majority decides)"),
    seed: int = typer.Option(0, "--seed", help="sensor-noise seed"),
    as_json: bool = typer.Option(False, "--json", help="print JSON instead of a table"),
    workers: int = typer.Option(0, "--workers", help="processes, one setup + controller each (0: all cores); "
                                "results do not depend on it"),
    dask: str | None = typer.Option(None, "--dask", help="run on the Dask scheduler at this address "
                                    "(tcp://host:8786) instead; needs crawlerbench[cluster]"),
) -> None:
    """Find the lowest surface scale xi at which each setup + controller drives at the reference
    (±20 %) without slipping (see crawlerbench/trial/sweep.py for the exact criteria)."""
    setup_list = _names(setups, SETUP_NAMES, "--setups")
    ctrl_list = _names(ctrls, CONTROLLER_NAMES, "--ctrls")
    _check_numbers(switching, xi_min, xi_max, xi_step, duration_s, settle_s, repeats, workers)
    prof = load_profile(profile)
    scen = load_scenario(scenario)
    for s in setup_list:
        if s not in prof.doc.setups:
            raise UserError(f"{prof.path}: setups: expected a '{s}' entry, found only {', '.join(prof.doc.setups)}")
    crit = SweepCriteria(settle_s=settle_s)
    xi = tuple(float(x) for x in default_grid(xi_min, xi_max, xi_step))
    tasks = [SweepTask(prof.doc.model_dump(), s, c, scen.doc, xi, duration_s, crit, seed, switching, repeats)
             for s in setup_list for c in ctrl_list]
    started = time.perf_counter()
    with progress_bar(len(tasks), "sweep", enabled=not as_json) as advance:
        try:
            results = run_all(run_task, tasks, workers=workers, dask_address=dask, on_done=advance)
        except DaskMissing as exc:
            raise UserError(str(exc)) from None
    rows = [{
        "setup": t.setup,
        "ctrl": t.controller,
        "switching": (switching or prof.doc.controllers.slip.switching) if t.controller == "slip" else None,
        "limit_xi": r.limit_xi,
        "paper_xi": r.paper_xi,
        "passed_xi": [float(x) for x, ok in zip(r.xi, r.passed, strict=True) if ok],
        "wall_time_s": round(wall, 3),
    } for t, (r, wall) in zip(tasks, results, strict=True)]
    wall_s = time.perf_counter() - started
    if as_json:
        typer.echo(json.dumps({
            "scenario": scen.doc.name, "profile": prof.doc.name, "profile_sha256": prof.sha256,
            "grid": {"min": xi_min, "max": xi_max, "step": xi_step}, "duration_s": duration_s,
            "criteria": {"tolerance": crit.tolerance, "settle_s": crit.settle_s, "slip_limit": crit.slip_limit,
                         "average_samples": crit.average_samples, "repeats": repeats},
            "seed": seed, "results": rows, "wall_time_s": round(wall_s, 3),
        }, indent=2))
        return
    _print_table(rows, scen.doc, (xi_min, xi_max, xi_step), repeats, wall_s, crit)


def _check_numbers(switching: str | None, xi_min: float, xi_max: float, xi_step: float, duration_s: float,
                   settle_s: float, repeats: int, workers: int) -> None:
    if switching is not None:
        check_choice(switching, SWITCHING_NAMES, "--switching")
    for v, opt in ((xi_min, "--xi-min"), (xi_max, "--xi-max"), (xi_step, "--xi-step"), (duration_s, "--duration"),
                   (settle_s, "--settle")):
        check_positive(v, opt)
    if xi_max < xi_min:
        raise UserError(f"--xi-max: expected a value >= --xi-min ({xi_min:g}), found {xi_max:g}")
    if settle_s >= duration_s:
        raise UserError(f"--settle: expected less than --duration ({duration_s:g} s), found {settle_s:g}")
    if repeats < 1:
        raise UserError(f"--repeats: expected an integer >= 1, found {repeats}")
    if workers < 0:
        raise UserError(f"--workers: expected an integer >= 0 (0: all cores), found {workers}")


def _print_table(rows: list[dict], scen: Scenario, grid: tuple[float, float, float], repeats: int, wall_s: float,
                 crit: SweepCriteria) -> None:
    xi_min, xi_max, xi_step = grid
    table = Table(title=f"surface limits on {scen.name} (grid {xi_min:g}..{xi_max:g} step {xi_step:g}, "
                        f"{repeats} noise realisations each)")
    for col in ("setup", "ctrl", "lowest xi", "paper (Table 6)"):
        table.add_column(col)
    for row in rows:
        name = row["ctrl"] if row["switching"] is None else f"slip ({row['switching']})"
        lim = "none in grid" if row["limit_xi"] is None else f"{row['limit_xi']:.2f}"
        paper = "-" if row["paper_xi"] is None else f"{row['paper_xi']:.2f}"
        table.add_row(str(row["setup"]), str(name), lim, paper)
    console.print(table)
    console.print(f"({wall_s:.1f} s wall; drives = 1 s average rate within ±20 % of {scen.reference_rad_s:g} "
                  f"rad/s after {crit.settle_s:g} s; no slipping = 1 s average true slip <= {crit.slip_limit:g})")


def register(app: typer.Typer) -> None:
    app.command("sweep")(sweep)
