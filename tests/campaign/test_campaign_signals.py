"""A signal at any moment of a campaign ends it after the running trial's safe stop: it never starts
another trial (issue 12). Seen: Ctrl-C during a trial's safe stop was dropped and the next trial
enabled the drives again."""

from __future__ import annotations

import json
import os
import signal

import pytest

from crawlerbench.campaign.run import CampaignHooks, CampaignOptions, run_campaign
from crawlerbench.runtime.interrupts import InterruptGuard, interrupt_guard
from crawlerbench.trial.steps import StepRunner

pytestmark = pytest.mark.timeout(180)


def _kill_on_entry(monkeypatch, phase: str, signum: int) -> None:
    real = InterruptGuard.enter
    fired: list[str] = []

    def enter(self, p: str) -> None:
        real(self, p)
        if p == phase and not fired:
            fired.append(p)
            os.kill(os.getpid(), signum)

    monkeypatch.setattr(InterruptGuard, "enter", enter)


def _campaign(tmp_path, finished=lambda _t, _r, _w: None):
    opts = CampaignOptions(setups=["3wd"], ctrls=["open-loop", "pid"], scenarios=["nom"], out=tmp_path / "c",
                           plant="sim", fast=True, duration_s=1.0, no_input=True, realtime=False, plots=False)
    started: list[str] = []
    hooks = CampaignHooks(steps=StepRunner(no_input=True), say=lambda _s: None,
                          trial_started=lambda t, _i, _n: started.append(t.name), trial_finished=finished)
    with interrupt_guard():  # as `crawlerbench campaign` does: one handler for every trial
        res = run_campaign(opts, hooks)
    return res, started, json.loads((tmp_path / "c" / "campaign.json").read_text())


@pytest.mark.parametrize("phase", ["safe-stop", "record", "loop"])
def test_a_signal_in_a_trial_ends_the_campaign(tmp_path, monkeypatch, phase):
    _kill_on_entry(monkeypatch, phase, signal.SIGINT)
    res, started, doc = _campaign(tmp_path)
    assert len(started) == 1, f"a second trial was started after the signal: {started}"
    assert res.exit_code == 130 and res.status == "interrupted"
    first = doc["trials"][0]
    rec = json.loads((tmp_path / "c" / first["dir"] / "record.json").read_text())
    assert rec["interrupts"][0]["phase"] == phase and all(rec["safe_stop"]["confirmed"].values())
    assert doc["trials"][1]["status"] == "pending"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_between_trials_ends_the_campaign(tmp_path, signum):
    res, started, doc = _campaign(tmp_path, finished=lambda _t, _r, _w: os.kill(os.getpid(), signum))
    assert started == [doc["trials"][0]["name"]] and res.exit_code == 130 and res.status == "interrupted"
    assert doc["trials"][0]["status"] == "finished" and doc["trials"][1]["status"] == "pending"
