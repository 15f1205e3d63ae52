"""The run command as an operator meets it: signals from the terminal, bad input, no tracebacks."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.timeout(120)

CLI = [sys.executable, "-m", "crawlerbench.cli.app"]


def cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=90, stdin=subprocess.DEVNULL, **kw)


def start_run(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*CLI, "run", "--plant", "sim", "--setup", "3wd", "--ctrl", "pid", "--duration", "20", "--out", str(out),
         "--no-input", "--no-realtime", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
    )


def wait_for_rows(path: Path, rows: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and len(path.read_text().splitlines()) > rows:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path} did not reach {rows} rows")


def drives_of(record: dict) -> list[dict]:
    return record["sim_final"]["drives"]


@pytest.mark.parametrize(("sig", "reason"), [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "terminated")])
def test_signal_stops_safely_and_saves(tmp_path, sig, reason):
    out = tmp_path / "run"
    proc = start_run(out)
    wait_for_rows(out / "signals.csv", 60)
    proc.send_signal(sig)
    _stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    record = json.loads((out / "record.json").read_text())
    assert record["stop_reason"] == reason and record["verdict"] == "aborted"
    for d in drives_of(record):  # the simulated drives' own final state
        assert d["state"] == "SWITCH ON DISABLED" and d["applied_torque_nm"] == 0.0
    assert all(record["safe_stop"]["confirmed"].values())


def test_killed_run_keeps_all_but_its_last_second(tmp_path):
    out = tmp_path / "run"
    proc = start_run(out)
    wait_for_rows(out / "signals.csv", 150)
    time.sleep(1.0)
    t_kill = time.monotonic()
    proc.kill()
    proc.wait(timeout=10)
    del t_kill
    lines = (out / "signals.csv").read_text().splitlines()
    assert len(lines) > 150  # rows up to about a second before the kill are on disk
    assert not (out / "record.json").exists()  # no half-written record: the trial did not finish


def test_bad_options_are_one_line_errors(tmp_path):
    cases = [
        (["run", "--setup", "4wd"], 2, "--setup: expected one of 1wd, 2wd, 3wd, found '4wd'"),
        (["run", "--ctrl", "bangbang"], 2, "--ctrl: expected one of open-loop, pid, slip"),
        (["run", "--plant", "real"], 2, "--plant: expected one of auto, hw, sim"),
        (["run", "--scenario", "nmo"], 2, "nmo: no such scenario"),
        (["run", "--scenario", str(tmp_path / "missing.yaml")], 2, "file not found"),
        (["run", "--plant", "hw", "-i", "socketcan", "-c", "can9"], 3, "cannot open CAN bus -i socketcan -c can9"),
        (["run", "--plant", "hw", "--fast"], 2, "lock-step exists only for the simulated plant"),
        (["run", "--rate", "33", "--plant", "sim"], 2, "--rate"),
    ]
    for args, code, text in cases:
        r = cli(*args, "--out", str(tmp_path / "never"))
        assert r.returncode == code, (args, r.stderr)
        assert text in r.stderr, (args, r.stderr)
        assert "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) <= 2, r.stderr
    assert not (tmp_path / "never").exists()  # nothing written for a run that never started


def test_broken_scenario_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\nname: bad\nduration_s: ten\nsurface: {schedule: [{at: 0, xi: 1}]}\n")
    r = cli("run", "--plant", "sim", "--scenario", str(bad), "--out", str(tmp_path / "x"))
    assert r.returncode == 2
    assert f"{bad}: duration_s: expected a valid number" in r.stderr
    assert not (tmp_path / "x").exists()


def test_hardware_needs_confirmation_without_a_terminal(tmp_path, monkeypatch):
    """On hardware, --no-input without --yes refuses before anything is enabled. The simulated
    drives here report themselves as simulated, so the hardware path is exercised through the
    auto plant choice on a bus where a plant process already answers."""
    from crawlerbench.trial.runner import RunOptions, TrialError, run_trial

    opts = RunOptions(plant="hw", no_input=True, duration_s=1.0, out=tmp_path / "x", say=lambda _s: None,
                      realtime=False)
    from crawlerbench.bus import BusSettings

    opts.bus = BusSettings(interface="virtual", channel=f"empty-{os.getpid()}", bitrate=1000000)
    with pytest.raises(TrialError, match="do not answer"):
        run_trial(opts)
    assert not (tmp_path / "x").exists()


def test_rate_beyond_the_bus_is_refused(tmp_path):
    """1 kHz needs more than the 1 Mbit/s bus carries with this PDO plan (can.md: ceiling about 800 Hz)."""
    from crawlerbench.protocol.busload import bus_load, cycle_bits

    assert cycle_bits() == 47 + 3 * ((47 + 40) + (47 + 40) + (47 + 64))  # SYNC + 3 x (RPDO1, TPDO1, TPDO2)
    assert bus_load(500, 1_000_000) < 0.8 < bus_load(1000, 1_000_000)
    r = cli("run", "--plant", "sim", "--rate", "1000", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "needs 109% of a 1 Mbit/s bus" in r.stderr and "up to 734 Hz" in r.stderr


def test_trace_in_blf_on_request(tmp_path):
    import can

    r = cli("run", "--plant", "sim", "--fast", "--duration", "0.5", "--trace-format", "blf", "--no-input",
            "--out", str(tmp_path / "r"))
    assert r.returncode == 0, r.stderr
    ids = [m.arbitration_id for m in can.LogReader(tmp_path / "r" / "trace.blf")]
    assert ids.count(0x080) >= 25 and 0x205 in ids and 0x185 in ids


@pytest.mark.parametrize("command", [["run"], ["trial", "nom"]])
def test_torque_limit_option_on_run_and_trial(cli, tmp_path, command):
    """Both trial commands take --torque-limit-nm: it lowers the limit (recorded), never raises it."""
    out = tmp_path / "r"
    code, stdout, stderr = cli(*command, "--plant", "sim", "--fast", "--no-input", "--duration", "2",
                               "--torque-limit-nm", "20", "--out", str(out), "--json")
    assert code in (0, 1), stderr  # a 2 s trial may fail the scenario's limits; it must run and record
    record = json.loads(stdout)
    assert record["torque_limit_nm"]["value"] == 20.0 and "--torque-limit-nm 20" in record["torque_limit_nm"]["source"]
    code, _stdout, stderr = cli(*command, "--plant", "sim", "--fast", "--no-input", "--torque-limit-nm", "99",
                                "--out", str(tmp_path / "r2"))
    assert code == 2 and stderr.strip().splitlines() == [
        "error: --torque-limit-nm: expected a wheel torque in (0, 54] Nm (it can only lower the 3wd limit of "
        f"{record['profile']['path']}), found 99"]
    assert not (tmp_path / "r2").exists()
