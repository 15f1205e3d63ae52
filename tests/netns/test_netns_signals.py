"""The signal matrix across processes (issue 12): the simulated plant in one process, `crawlerbench run
--plant hw` (or `campaign`) in another, on udp_multicast inside this tier's private namespace.

Each of SIGINT, SIGTERM, SIGHUP and SIGQUIT is sent at each phase of a trial: before the bus opens,
during bring-up, in the loop, during the safe stop, while the record is written. The master tells
where it is through CRAWLERBENCH_PHASE_LOG and waits at a hold point (CRAWLERBENCH_PHASE_HOLD, only
where no drive is live) so a short phase can be hit. Safety is judged from the plant's own status
file: every drive ended out of OPERATION ENABLED with zero torque; the record is complete and says
what happened; the exit code is 130. Last, a SIGKILLed master: the drives' own heartbeat consumers
stop them.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from netns_helpers import CLI, Master, Plant, start_master

pytestmark = [pytest.mark.netns, pytest.mark.timeout(240)]

SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT]
REASON = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated", signal.SIGHUP: "terminated",
          signal.SIGQUIT: "terminated"}
HOLD_S = 3.0  # a hold point's wait: far longer than the test needs to send its signal
CONSUMER_TIMEOUT_S = 0.3  # the profile's drive_consumer_timeout_ms
EMCY_HEARTBEAT_LOST = 0x8130


def run_args(group: str, out: Path, duration_s: float) -> list[str]:
    return ["run", "--plant", "hw", "-i", "udp_multicast", "-c", group, "--yes", "--no-input", "--no-realtime",
            "--setup", "3wd", "--ctrl", "pid", "--duration", f"{duration_s:g}", "--out", str(out)]


def drives_off(doc: dict) -> bool:
    return all(x["state"] != "OPERATION_ENABLED" and x["applied_torque_nm"] == 0.0 for x in doc["drives"])


def assert_drives_stopped(plant: Plant, after: float, disabled: bool = True) -> dict:
    """From the plant's own status: every drive out of OPERATION ENABLED, zero torque (switch-on disabled
    where the master stopped it)."""
    doc = plant.wait_status(drives_off, 10.0, "every drive off with zero torque", after=after)
    time.sleep(0.3)  # and it stays so (nothing re-enabled them after the master ended)
    doc = plant.wait_status(drives_off, 5.0, "the drives still off", after=time.time())
    if disabled:
        assert all(x["state"] == "SWITCH_ON_DISABLED" for x in doc["drives"]), doc["drives"]
    return doc


def load_record(out: Path) -> dict:
    rec = json.loads((out / "record.json").read_text())  # parseable: written whole
    for key in ("setup", "controller", "plant", "stop_reason", "stop_detail", "verdict", "interrupts", "cycles",
                "software", "profile", "loop"):
        assert key in rec, f"record.json has no {key}"
    return rec


def _wait_enabled(plant: Plant, master: Master) -> None:
    plant.wait_status(lambda doc: all(x["state"] == "OPERATION_ENABLED" for x in doc["drives"]), 60.0,
                      "drives enabled by the master")
    assert master.proc.poll() is None


# phase -> (hold points, run seconds, the phase line after which the signal goes, extra wait)
CASES = {
    "open": (f"open:{HOLD_S:g}", 1.0, "hold open", 0.0),
    "bring-up": ("", 1.0, "bring-up", 0.0),
    "loop": ("", 3.0, "loop", 0.6),
    "safe-stop": (f"safe-stop:{HOLD_S:g}", 1.0, "safe-stop", 0.0),
    "record": (f"record:{HOLD_S:g}", 1.0, "hold record", 0.0),
}


@pytest.mark.parametrize("phase", list(CASES))
@pytest.mark.parametrize("signum", SIGNALS, ids=[s.name for s in SIGNALS])
def test_signal_at_every_phase_ends_safely_with_a_record(plant, group, tmp_path, phase, signum):
    hold, duration_s, line, extra_s = CASES[phase]
    out = tmp_path / "run"
    before = plant.wait_status(lambda _doc: True, 5.0, "a fresh status", after=time.time())
    master = start_master(tmp_path, run_args(group, out, duration_s), hold=hold)
    master.wait_phase(line)
    if extra_s:
        time.sleep(extra_s)
    sent = master.signal(signum)
    rc = master.wait()
    assert rc == 130, f"exit {rc}: {master.stderr()}"
    assert not master.tracebacks(), master.stderr()
    rec = load_record(out)
    hit = rec["interrupts"][0]
    assert hit["signal"] == signum.name
    if phase == "bring-up":  # sent as bring-up began: the master may have been a few cycles further
        assert hit["phase"] in ("bring-up", "loop"), hit
    else:
        assert hit["phase"] == phase, hit
    if phase == "open":  # nothing was touched: no SYNC reached the plant, the drives kept their state
        assert rec["stop_reason"] == REASON[signum] and "no drive was touched" in rec["stop_detail"], rec
        assert rec["cycles"] == 0 and rec["verdict"] == "aborted"
        doc = assert_drives_stopped(plant, sent, disabled=False)
        assert doc["syncs"] == before.get("syncs", doc["syncs"]), "a SYNC was sent after a signal before bring-up"
        return
    if phase in ("bring-up", "loop"):
        assert rec["stop_reason"] == REASON[signum] and rec["verdict"] == "aborted", rec["stop_reason"]
    else:  # the loop had run every cycle; the signal came after it
        assert rec["stop_reason"] == "completed" and rec["cycles"] == round(duration_s * 50), rec["stop_reason"]
        assert rec["metrics"] is not None
    if rec["stop_path"][0].startswith("no drive was started"):  # the signal came before the NMT start
        # best effort: an SDO cut by the signal may leave one drive's 0x1016:01 set (it then reports the
        # master's silence itself, from switch-on disabled: nothing moves)
        assert phase == "bring-up" and rec["safe_stop"]["errors"] == {}, rec["safe_stop"]
        assert all("0x1016:01 not cleared" in p for p in rec["safe_stop"]["problems"]), rec["safe_stop"]
        assert_drives_stopped(plant, sent, disabled=False)
        return
    assert "quick stop / disable (statusword-confirmed)" in rec["stop_path"], rec["stop_path"]
    assert rec["safe_stop"]["confirmed"] and all(rec["safe_stop"]["confirmed"].values()), rec["safe_stop"]
    assert rec["safe_stop"]["errors"] == {}
    assert_drives_stopped(plant, sent)


def test_second_ctrl_c_disables_at_once(plant, group, tmp_path):
    out = tmp_path / "run"
    master = start_master(tmp_path, run_args(group, out, 5.0))
    master.wait_phase("loop")
    _wait_enabled(plant, master)
    sent = master.signal(signal.SIGINT)
    time.sleep(0.005)
    master.signal(signal.SIGINT)
    assert master.wait() == 130, master.stderr()
    rec = load_record(out)
    assert [e["signal"] for e in rec["interrupts"]] == ["SIGINT", "SIGINT"]
    assert any("emergency" in step for step in rec["stop_path"]), rec["stop_path"]
    assert_drives_stopped(plant, sent)


def test_broken_pipe_ends_cleanly(plant, group, tmp_path):
    """`crawlerbench run ... | head -1`: the reader goes away; the trial still runs, stops and is recorded."""
    out = tmp_path / "run"
    cmd = " ".join([*(f"'{c}'" for c in CLI), *run_args(group, out, 1.0)])
    res = subprocess.run(["bash", "-c", f"{cmd} 2>{tmp_path / 'err'} | head -c 1 >/dev/null; "
                          'echo "${PIPESTATUS[0]}"'], capture_output=True, text=True, timeout=180)
    err = (tmp_path / "err").read_text()
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert res.stdout.strip() == "0", (res.stdout, err)
    rec = load_record(out)
    assert rec["stop_reason"] == "completed" and all(rec["safe_stop"]["confirmed"].values())
    assert_drives_stopped(plant, time.time())


def campaign_args(group: str, out: Path) -> list[str]:
    return ["campaign", "--plant", "hw", "-i", "udp_multicast", "-c", group, "--yes", "--no-input", "--no-realtime",
            "--setups", "3wd", "--ctrls", "open-loop,pid", "--scenarios", "nom", "--duration", "1", "--out", str(out)]


@pytest.mark.parametrize(("signum", "line", "hold", "phase"), [
    (signal.SIGINT, "safe-stop", f"safe-stop:{HOLD_S:g}", "safe-stop"),
    (signal.SIGTERM, "loop", "", "loop"),
    (signal.SIGHUP, "hold record", f"record:{HOLD_S:g}", "record"),
    (signal.SIGQUIT, "hold between", f"between:{HOLD_S:g}", None),  # held: the signal lands before trial 2
], ids=["INT-safe-stop", "TERM-loop", "HUP-record", "QUIT-between"])
def test_a_signal_ends_a_campaign_after_the_safe_stop(plant, group, tmp_path, signum, line, hold, phase):
    """Seen: Ctrl-C during a trial's safe stop was dropped and the campaign enabled the drives again."""
    out = tmp_path / "camp"
    master = start_master(tmp_path, campaign_args(group, out), hold=hold)
    master.wait_phase(line)
    sent = master.signal(signum)
    rc = master.wait(180)
    assert rc == 130, f"exit {rc}: {master.stderr()}"
    assert not master.tracebacks(), master.stderr()
    assert [p for p, _t in master.phase_lines()].count("open") == 1, "a second trial was started"
    doc = json.loads((out / "campaign.json").read_text())
    assert doc["status"] == "interrupted", doc["status"]
    first, second = doc["trials"]
    assert second["status"] == "pending" and not (out / second["dir"]).exists()
    rec = load_record(out / first["dir"])
    if phase is not None:
        assert rec["interrupts"][0]["phase"] == phase and rec["interrupts"][0]["signal"] == signum.name
    assert all(rec["safe_stop"]["confirmed"].values())
    assert_drives_stopped(plant, sent)


def test_sigkill_master_the_drives_stop_themselves(plant, group, tmp_path):
    """No handler runs on SIGKILL: the drives' heartbeat consumers (0x1016, 0x6007 quick stop) stop them."""
    out = tmp_path / "run"
    master = start_master(tmp_path, run_args(group, out, 30.0))
    master.wait_phase("loop")
    plant.wait_status(lambda doc: all(x["state"] == "OPERATION_ENABLED" for x in doc["drives"])
                      and any(abs(x["applied_torque_nm"]) > 0.1 for x in doc["drives"]), 60.0, "torque flowing")
    time.sleep(1.0)
    t_kill = master.signal(signal.SIGKILL)
    assert master.wait() == -signal.SIGKILL
    doc = plant.wait_status(drives_off, 5.0, "drives stopped after the kill", after=t_kill)
    for x in doc["drives"]:
        assert x["state"] in ("QUICK_STOP_ACTIVE", "SWITCH_ON_DISABLED"), x
        assert x["error_code"] == EMCY_HEARTBEAT_LOST and x["applied_torque_nm"] == 0.0, x
        # lock-step plant: its wall-clock consumer still trips one timeout after the last heartbeat
        assert 0.0 < x["left_enabled_at"] - t_kill <= CONSUMER_TIMEOUT_S + 0.5, x
    assert not (out / "record.json").exists()
    assert (out / "signals.csv").read_text().count("\n") >= 2  # all but its last second of signals
