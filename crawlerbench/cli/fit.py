"""`crawlerbench fit`: the wheels' magic-formula curves from logged runs (paper Section 5.2, Fig. 9)."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import typer

from ..model.params import plant_params
from ..trial.record import to_jsonable
from .common import UserError, console, err_console, guarded


def _wheels(value: str) -> tuple[int, ...]:
    choices = {"1": (1,), "2": (2,), "3": (3,), "all": (1, 2, 3)}
    if value not in choices:
        raise UserError(f"--wheel: expected 1, 2, 3 or all, found {value!r}")
    return choices[value]


def _print_fits(fits: dict) -> None:
    """Each wheel's parameters with their uncertainty and the identifiable quantities, one block per wheel."""
    for f in fits.values():
        b, c, d, e = f.params
        s = f.std
        console.print(f"[bold]wheel {f.wheel}[/] ({f.n_points} points, {f.n_runs} run(s)): R² = {f.r2:.3f}")
        console.print(f"  B {b:.4g} ± {s[0]:.2g}   C {c:.4g} ± {s[1]:.2g}   D {d:.4g} ± {s[2]:.2g}   "
                      f"E {e:.4g} ± {s[3]:.2g}")
        stiff = (f"{f.slip_stiffness:.4g} ± {f.slip_stiffness_std:.2g}" if f.stiffness_resolved
                 else f">= {f.stiffness_lower_bound:.3g} (not resolved)")
        lo, hi = f.peak_slip_range
        console.print(f"  slip stiffness B·C·D {stiff}   peak μ {f.peak_mu:.4g} ± {f.peak_mu_std:.2g}   "
                      f"{'peak' if f.peak_kind == 'interior' else 'knee (saturating)'} slip "
                      f"{f.peak_slip:.4g} ± {f.peak_slip_std:.2g} (μ within 1 % of the peak on {lo:.3g}..{hi:.3g})")


@guarded
def fit(
    run_dirs: list[str] = typer.Argument(..., help="run directories written by `crawlerbench run`"),
    wheel: str = typer.Option("all", "--wheel", help="1, 2, 3 or all"),
    out: str | None = typer.Option(None, "--out", help="write the fitted wheels: list (a profile fragment) here"),
    plot: str | None = typer.Option(None, "--plot", help="Fig. 9 plot path (default: fit.png next to --out, "
                                                         "else in the first RUN_DIR)"),
    profile: str | None = typer.Option(None, "--profile", help="profile for the clamp model (default: the runs')"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON record instead of a summary"),
) -> None:
    """Fit each wheel's magic formula (B, C, D, E) with uncertainty, R² and the identifiable quantities."""
    from ..identify.fit import fit_runs, plot_fits
    from ..identify.fragment import profile_fragment
    from ..identify.rundata import RunDataError, load_run

    wheels = _wheels(wheel)
    if out is not None and not Path(out).parent.is_dir():
        raise UserError(f"--out: expected a file in an existing directory, found no directory {Path(out).parent}")
    try:
        runs = [load_run(d, profile) for d in run_dirs]
    except RunDataError as exc:
        raise UserError(str(exc)) from None
    if wheel != "all" and not any(r.driven[wheels[0] - 1] for r in runs):
        raise UserError(f"--wheel {wheel}: expected a wheel driven in at least one run, found it undriven in all")
    fits, notes = fit_runs(runs, wheels)
    if not fits:
        raise UserError("; ".join(notes) or "no wheel could be fitted")
    out_path = Path(out) if out else None
    plot_path = Path(plot) if plot else (out_path.parent if out_path else Path(run_dirs[0])) / "fit.png"
    try:
        plot_fits(fits, str(plot_path), plant_params(runs[0].profile, runs[0].setup, runs[0].scenario).magic)
    except OSError as exc:
        raise UserError(f"--plot: cannot write {plot_path}: {exc.strerror or exc}") from None
    date = dt.date.today().isoformat()
    if out_path is not None:
        try:
            out_path.write_text(profile_fragment(fits, runs[0].profile, [str(d) for d in run_dirs], date),
                                encoding="utf-8")
        except OSError as exc:
            raise UserError(f"--out: cannot write {out_path}: {exc.strerror}") from None
    warnings = [w for r in runs for w in r.warnings] + [w for f in fits.values() for w in f.warnings]
    if as_json:
        typer.echo(json.dumps(to_jsonable({
            "runs": [str(d) for d in run_dirs], "date": date, "wheels": [f.as_dict() for f in fits.values()],
            "notes": notes, "warnings": warnings, "plot": str(plot_path), "fragment": str(out_path) if out else None,
        }), indent=2))
        return
    _print_fits(fits)
    for line in notes + warnings:
        err_console.print(f"warning: {line}", markup=False)
    console.print(f"plot: {plot_path}" + (f"   fragment: {out_path}" if out_path else ""))


def register(app: typer.Typer) -> None:
    app.command("fit")(fit)
