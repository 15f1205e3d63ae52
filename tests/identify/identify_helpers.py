"""Run directories for the identify tests, written from ``trial.simulate`` in the format of ``crawlerbench run``.

Until ``crawlerbench run`` exists in every checkout, a model-only simulation is written as the same
signals.csv columns (runtime/signals.py) and record.json keys (trial/runner.py) the run pipeline
writes: the measured channels (IMU rate with noise, encoder speeds, measured torque) as the loop logs
them, and the angle integrated from the logged rate as the loop does.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from crawlerbench.config import load_profile, load_scenario
from crawlerbench.control.factory import make_controller
from crawlerbench.model.traction import slip_ratio
from crawlerbench.runtime.signals import SIGNAL_COLUMNS
from crawlerbench.trial.simulate import simulate


def write_sim_run(out: Path, scenario: str = "accel-brake", setup: str = "3wd", profile: str | None = None,
                  seed: int = 3, noise: bool = True, duration_s: float | None = None, params=None) -> Path:
    """Simulate open-loop ``scenario`` and write RUN_DIR/record.json + signals.csv; returns ``out``."""
    prof_l = load_profile(profile)
    scen_l = load_scenario(scenario)
    prof, scen = prof_l.doc, scen_l.doc
    ctrl = make_controller("open-loop", prof, setup, scen)
    r = simulate(prof, setup, scen, ctrl, seed=seed, noise=noise, duration_s=duration_s, params=params).row(0)
    out.mkdir(parents=True, exist_ok=True)
    n = r.t_s.size
    dt = r.dt_s
    rate = r.crawler_rate_meas_rad_s[:, 0]
    theta = scen.start_angle_rad + np.concatenate([[0.0], np.cumsum(rate[1:] * dt)])  # as runtime/loop.py
    speed = r.wheel_speed_meas_rad_s[:, 0]
    rw, l2 = prof.crawler.wheel_radius_m.value, prof.crawler.member_diameter_m.value / 2
    lam = slip_ratio(rw * speed, (l2 * rate)[:, None], 1e-4)
    with (out / "signals.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SIGNAL_COLUMNS)
        for k in range(n):
            row = [k, f"{r.t_s[k]:.9g}", f"{r.reference_rad_s[k]:.9g}", f"{rate[k]:.9g}", f"{theta[k]:.9g}"]
            for i in range(3):
                row += [f"{speed[k, i]:.9g}", f"{lam[k, i]:.9g}", f"{r.torque_cmd_nm[k, 0, i]:.9g}",
                        f"{r.torque_meas_nm[k, 0, i]:.9g}", f"{float(r.supervisor_on[k, 0, i]):.9g}"]
            row.append("0")
            w.writerow(row)
    record = {
        "setup": setup, "controller": "open-loop", "scenario": scen.name, "plant": "model (test helper)",
        "rate_hz": 1.0 / dt, "duration_s": n * dt, "seed": seed,
        "profile": {"name": prof.name, "path": prof_l.path, "sha256": prof_l.sha256},
        "scenario_file": {"name": scen.name, "path": scen_l.path, "sha256": scen_l.sha256},
        "files": {"signals": "signals.csv"},
        "true_theta_end_rad": float(r.theta_end_rad[0]),
    }
    (out / "record.json").write_text(json.dumps(record, indent=2))
    return out


def cli_invoke(*args: str) -> tuple[int, str, str]:
    """The crawlerbench CLI in-process: (exit code, stdout, stderr)."""
    from typer.testing import CliRunner

    from crawlerbench.cli.app import app

    result = CliRunner().invoke(app, list(args), catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr


def real_run(out: Path, scenario: str, setup: str = "3wd", seed: int = 0) -> Path:
    """``crawlerbench run`` on the simulated plant in lock-step (the pipeline the lead ships)."""
    code, stdout, stderr = cli_invoke("run", "--plant", "sim", "--fast", "--setup", setup, "--ctrl", "open-loop",
                                      "--scenario", scenario, "--out", str(out), "--no-input", "--seed", str(seed))
    assert code == 0, f"run failed ({code}): {stdout}\n{stderr}"
    assert (out / "signals.csv").is_file() and (out / "record.json").is_file() and (out / "trace.log").is_file()
    return out


def one_line_error(stderr: str) -> str:
    """The single error line a user mistake must produce (never a traceback)."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "Traceback" not in stderr, stderr
    assert len(lines) == 1, f"expected one error line, got: {stderr!r}"
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]
