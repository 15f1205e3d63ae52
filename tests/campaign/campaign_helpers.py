"""Helpers of the campaign tests: the CLI in a subprocess (stdin under control), small scenario files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

CLI = [sys.executable, "-c", "from crawlerbench.cli.app import main; main()"]
SIM = ["--plant", "sim", "--fast", "--no-realtime"]


def run_cli(args: list[str], *, cwd: Path, input_text: str | None = None, close_stdin: bool = False,
            timeout_s: float = 240) -> subprocess.CompletedProcess:
    """crawlerbench ARGS in a fresh process; close_stdin runs it with file descriptor 0 closed."""
    kw: dict = {"cwd": cwd, "capture_output": True, "text": True, "timeout": timeout_s,
                "env": {**os.environ, "COLUMNS": "200"}}
    if close_stdin:
        kw["stdin"] = subprocess.DEVNULL
        kw["preexec_fn"] = lambda: os.close(0)
    elif input_text is not None:
        kw["input"] = input_text
    else:
        kw["stdin"] = subprocess.DEVNULL
    return subprocess.run([*CLI, *args], **kw)


def write_scenario(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


SHORT_SCENARIO = """\
schema_version: 1
name: {name}
surface_case: {case}
duration_s: {duration}
surface:
  schedule:
    - {{at: 0.0, xi: 1.0}}
steps:
  before:
    - id: motors
      text: "Mount motors on drivetrains {{driven}} ({{setup}})"
      mechanical: "motors: {{driven}}"
    - id: pressure
      text: "Read the clamping pressure"
      kind: value
      unit: bar
      min: 90
      max: 110
      default: 100
      mechanical: "clamping: nominal"
    - id: start
      text: "Place the crawler at {{start_angle_deg}} deg"
  after:
    - id: spin
      text: "Did a wheel spin?"
      kind: yes-no
      default: false
    - id: notes
      text: "Notes"
      kind: note
limits:
  - metric: distance_rad
    min: {min_distance}
    unit: rad
    source: "estimate: test limit"
{extra}"""


def short_scenario(tmp: Path, name: str = "short", case: str = "NOM", duration: float = 2.0,
                   min_distance: float = 0.01, extra: str = "") -> Path:
    return write_scenario(tmp / f"{name}.yaml", SHORT_SCENARIO.format(
        name=name, case=case, duration=duration, min_distance=min_distance, extra=extra))
