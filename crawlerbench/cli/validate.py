"""`crawlerbench validate`: replay a run's torques into the model and compare (paper Section 5.3, Fig. 10)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from ..config import load_profile
from ..trial.record import to_jsonable
from .common import EXIT_FAIL, UserError, check_choice, console, err_console, guarded


@guarded
def validate(
    run_dir: str = typer.Argument(..., help="run directory written by `crawlerbench run`"),
    profile: str | None = typer.Option(None, "--profile", help="profile of the model (default: the run's)"),
    torque: str = typer.Option("meas", "--torque", help="meas (measured, as the paper) or cmd (commanded)"),
    plot: str | None = typer.Option(None, "--plot", help="Fig. 10 plot path (default: RUN_DIR/validate.png)"),
    max_final_error_pct: float | None = typer.Option(
        None, "--max-final-error", help="exit 1 when |final-position error| exceeds this many percent"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON record instead of a summary"),
) -> None:
    """Compare the model's crawler rate and angle with the log under the logged torques."""
    from ..identify.rundata import RunDataError, load_run
    from ..identify.validate import plot_validation, validate_run

    check_choice(torque, ("meas", "cmd"), "--torque")
    if max_final_error_pct is not None and not (math.isfinite(max_final_error_pct) and max_final_error_pct >= 0):
        raise UserError(f"--max-final-error: expected a percentage >= 0, found {max_final_error_pct!r}")
    try:
        run = load_run(run_dir)
    except RunDataError as exc:
        raise UserError(str(exc)) from None
    prof = load_profile(profile).doc if profile else None
    if prof is not None and run.setup not in prof.setups:
        raise UserError(f"--profile {profile}: setups: expected a '{run.setup}' entry (the run's setup)")
    v = validate_run(run, prof, torque=torque)  # type: ignore[arg-type]
    plot_path = Path(plot) if plot else Path(run_dir) / "validate.png"
    try:
        plot_validation(v, str(plot_path))
    except OSError as exc:
        raise UserError(f"--plot: cannot write {plot_path}: {exc.strerror or exc}") from None
    failed = (max_final_error_pct is not None and (not math.isfinite(v.final_position_error_pct)
                                                   or abs(v.final_position_error_pct) > max_final_error_pct))
    if as_json:
        typer.echo(json.dumps(to_jsonable({"run": run_dir, **v.as_dict(), "plot": str(plot_path),
                                           "verdict": "fail" if failed else "pass"}), indent=2))
    else:
        console.print(f"[bold]validate[/] {run_dir} with profile {v.profile_name} (J_c {v.crawler_inertia_kgm2:g} "
                      f"kg·m², torque {v.torque_source})")
        console.print(f"  RMS rate error    {v.rms_rate_error_rad_s:.4g} rad/s "
                      f"(log noise floor {v.rate_noise_floor_rad_s:.2g} rad/s; against the smoothed log "
                      f"{v.rms_rate_error_smoothed_rad_s:.3g} rad/s)")
        console.print(f"  RMS angle error   {v.rms_angle_error_rad:.4g} rad")
        console.print(f"  final position    {v.final_position_error_pct:.3g} % of the logged "
                      f"{v.distance_log_rad:.4g} rad")
        for w in run.warnings + v.warnings:
            err_console.print(f"warning: {w}", markup=False)
        console.print(f"plot: {plot_path}")
    if failed:
        raise typer.Exit(EXIT_FAIL)


def register(app: typer.Typer) -> None:
    app.command("validate")(validate)
