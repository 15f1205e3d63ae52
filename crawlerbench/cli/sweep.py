"""`crawlerbench sweep`: surface limits per setup + controller beside the paper's Table 6 values."""

from __future__ import annotations

import json
import time

import typer
from rich.table import Table

from ..config import SETUP_NAMES, load_profile, load_scenario
from ..control.factory import CONTROLLER_NAMES
from ..control.slip import SWITCHING_NAMES
from ..trial.sweep import SweepCriteria, default_grid, surface_limit
from .common import UserError, check_choice, check_positive, console, guarded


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
) -> None:
    """Find the lowest surface scale xi at which each setup + controller drives at the reference
    (±20 %) without slipping (see crawlerbench/trial/sweep.py for the exact criteria)."""
    setup_list = _names(setups, SETUP_NAMES, "--setups")
    ctrl_list = _names(ctrls, CONTROLLER_NAMES, "--ctrls")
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
    prof = load_profile(profile)
    scen = load_scenario(scenario)
    for s in setup_list:
        if s not in prof.doc.setups:
            raise UserError(f"{prof.path}: setups: expected a '{s}' entry, found only {', '.join(prof.doc.setups)}")
    grid = default_grid(xi_min, xi_max, xi_step)
    crit = SweepCriteria(settle_s=settle_s)
    rows = []
    started = time.perf_counter()
    for s in setup_list:
        for c in ctrl_list:
            t0 = time.perf_counter()
            r = surface_limit(prof.doc, s, c, scen.doc, grid, duration_s=duration_s, criteria=crit, seed=seed,
                              switching=switching, repeats=repeats)
            rows.append({
                "setup": s,
                "ctrl": c,
                "switching": (switching or prof.doc.controllers.slip.switching) if c == "slip" else None,
                "limit_xi": r.limit_xi,
                "paper_xi": r.paper_xi,
                "passed_xi": [float(x) for x, ok in zip(r.xi, r.passed, strict=True) if ok],
                "wall_time_s": round(time.perf_counter() - t0, 3),
            })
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
    table = Table(title=f"surface limits on {scen.doc.name} (grid {xi_min:g}..{xi_max:g} step {xi_step:g}, "
                        f"{repeats} noise realisations each)")
    for col in ("setup", "ctrl", "lowest xi", "paper (Table 6)"):
        table.add_column(col)
    for row in rows:
        name = row["ctrl"] if row["switching"] is None else f"slip ({row['switching']})"
        lim = "none in grid" if row["limit_xi"] is None else f"{row['limit_xi']:.2f}"
        paper = "-" if row["paper_xi"] is None else f"{row['paper_xi']:.2f}"
        table.add_row(str(row["setup"]), str(name), lim, paper)
    console.print(table)
    console.print(f"({wall_s:.1f} s wall; drives = 1 s average rate within ±20 % of {scen.doc.reference_rad_s:g} "
                  f"rad/s after {settle_s:g} s; no slipping = 1 s average true slip <= {crit.slip_limit:g})")


def register(app: typer.Typer) -> None:
    app.command("sweep")(sweep)
