"""`crawlerbench report DIR` from the command line: --strict, and a broken record is one line, nothing written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from report_helpers import RecordedTrials

from crawlerbench.campaign.run import CampaignHooks, CampaignOptions, run_campaign
from crawlerbench.trial.steps import StepRunner

REPORTS = ("report.html", "report.md", "junit.xml")


def run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """The CLI in a fresh process, so a traceback would show on stderr as a user would see it."""
    return subprocess.run([sys.executable, "-c", "from crawlerbench.cli.app import main; main()", *args], cwd=cwd,
                          capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=240)


def test_report_of_a_broken_record_is_one_line_and_writes_nothing(tmp_path: Path) -> None:
    res = run_campaign(CampaignOptions(setups=["3wd"], ctrls=["pid", "slip"], scenarios=["nom"], out=tmp_path / "c",
                                       plant="sim", no_input=True, plots=False),
                       CampaignHooks(steps=StepRunner(no_input=True), say=lambda _s: None), run_fn=RecordedTrials())
    assert res.exit_code == 0
    ok = run_cli(["report", str(tmp_path / "c"), "--strict"], cwd=tmp_path)
    assert ok.returncode == 0 and "2/2 trial(s) passed" in ok.stdout, ok.stderr
    for name in REPORTS:
        (tmp_path / "c" / name).unlink()
    (tmp_path / "c" / "trials" / "02-nom-3wd-slip" / "record.json").write_text('{"setup": ')
    bad = run_cli(["report", str(tmp_path / "c")], cwd=tmp_path)
    assert bad.returncode == 2 and "02-nom-3wd-slip/record.json: not valid JSON" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
    assert not any((tmp_path / "c" / n).exists() for n in REPORTS)


def test_strict_exits_1_when_a_trial_did_not_pass(tmp_path: Path) -> None:
    run_campaign(CampaignOptions(setups=["2wd", "3wd"], ctrls=["pid"], scenarios=["nom"], out=tmp_path / "c",
                                 plant="sim", no_input=True, plots=False),
                 CampaignHooks(steps=StepRunner(no_input=True), say=lambda _s: None), run_fn=RecordedTrials())
    lenient = run_cli(["report", str(tmp_path / "c")], cwd=tmp_path)
    strict = run_cli(["report", str(tmp_path / "c"), "--strict"], cwd=tmp_path)
    assert lenient.returncode == 0 and strict.returncode == 1
    assert "1/2 trial(s) passed" in strict.stdout and all((tmp_path / "c" / n).is_file() for n in REPORTS)
