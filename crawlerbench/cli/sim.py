"""`crawlerbench sim`: the model-only closed loop (plant + sensors + controller, no CAN)."""

from __future__ import annotations

import json
import math
import time

import typer

from .. import __version__
from ..config import check_run, load_profile, load_scenario
from ..control.factory import CONTROLLER_NAMES, make_controller
from ..trial.metrics import metrics_of
from ..trial.simulate import simulate
from .common import UserError, check_choice, check_positive, check_setup, console, guarded


def _fmt(x: object, unit: str = "") -> str:
    return "n/a" if x is None else f"{x:.4g}{unit}"


def _print_summary(record: dict, meta: dict, wall_s: float) -> None:
    """The Section 8 metrics of one model-only run, one line each."""
    md = record["metrics"]
    console.print(f"[bold]sim[/] {record['setup']} / {record['ctrl']} / {record['scenario']}: "
                  f"{meta['duration_s']:g} s at {meta['rate_hz']:g} Hz, seed {record['seed']} ({wall_s:.2f} s wall)")
    console.print(f"  distance       {_fmt(md['distance_rad'], ' rad')}")
    console.print(f"  mean |slip|    {_fmt(md['mean_abs_slip'])}   per wheel "
                  + ", ".join(_fmt(v) for v in md["per_wheel"]["mean_abs_slip"]))
    console.print(f"  IAE            {_fmt(md['iae'], ' rad/s')}")
    console.print(f"  MEACI          {_fmt(md['meaci'], ' Nm')}")
    console.print(f"  energy / rad   {_fmt(md['energy_per_rad'], ' J/rad')}")


def _check_torque(ctrl: str, torque_nm: float | None) -> None:
    if torque_nm is not None:
        if ctrl != "open-loop":
            raise UserError(f"--torque-nm: only applies to --ctrl open-loop, found --ctrl {ctrl}")
        if not math.isfinite(torque_nm):
            raise UserError(f"--torque-nm: expected a finite number of Nm, found {torque_nm!r}")


@guarded
def sim(
    setup: str = typer.Option("3wd", "--setup", help="1wd, 2wd or 3wd"),
    ctrl: str = typer.Option("open-loop", "--ctrl", help=f"controller: {', '.join(CONTROLLER_NAMES)}"),
    scenario: str = typer.Option("nom", "--scenario", help="built-in scenario name or a YAML path"),
    profile: str | None = typer.Option(None, "--profile", help="profile YAML path (default: built-in lab-crawler)"),
    torque_nm: float | None = typer.Option(None, "--torque-nm", help="open-loop torque per driven wheel [Nm]"),
    duration_s: float | None = typer.Option(None, "--duration", help="seconds (default: the scenario's)"),
    rate_hz: float | None = typer.Option(None, "--rate", help="loop rate [Hz] (default: the profile's)"),
    seed: int = typer.Option(0, "--seed", help="sensor-noise seed"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON record instead of a summary"),
) -> None:
    """Run a controller on the crawler model in-process and print the Section 8 metrics."""
    check_setup(setup)
    check_choice(ctrl, CONTROLLER_NAMES, "--ctrl")
    check_positive(duration_s, "--duration")
    check_positive(rate_hz, "--rate")
    _check_torque(ctrl, torque_nm)
    prof = load_profile(profile)
    scen = load_scenario(scenario)
    if setup not in prof.doc.setups:
        raise UserError(f"{prof.path}: setups: expected a '{setup}' entry, found only {', '.join(prof.doc.setups)}")
    check_run(prof, scen, setup, rate_hz=rate_hz, duration_s=duration_s, torque_nm=torque_nm)
    try:
        controller = make_controller(ctrl, prof.doc, setup, scen.doc, torque_nm=torque_nm)
    except ValueError as exc:
        raise UserError(f"--ctrl: {exc}") from None
    started = time.perf_counter()
    result = simulate(prof.doc, setup, scen.doc, controller, rate_hz=rate_hz, duration_s=duration_s, seed=seed)
    wall_s = time.perf_counter() - started
    m = metrics_of(result, prof.doc.drive.torque_continuous_nm.value)
    record = {
        "software": "crawlerbench",
        "version": __version__,
        "kind": "model-only simulation",
        "setup": setup,
        "ctrl": ctrl,
        "scenario": scen.doc.name,
        "scenario_path": scen.path,
        "scenario_sha256": scen.sha256,
        "profile": prof.doc.name,
        "profile_path": prof.path,
        "profile_sha256": prof.sha256,
        "seed": seed,
        "rate_hz": result.meta["rate_hz"],
        "duration_s": result.meta["duration_s"],
        "torque_nm": torque_nm,
        "metrics": m.as_dict(row=0),
        "final": {
            "crawler_angle_rad": float(result.theta_end_rad[0]),
            "crawler_rate_rad_s": float(result.crawler_rate_rad_s[-1, 0]),
        },
        "wall_time_s": round(wall_s, 4),
    }
    if as_json:
        typer.echo(json.dumps(record, indent=2))
        return
    _print_summary(record, result.meta, wall_s)


def register(app: typer.Typer) -> None:
    app.command("sim")(sim)
