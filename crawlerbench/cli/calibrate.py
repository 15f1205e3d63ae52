"""`crawlerbench calibrate`: fit the profile's bounded estimates to targets or logged runs."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import typer

from .common import UserError, check_choice, console, guarded

METHODS = ("lsq", "de")


def _spec(targets: str | None, runs: list[str] | None) -> tuple[tuple, str]:
    """The evaluator spec and the name the calibrated source cites."""
    from ..calibrate.targets import load_targets
    from ..identify.rundata import RunDataError

    if (targets is None) == (not runs):
        raise UserError("--targets / --runs: expected exactly one of them (a targets file or run directories)")
    if targets is not None:
        tf = load_targets(targets)
        cited = Path(targets).name if Path(targets).is_file() else f"{targets}.yaml"
        return ("targets", tf), cited
    from ..calibrate.logged import RunEvaluator

    try:
        RunEvaluator(list(runs or []))  # validates every run directory up front, one line each
    except RunDataError as exc:
        raise UserError(str(exc)) from None
    return ("runs", list(runs or [])), "logged runs " + ", ".join(Path(r).name for r in runs or [])


def _print(rep, out: Path | None) -> None:
    from rich.table import Table

    from ..calibrate.summary import parameter_rows, target_rows

    t = Table(title=f"targets (cost {rep.before.cost:.3g} -> {rep.after.cost:.3g}, residual in tolerances)")
    for col in ("target", "wanted", "before", "after", "residual", "holds"):
        t.add_column(col)
    for row in target_rows(rep):
        t.add_row(*row)
    console.print(t)
    p = Table(title=f"parameters (cond(J) = {rep.condition:.3g})")
    for col in ("parameter", "before", "after", "bounds", "sensitivity", "std", "identifiability"):
        p.add_column(col)
    for row in parameter_rows(rep):
        p.add_row(*row)
    console.print(p)
    for a, b, c in rep.correlated:
        console.print(f"correlated: {a} ~ {b} ({c:+.2f}): the targets cannot tell them apart")
    console.print(f"{rep.evaluations} model evaluations, {rep.wall_time_s:.1f} s ({rep.method}: {rep.message})")
    if out is not None:
        console.print(f"calibrated profile written to {out}")


@guarded
def calibrate(
    targets: str | None = typer.Option(None, "--targets", help="targets YAML file (or built-in name: paper)"),
    runs: list[str] | None = typer.Option(None, "--runs", help="run directory with signals.csv (repeatable)"),
    profile: str | None = typer.Option(None, "--profile", help="profile to start from (default: built-in)"),
    params: str | None = typer.Option(None, "--params", help="comma-separated parameters to fit "
                                      "(default: every estimate with bounds)"),
    out: Path | None = typer.Option(None, "--out", help="write the calibrated profile here (never overwritten "
                                    "without --force)"),
    force: bool = typer.Option(False, "--force", help="replace an existing --out file"),
    name: str | None = typer.Option(None, "--name", help="name of the calibrated profile (default: unchanged)"),
    method: str = typer.Option("lsq", "--method", help="lsq (least squares) or de (differential evolution first)"),
    max_evals: int = typer.Option(60, "--max-evals", help="budget of model evaluations"),
    workers: int = typer.Option(1, "--workers", help="processes evaluating candidate parameter sets"),
    as_json: bool = typer.Option(False, "--json", help="print JSON instead of tables"),
) -> None:
    """Fit the profile's estimated parameters (within their bounds) to facts or logged runs, report
    each target before/after and each parameter's identifiability, optionally write the result."""
    from ..calibrate.fit import fit
    from ..calibrate.parameters import select_parameters
    from ..calibrate.summary import as_dict
    from ..calibrate.write import calibrated_text, write_atomic
    from ..config import load_profile

    check_choice(method, METHODS, "--method")
    if max_evals < 2:
        raise UserError(f"--max-evals: expected an integer >= 2, found {max_evals}")
    if workers < 1:
        raise UserError(f"--workers: expected an integer >= 1, found {workers}")
    if out is not None and out.exists() and not force:
        raise UserError(f"--out: {out} exists: expected a new file (or --force to replace it)")
    prof = load_profile(profile)
    names = [n.strip() for n in params.split(",") if n.strip()] if params is not None else None
    chosen = select_parameters(prof.doc, names)
    spec, cited = _spec(targets, runs)
    rep = fit(prof.doc, chosen, spec, method=method, max_evals=max_evals, workers=workers)
    if out is not None:
        source = f"calibrated: {cited} on {dt.datetime.now(dt.UTC).date().isoformat()}"
        text = calibrated_text(Path(prof.path).read_text(encoding="utf-8"), rep.values, source, name)
        try:
            write_atomic(out, text, force=force)
        except FileExistsError:
            raise UserError(f"--out: {out} exists: expected a new file (or --force to replace it)") from None
    if as_json:
        doc = as_dict(rep)
        doc.update({"profile": prof.doc.name, "out": str(out) if out else None})
        typer.echo(json.dumps(doc, indent=2))
        return
    _print(rep, out)


def register(app: typer.Typer) -> None:
    app.command("calibrate")(calibrate)
