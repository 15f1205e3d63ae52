"""Signals at every phase of a trial, in this process (issue 12): INT, TERM, HUP and QUIT each end in
the safe stop where the drives were touched, a complete record, and exit 130; a second signal disables
at once. The cross-process proof (plant in another process, udp_multicast) is tests/netns.

Signals are real: the test sends them to its own process with os.kill at a chosen point (a phase's
entry, mid bring-up, mid loop); Python runs the handler in the main thread right after. Before issue 12
SIGTERM during bring-up and SIGHUP / SIGQUIT anywhere killed the process (here: the test runner).
"""

from __future__ import annotations

import json
import os
import signal

import pytest
from run_helpers import assert_stopped_safely, run_sim

from crawlerbench.devices.bench import Bench
from crawlerbench.runtime.interrupts import InterruptGuard, interrupt_guard

pytestmark = pytest.mark.timeout(120)

SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT]
IDS = [s.name for s in SIGNALS]
REASON = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated", signal.SIGHUP: "terminated",
          signal.SIGQUIT: "terminated"}


def _kill_on_entry(monkeypatch, phase: str, signum: int, times: int = 1) -> None:
    """Send ``signum`` to this process as the trial enters ``phase`` (once)."""
    real = InterruptGuard.enter
    fired: list[str] = []

    def enter(self, p: str) -> None:
        real(self, p)
        if p == phase and not fired:
            fired.append(p)
            for _ in range(times):
                os.kill(os.getpid(), signum)

    monkeypatch.setattr(InterruptGuard, "enter", enter)


def _kill_mid_bring_up(monkeypatch, signum: int) -> None:
    """Send ``signum`` once the drives are NMT-started and are being enabled (the first readiness check)."""
    real = Bench._bring_up_pending
    fired: list[bool] = []

    def pending(self, m):
        if not fired:
            fired.append(True)
            assert self.started
            os.kill(os.getpid(), signum)
        return real(self, m)

    monkeypatch.setattr(Bench, "_bring_up_pending", pending)


class SignalAt:
    """A controller wrapper that sends signals to this process at t_at (mid loop)."""

    def __init__(self, inner, signums: list[int], t_at: float = 0.3):
        self.inner, self.signums, self.t_at, self.sent = inner, signums, t_at, False
        self.name = inner.name

    def reset(self, batch: int = 1) -> None:
        self.inner.reset(batch)

    def update(self, m, dt_s):
        if m.t_s >= self.t_at and not self.sent:
            self.sent = True
            for s in self.signums:
                os.kill(os.getpid(), s)
        return self.inner.update(m, dt_s)


def _record(result) -> dict:
    rec = json.loads((result.out_dir / "record.json").read_text())
    assert rec["interrupts"], "the record names the signal"
    return rec


@pytest.mark.parametrize("signum", SIGNALS, ids=IDS)
def test_signal_while_validating_leaves_nothing(tmp_path, monkeypatch, signum):
    _kill_on_entry(monkeypatch, "validate", signum)
    with pytest.raises(KeyboardInterrupt):
        run_sim(tmp_path)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("signum", SIGNALS, ids=IDS)
def test_signal_before_the_bus_opens_is_recorded(tmp_path, monkeypatch, signum):
    plants: list = []
    _kill_on_entry(monkeypatch, "open", signum)
    opts_plant = plants.append
    from crawlerbench.trial.runner import RunOptions, run_trial

    result = run_trial(RunOptions(plant="sim", fast=True, duration_s=1.0, out=tmp_path / "run", no_input=True,
                                  realtime=False, plots=False, on_plant=opts_plant, say=lambda _s: None))
    rec = _record(result)
    assert result.exit_code == 130
    assert rec["stop_reason"] == REASON[signum] and "no drive was touched" in rec["stop_detail"]
    assert rec["interrupts"][0] == {"signal": signum.name, "phase": "open", "t_s": rec["interrupts"][0]["t_s"]}
    assert rec["verdict"] == "aborted" and rec["cycles"] == 0
    assert plants == []  # the plant was never made: nothing was opened


@pytest.mark.parametrize("signum", SIGNALS, ids=IDS)
def test_signal_during_bring_up_stops_the_started_drives(tmp_path, monkeypatch, signum):
    """Seen: SIGTERM during bring-up killed the process with no safe stop and no record."""
    _kill_mid_bring_up(monkeypatch, signum)
    result, plant = run_sim(tmp_path, duration_s=1.0)
    rec = _record(result)
    assert result.exit_code == 130 and rec["stop_reason"] == REASON[signum]
    assert rec["stop_detail"] == f"{signum.name} during bring-up"
    assert rec["interrupts"][0]["phase"] == "bring-up"
    assert "quick stop / disable (statusword-confirmed)" in rec["stop_path"]
    assert all(rec["safe_stop"]["confirmed"].values())
    for node, drive in plant.drives.items():
        assert drive.applied_torque_nm == 0.0 and drive.cia.state.name == "SWITCH_ON_DISABLED", node


@pytest.mark.parametrize("signum", SIGNALS, ids=IDS)
def test_signal_in_the_loop_stops_at_the_next_cycle(tmp_path, signum):
    result, plant = run_sim(tmp_path, duration_s=2.0, wrapper=lambda c: SignalAt(c, [signum]))
    rec = _record(result)
    assert result.exit_code == 130 and rec["stop_reason"] == REASON[signum] and rec["stop_detail"] == signum.name
    assert 10 <= rec["cycles"] < 100 and rec["interrupts"][0]["phase"] == "loop"
    assert rec["verdict"] == "aborted"
    assert_stopped_safely(result, plant)


@pytest.mark.parametrize("signum", SIGNALS, ids=IDS)
def test_signal_during_the_safe_stop_lets_it_finish(tmp_path, monkeypatch, signum):
    _kill_on_entry(monkeypatch, "safe-stop", signum)
    result, plant = run_sim(tmp_path, duration_s=1.0)
    rec = _record(result)
    assert result.exit_code == 130 and rec["interrupts"][0]["phase"] == "safe-stop"
    assert rec["stop_reason"] == "completed" and rec["cycles"] == 50  # every cycle ran before it came
    assert all(rec["safe_stop"]["confirmed"].values()) and "emergency" not in " ".join(rec["stop_path"])
    assert_stopped_safely(result, plant)


@pytest.mark.parametrize("signum", SIGNALS, ids=IDS)
def test_signal_after_the_last_cycle_keeps_the_whole_record(tmp_path, monkeypatch, signum):
    """Seen: Ctrl-C just after the last cycle (metrics, plots) exited 130 with no record of a trial whose
    cycles all ran."""
    _kill_on_entry(monkeypatch, "record", signum)
    result, plant = run_sim(tmp_path, duration_s=1.0, plots=True)
    rec = _record(result)
    assert result.exit_code == 130 and rec["interrupts"][0]["phase"] == "record"
    assert rec["stop_reason"] == "completed" and rec["cycles"] == 50 and rec["metrics"] is not None
    assert rec["files"]["plots_skipped"] == "interrupted" and not list(result.out_dir.glob("*.png"))
    assert_stopped_safely(result, plant)


def test_signal_while_plotting_skips_the_plots_not_the_record(tmp_path, monkeypatch):
    _kill_on_entry(monkeypatch, "plots", signal.SIGTERM)
    result, _plant = run_sim(tmp_path, duration_s=1.0, plots=True)
    rec = _record(result)
    assert result.exit_code == 130 and rec["interrupts"][0]["phase"] == "plots"
    assert rec["files"]["plots_skipped"] == "interrupted" and rec["metrics"] is not None


@pytest.mark.parametrize("signums", [[signal.SIGINT, signal.SIGINT], [signal.SIGTERM, signal.SIGINT]],
                         ids=["INT-INT", "TERM-INT"])
def test_second_signal_in_the_loop_disables_at_once(tmp_path, signums):
    result, plant = run_sim(tmp_path, duration_s=2.0, wrapper=lambda c: SignalAt(c, signums))
    rec = _record(result)
    assert result.exit_code == 130 and len(rec["interrupts"]) == 2
    assert any("emergency" in step for step in rec["stop_path"])
    assert rec["safe_stop"]["problems"] == ["emergency stop: unconfirmed"]
    for node, drive in plant.drives.items():
        assert drive.applied_torque_nm == 0.0 and drive.cia.state.name == "SWITCH_ON_DISABLED", node


def test_second_signal_during_the_safe_stop_disables_at_once(tmp_path, monkeypatch):
    calls: list[str] = []
    real_safe, real_emergency = Bench.safe_stop, Bench.emergency_stop

    def slow_safe_stop(self, timeout_s=1.0):
        calls.append("safe_stop")
        os.kill(os.getpid(), signal.SIGINT)  # the operator's second press, while the orderly stop runs
        return real_safe(self, timeout_s)

    def spy_emergency(self):
        calls.append("emergency")
        real_emergency(self)

    monkeypatch.setattr(Bench, "safe_stop", slow_safe_stop)
    monkeypatch.setattr(Bench, "emergency_stop", spy_emergency)
    result, plant = run_sim(tmp_path, duration_s=2.0, wrapper=lambda c: SignalAt(c, [signal.SIGINT]))
    rec = _record(result)
    assert calls == ["safe_stop", "emergency"] and result.exit_code == 130
    assert [e["phase"] for e in rec["interrupts"]] == ["loop", "safe-stop"]
    for drive in plant.drives.values():
        assert drive.applied_torque_nm == 0.0 and drive.cia.state.name == "SWITCH_ON_DISABLED"


def test_a_run_of_no_cycle_is_refused_never_passed(tmp_path):
    from crawlerbench.trial.runner import TrialError

    with pytest.raises(TrialError, match="at least one loop period"):
        run_sim(tmp_path, duration_s=0.001)
    assert not (tmp_path / "run").exists()


def test_a_record_of_no_cycle_is_aborted_never_a_pass():
    """A run of 0 cycles passed (no limit could fail on nothing measured)."""
    from crawlerbench.config import load_scenario
    from crawlerbench.trial.runner import _verdict

    scenario = load_scenario("nom").doc
    record = {"setup": "3wd", "controller": "pid", "stop_reason": "completed", "cycles": 0,
              "duration_s": scenario.duration_s, "metrics": None}
    verdict, detail = _verdict(record, scenario)
    assert verdict == "aborted" and "no control cycle ran" in detail["reason"]


def test_the_guard_is_shared_and_restores_the_handlers():
    before = {s: signal.getsignal(s) for s in SIGNALS}
    with interrupt_guard() as outer, interrupt_guard() as inner:
        assert inner is outer and signal.getsignal(signal.SIGHUP) == outer.handle
    assert {s: signal.getsignal(s) for s in SIGNALS} == before
