"""An interrupted campaign loses nothing: SIGKILL mid-trial, then --resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

from campaign_helpers import CLI, SIM, run_cli


def _wait_mid_trial(out: Path, proc: subprocess.Popen, name_prefix: str, timeout_s: float = 120) -> Path:
    """The trial folder once its signals.csv has data rows and it has no record.json yet."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the campaign ended before it could be killed"
        for d in (out / "trials").glob(f"{name_prefix}*"):
            sig = d / "signals.csv"
            if sig.is_file() and not (d / "record.json").exists() and sig.read_text().count("\n") > 20:
                return d
        time.sleep(0.02)
    raise AssertionError("no trial reached mid-run in time")


def test_resume_after_sigkill_mid_trial(tmp_path):
    out = tmp_path / "camp"
    # 40 s in lock-step (~2-3 s of wall time): the record is written before the plots, so the window in which
    # a trial has signals but no record is the loop alone; long enough to be caught on a loaded machine
    args = ["campaign", "--setups", "3wd", "--ctrls", "pid,slip", "--scenarios", "nom", "--duration", "40",
            "--out", str(out), "--no-input", *SIM, "--workers", "1"]  # one trial at a time: "02-" runs after "01-"
    proc = subprocess.Popen([*CLI, *args], cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        victim = _wait_mid_trial(out, proc, "02-")
        first_record = (out / "trials" / "01-nom-3wd-pid" / "record.json").read_bytes()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (victim / "record.json").exists()
    rows_before = (victim / "signals.csv").read_text().count("\n")

    res = run_cli(["campaign", "--resume", "--out", str(out), "--no-input", *SIM], cwd=tmp_path, close_stdin=True)
    assert "Traceback" not in res.stderr + res.stdout, res.stderr
    assert res.returncode in (0, 1), res.stdout + res.stderr
    assert "killed mid-trial" in res.stdout
    doc = json.loads((out / "campaign.json").read_text())
    assert doc["status"] == "complete" and doc["matrix"]["duration_s"] == 40
    for t in doc["trials"]:
        assert (out / t["dir"] / "record.json").is_file(), t["name"]
    # the finished trial was skipped, not re-run
    assert (out / "trials" / "01-nom-3wd-pid" / "record.json").read_bytes() == first_record
    # the killed trial's data is kept aside, untouched
    aside = out / "trials" / f"{victim.name}.interrupted-1"
    assert aside.is_dir() and not (aside / "record.json").exists()
    assert (aside / "signals.csv").read_text().count("\n") >= rows_before
    assert doc["trials"][1]["set_aside"] == [f"trials/{aside.name}"]
    # the summary is rebuilt from the records on disk: one trial per cell, the interrupted one not counted
    cells = doc["summary"]["cells"]
    assert sorted((c["ctrl"], c["n"] + c["aborted"]) for c in cells) == [("pid", 1), ("slip", 1)]

    # resuming a complete campaign runs nothing; changing its matrix is refused in one line
    again = run_cli(["campaign", "--resume", "--out", str(out), "--no-input", *SIM], cwd=tmp_path, close_stdin=True)
    assert "0 trial(s) run, 2 already finished" in again.stdout, again.stdout
    bad = run_cli(["campaign", "--resume", "--out", str(out), "--repeat", "3", "--no-input", *SIM],
                  cwd=tmp_path, close_stdin=True)
    assert bad.returncode == 2 and "--repeat" in bad.stderr and "Traceback" not in bad.stderr
    fresh = run_cli(["campaign", "--out", str(out), "--no-input", *SIM], cwd=tmp_path, close_stdin=True)
    assert fresh.returncode == 2 and "--resume" in fresh.stderr


def test_ctrl_c_mid_trial_stops_safely_and_resume_runs_it_again(tmp_path):
    out = tmp_path / "camp"
    args = ["campaign", "--setups", "3wd", "--ctrls", "pid", "--scenarios", "nom", "--duration", "30",
            "--out", str(out), "--no-input", *SIM, "--workers", "1"]  # one trial at a time: "02-" runs after "01-"
    proc = subprocess.Popen([*CLI, *args], cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        victim = _wait_mid_trial(out, proc, "01-")
        os.kill(proc.pid, signal.SIGINT)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, text
    assert "Traceback" not in text and "--resume" in text
    rec = json.loads((victim / "record.json").read_text())
    assert rec["stop_reason"] == "interrupted" and rec["verdict"] == "aborted"
    assert all(rec["safe_stop"]["confirmed"].values()), rec["safe_stop"]
    assert json.loads((out / "campaign.json").read_text())["status"] == "interrupted"
    res = run_cli(["campaign", "--resume", "--out", str(out), "--no-input", *SIM], cwd=tmp_path, close_stdin=True)
    assert res.returncode in (0, 1), res.stdout + res.stderr
    aside = out / "trials" / f"{victim.name}.interrupted-1"
    assert json.loads((aside / "record.json").read_text())["stop_reason"] == "interrupted"
    assert json.loads((victim / "record.json").read_text())["stop_reason"] in ("completed", "fault")
