"""Campaign policy (order, safety stops, refusals) and the `trial` command with a real operator's answers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from campaign_helpers import SIM, run_cli, short_scenario

from crawlerbench.campaign.plan import CampaignError, plan_campaign
from crawlerbench.campaign.run import CampaignHooks, CampaignOptions, needs_operator, run_campaign
from crawlerbench.trial.record import write_json_atomic
from crawlerbench.trial.runner import TrialResult
from crawlerbench.trial.steps import StepRunner


def test_plan_follows_the_paper_order_with_snaking_setups(tmp_path):
    plan = plan_campaign(["2wd", "3wd"], ["pid", "slip"], ["s2", "nom", "s1"], repeat=2, seed=7)
    assert [p.surface_case for p in plan] == ["NOM"] * 8 + ["S1"] * 8 + ["S2"] * 8
    assert [p.setup for p in plan][::4] == ["2wd", "3wd", "3wd", "2wd", "2wd", "3wd"]
    assert [(p.repeat, p.seed) for p in plan[:2]] == [(1, 7), (2, 8)]
    assert plan[0].name == "01-nom-2wd-pid-r1" and len({p.name for p in plan}) == 24


def _hw_record(setup: str, ctrl: str, reason: str = "completed") -> dict:
    return {"setup": setup, "controller": ctrl, "scenario": "short", "surface_case": "NOM", "plant": "hardware",
            "stop_reason": reason, "stop_detail": "node 6: EMCY 0x3210" if reason != "completed" else "",
            "safe_stop": {"problems": []}, "verdict": "pass" if reason == "completed" else "aborted",
            "metrics": None, "started_at": "2026-01-01T00:00:00+00:00", "finished_at": "2026-01-01T00:00:01+00:00"}


class FakeHardware:
    """Stands in for run_trial on hardware: a drive fault in the listed trials, and writes a record."""

    def __init__(self, fault_in: set[tuple[str, str]], faults_left: int = 99):
        self.fault_in, self.faults_left, self.calls = fault_in, faults_left, []

    def __call__(self, opts) -> TrialResult:
        self.calls.append((opts.setup, opts.ctrl))
        fault = (opts.setup, opts.ctrl) in self.fault_in and self.faults_left > 0
        self.faults_left -= fault
        rec = _hw_record(opts.setup, opts.ctrl, "fault" if fault else "completed")
        Path(opts.out).mkdir(parents=True, exist_ok=True)
        write_json_atomic(Path(opts.out) / "record.json", rec)
        return TrialResult(record=rec, out_dir=Path(opts.out), exit_code=1 if fault else 0)


def _opts(tmp_path: Path, scen: Path, **kw) -> CampaignOptions:
    return CampaignOptions(setups=["3wd"], ctrls=["open-loop", "pid", "slip"], scenarios=[str(scen)],
                           out=tmp_path / "c", plant="hw", yes=True, **kw)


def test_safety_stop_on_hardware_with_no_input_stops_the_campaign(tmp_path):
    scen = short_scenario(tmp_path)
    fake = FakeHardware({("3wd", "pid")})
    res = run_campaign(_opts(tmp_path, scen, no_input=True), CampaignHooks(steps=StepRunner(no_input=True),
                                                                          say=lambda _s: None), run_fn=fake)
    assert res.exit_code == 1 and res.status == "stopped"
    assert "safety stop on hardware: fault" in res.message and "node 6" in res.message
    assert fake.calls == [("3wd", "open-loop"), ("3wd", "pid")], "nothing runs after the safety stop"
    doc = json.loads((tmp_path / "c" / "campaign.json").read_text())
    assert doc["status"] == "stopped" and doc["trials"][2]["status"] == "pending"


def test_safety_stop_asks_the_operator_retry_keeps_the_failed_data(tmp_path):
    scen = short_scenario(tmp_path)
    fake = FakeHardware({("3wd", "pid")}, faults_left=1)
    asked: list[str] = []

    def decide(why, trial):
        asked.append(f"{trial.name}: {why}")
        return "retry"

    res = run_campaign(_opts(tmp_path, scen, no_input=True), CampaignHooks(
        steps=StepRunner(no_input=True), say=lambda _s: None, decide=decide), run_fn=fake)
    # with --no-input there is nobody to ask: decide must not be used
    assert asked == [] and res.status == "stopped"
    res = run_campaign(_opts(tmp_path / "b", scen), CampaignHooks(
        steps=StepRunner(no_input=True), say=lambda _s: None, decide=decide), run_fn=FakeHardware(
        {("3wd", "pid")}, faults_left=1))
    assert len(asked) == 1 and "02-short-3wd-pid" in asked[0]
    assert res.status == "complete" and res.exit_code == 0
    trials = tmp_path / "b" / "c" / "trials"
    assert (trials / "02-short-3wd-pid.failed-1" / "record.json").is_file()
    assert json.loads((trials / "02-short-3wd-pid" / "record.json").read_text())["verdict"] == "pass"


def test_failures_on_the_simulator_do_not_need_the_operator():
    assert needs_operator({**_hw_record("3wd", "pid", "fault"), "plant": "sim"}) is None
    assert needs_operator(_hw_record("3wd", "pid", "completed")) is None
    unconfirmed = {**_hw_record("3wd", "pid"), "safe_stop": {"problems": ["node 5: not disabled"]}}
    assert "node 5: not disabled" in needs_operator(unconfirmed)


def test_a_faulted_sim_trial_does_not_stop_the_campaign(tmp_path):
    fault = "faults:\n  - {kind: drive-fault, node: 5, at: 0.5, code: 0x3210}\n"
    scen = short_scenario(tmp_path, name="faulty", extra=fault)
    out = tmp_path / "c"
    res = run_cli(["campaign", "--setups", "2wd,3wd", "--ctrls", "pid", "--scenarios", str(scen), "--out", str(out),
                   "--no-input", "--no-plots", *SIM], cwd=tmp_path, close_stdin=True)
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stdout + res.stderr
    doc = json.loads((out / "campaign.json").read_text())
    assert doc["status"] == "complete"
    assert [t["verdict"] for t in doc["trials"]] == ["aborted", "aborted"]
    assert all(t["stop_reason"] == "fault" for t in doc["trials"])
    rep = run_cli(["report", str(out)], cwd=tmp_path, close_stdin=True)
    assert rep.returncode == 0
    junit = (out / "junit.xml").read_text()
    assert junit.count('type="aborted"') == 2 and "stopped early: fault" in junit


def test_refusals_are_one_line_and_write_nothing(tmp_path):
    scen = short_scenario(tmp_path)
    with pytest.raises(CampaignError, match="--resume"):
        run_campaign(CampaignOptions(setups=["3wd"], ctrls=["pid"], scenarios=[str(scen)], out=tmp_path / "none",
                                     resume=True), CampaignHooks(steps=StepRunner(no_input=True)))
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x.txt").write_text("keep")
    res = run_cli(["campaign", "--out", str(tmp_path / "full"), "--no-input", *SIM], cwd=tmp_path, close_stdin=True)
    assert res.returncode == 2 and "not empty" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    res = run_cli(["campaign", "--out", str(tmp_path / "n"), "--setups", "2wd,4wd", "--no-input", *SIM],
                  cwd=tmp_path, close_stdin=True)
    assert res.returncode == 2 and "--setups" in res.stderr and not (tmp_path / "n").exists()
    res = run_cli(["campaign", "--out", str(tmp_path / "n"), "--scenarios", str(tmp_path / "nope.yaml"),
                   "--no-input", *SIM], cwd=tmp_path, close_stdin=True)
    assert res.returncode == 2 and "nope.yaml" in res.stderr and not (tmp_path / "n").exists()
    res = run_cli(["report", str(tmp_path)], cwd=tmp_path, close_stdin=True)
    assert res.returncode == 2 and "record.json" in res.stderr and "Traceback" not in res.stderr


def test_trial_command_records_the_operators_answers(tmp_path):
    scen = short_scenario(tmp_path)
    out = tmp_path / "t"
    # motors: Enter; pressure: wrong unit, out of range, then 101,5 bar; start: Enter; after: spin y, a note
    answers = "\n60 psi\n150\n101,5 bar\n\ny\nwheel 2 chattered\n"
    res = run_cli(["trial", str(scen), "--setup", "2wd", "--ctrl", "pid", "--out", str(out), *SIM], cwd=tmp_path,
                  input_text=answers)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "a number in bar" in res.stdout and "at most 110 bar" in res.stdout
    rec = json.loads((out / "record.json").read_text())
    steps = rec["operator_steps"]
    got = {a["id"]: (a["answer"], a["source"]) for a in steps["before"] + steps["after"]}
    assert got == {"motors": (True, "operator"), "pressure": (101.5, "operator"), "start": (True, "operator"),
                   "spin": (True, "operator"), "notes": ("wheel 2 chattered", "operator")}
    assert rec["verdict"] == "pass" and rec["verdict_detail"]["limits"][0]["metric"] == "distance_rad"
    assert "PASS" in res.stdout


def test_trial_abort_and_end_of_input_leave_nothing_behind(tmp_path):
    scen = short_scenario(tmp_path)
    res = run_cli(["trial", str(scen), "--out", str(tmp_path / "a"), *SIM], cwd=tmp_path, input_text="abort\n")
    assert res.returncode == 130 and "aborted by the operator" in res.stderr and not (tmp_path / "a").exists()
    res = run_cli(["trial", str(scen), "--out", str(tmp_path / "b"), *SIM], cwd=tmp_path, input_text="")
    assert res.returncode == 130 and "--no-input" in res.stderr and not (tmp_path / "b").exists()
    assert "Traceback" not in res.stderr


def test_no_input_with_stdin_closed(tmp_path):
    """fd 0 closed: any attempt to read it would crash; --no-input runs the whole scripted trial."""
    scen = short_scenario(tmp_path)
    res = run_cli(["trial", str(scen), "--out", str(tmp_path / "t"), "--no-input", "--json", *SIM], cwd=tmp_path,
                  close_stdin=True)
    assert res.returncode == 0, res.stderr
    rec = json.loads(res.stdout)
    assert all(a["source"] == "default" for a in rec["operator_steps"]["before"])
    # a trial folder reports too: its three plots embedded, its tables present
    rep = run_cli(["report", str(tmp_path / "t")], cwd=tmp_path, close_stdin=True)
    assert rep.returncode == 0, rep.stderr
    from html.parser import HTMLParser

    class Tags(HTMLParser):
        def __init__(self):
            super().__init__()
            self.seen: list[tuple[str, str]] = []

        def handle_starttag(self, tag, attrs):
            self.seen.append((tag, dict(attrs).get("class", "")))

    tags = Tags()
    tags.feed((tmp_path / "t" / "report.html").read_text(encoding="utf-8"))
    assert tags.seen.count(("img", "plot")) == len(rec["files"]["plots"]) == 3
    for cls in ("limits", "metrics", "timing", "answers", "trials"):
        assert ("table", cls) in tags.seen, cls
    assert ("table", "matrix") not in tags.seen  # no campaign matrix for a single trial


def test_resume_sets_aside_operator_stopped_trials_and_reports_pending_ones(tmp_path):
    from xml.etree import ElementTree as ET

    from crawlerbench.report.write import write_report

    scen = short_scenario(tmp_path)
    res = run_campaign(_opts(tmp_path, scen, no_input=True), CampaignHooks(
        steps=StepRunner(no_input=True), say=lambda _s: None), run_fn=FakeHardware({("3wd", "pid")}))
    assert res.status == "stopped"
    write_report(tmp_path / "c")  # a stopped campaign still reports: the unrun trial is <skipped>
    suite = ET.parse(tmp_path / "c" / "junit.xml").getroot().find("testsuite")
    assert suite.get("skipped") == "1" and suite.get("failures") == "1"
    # mark trial 1 as stopped by Ctrl-C: resume must run it again and keep the old folder
    rec_path = tmp_path / "c" / "trials" / "01-short-3wd-open-loop" / "record.json"
    rec = json.loads(rec_path.read_text())
    write_json_atomic(rec_path, {**rec, "stop_reason": "interrupted", "verdict": "aborted"})
    fake = FakeHardware(set())
    res = run_campaign(_opts(tmp_path, scen, no_input=True, resume=True), CampaignHooks(
        steps=StepRunner(no_input=True), say=lambda _s: None), run_fn=fake)
    assert fake.calls == [("3wd", "open-loop"), ("3wd", "slip")], "pid (a recorded fault) is a result: kept"
    assert (tmp_path / "c" / "trials" / "01-short-3wd-open-loop.interrupted-1" / "record.json").is_file()
    assert res.status == "complete" and res.exit_code == 1  # the faulted pid trial still counts
