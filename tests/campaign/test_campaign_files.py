"""campaign.json is untrusted input on --resume: every path stays inside the campaign folder, and a file
that cannot be read (bad JSON, wrong types, missing fields, newer version) is refused in one line, exit 2,
with nothing renamed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from campaign_helpers import short_scenario

from crawlerbench.campaign.files import CAMPAIGN_VERSION, load_campaign_file, parse_campaign
from crawlerbench.campaign.plan import CampaignError
from crawlerbench.campaign.run import CampaignHooks, CampaignOptions, run_campaign
from crawlerbench.trial.record import write_json_atomic
from crawlerbench.trial.runner import TrialResult
from crawlerbench.trial.steps import StepRunner


def _fake_trial(opts) -> TrialResult:
    """A finished simulated trial's record, without running one (the campaign's files are under test)."""
    rec = {"setup": opts.setup, "controller": opts.ctrl, "scenario": "short", "surface_case": "NOM",
           "plant": "sim", "stop_reason": "completed", "verdict": "pass", "metrics": None,
           "started_at": "2026-01-01T00:00:00+00:00", "finished_at": "2026-01-01T00:00:01+00:00"}
    Path(opts.out).mkdir(parents=True, exist_ok=True)
    write_json_atomic(Path(opts.out) / "record.json", rec)
    return TrialResult(record=rec, out_dir=Path(opts.out), exit_code=0)


def _campaign(tmp_path: Path, resume: bool = False) -> CampaignOptions:
    return CampaignOptions(setups=["3wd"], ctrls=["open-loop", "pid"], scenarios=[str(short_scenario(tmp_path))],
                           out=tmp_path / "c", plant="sim", no_input=True, resume=resume)


def _hooks() -> CampaignHooks:
    return CampaignHooks(steps=StepRunner(no_input=True), say=lambda _s: None)


@pytest.fixture()
def campaign(tmp_path) -> Path:
    """A finished two-trial campaign; the second trial's record removed (a trial to resume)."""
    res = run_campaign(_campaign(tmp_path), _hooks(), run_fn=_fake_trial)
    assert res.exit_code == 0
    (tmp_path / "c" / "trials" / "02-short-3wd-pid" / "record.json").unlink()
    return tmp_path / "c"


def _edit(folder: Path, change) -> None:
    doc = json.loads((folder / "campaign.json").read_text())
    change(doc)
    (folder / "campaign.json").write_text(json.dumps(doc))


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _resume_refused(cli, folder: Path) -> str:
    code, out, err = cli("campaign", "--resume", "--out", str(folder), "--no-input", "--plant", "sim", "--fast")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, out, err)
    assert "Traceback" not in out + err
    return lines[0]


def _set_dir(value: str):
    return lambda doc: doc["trials"][1].__setitem__("dir", value)


@pytest.mark.parametrize("escape", ["../x", "trials/../../x", "ABSOLUTE"])
def test_resume_refuses_a_trial_folder_outside_the_campaign_and_renames_nothing(cli, campaign, escape):
    outside = campaign.parent / "x"
    outside.mkdir()
    (outside / "precious.csv").write_text("data that is not the campaign's")
    _edit(campaign, _set_dir(str(outside) if escape == "ABSOLUTE" else escape))
    before = _tree(campaign.parent)
    line = _resume_refused(cli, campaign)
    assert "trials.1.dir" in line and "inside the campaign folder" in line
    assert _tree(campaign.parent) == before  # nothing renamed, inside or outside
    assert (outside / "precious.csv").is_file()


def test_resume_refuses_a_trial_folder_that_is_a_symlink_out_of_the_campaign(cli, campaign):
    outside = campaign.parent / "elsewhere"
    outside.mkdir()
    (outside / "precious.csv").write_text("keep")
    trial = campaign / "trials" / "02-short-3wd-pid"
    for p in trial.iterdir():
        p.unlink()
    trial.rmdir()
    trial.symlink_to(outside, target_is_directory=True)
    before = _tree(campaign.parent)
    line = _resume_refused(cli, campaign)
    assert "trials.1.dir" in line and "leads to" in line
    assert _tree(campaign.parent) == before and trial.is_symlink()


@pytest.mark.parametrize(("change", "expect"), [
    (lambda doc: doc.__setitem__("version", CAMPAIGN_VERSION + 1), "version: expected 1 or older"),
    (lambda doc: doc["matrix"].__setitem__("repeat", "two"), "matrix.repeat: expected a valid integer"),
    (lambda doc: doc.pop("trials"), "trials: missing"),
    (lambda doc: doc["trials"][0].__setitem__("status", "done?"), "trials.0.status: expected 'pending'"),
    (lambda doc: doc["trials"].__setitem__(0, "not a trial"), "trials.0: expected a valid dictionary"),
    (lambda doc: doc.__setitem__("kind", "something-else"), "kind: expected 'crawlerbench-campaign'"),
])
def test_resume_refuses_a_campaign_file_it_cannot_read_in_one_line(cli, campaign, change, expect):
    _edit(campaign, change)
    before = _tree(campaign)
    line = _resume_refused(cli, campaign)
    assert line.startswith(f"error: {campaign / 'campaign.json'}: ") and expect in line, line
    assert _tree(campaign) == before


def test_resume_refuses_campaign_json_that_is_not_json(cli, campaign):
    (campaign / "campaign.json").write_text('{"kind": "crawlerbench-campaign", "trials": [')
    assert "not valid JSON (line 1" in _resume_refused(cli, campaign)


def test_an_older_campaign_file_without_version_or_optional_fields_still_reads(campaign):
    doc = json.loads((campaign / "campaign.json").read_text())
    del doc["version"]
    for t in doc["trials"]:
        for key in ("started_at", "finished_at", "set_aside", "wall_s", "exit_code"):
            t.pop(key, None)
    model = parse_campaign(campaign / "campaign.json", json.dumps(doc))
    assert model.version == 1 and model.trials[0].set_aside == []
    assert model.trials[1].planned().name == "02-short-3wd-pid"


def test_campaign_file_round_trips_through_the_model_with_the_same_fields(campaign):
    raw = json.loads((campaign / "campaign.json").read_text())
    again = json.loads(load_campaign_file(campaign).model_dump_json())
    assert set(again) == set(raw) and [set(t) for t in again["trials"]] == [set(t) for t in raw["trials"]]
    assert again["summary"]["cells"][0]["n"] == raw["summary"]["cells"][0]["n"]


def test_resume_runs_the_unfinished_trial_through_the_model(tmp_path, campaign):
    res = run_campaign(_campaign(tmp_path, resume=True), _hooks(), run_fn=_fake_trial)
    assert res.exit_code == 0 and res.ran == ["02-short-3wd-pid"] and res.skipped == ["01-short-3wd-open-loop"]
    doc = load_campaign_file(campaign)
    assert doc.trials[1].set_aside == ["trials/02-short-3wd-pid.interrupted-1"]
    assert [s.resume for s in doc.sessions] == [False, True]


def test_a_symlinked_campaign_file_is_refused(tmp_path, campaign):
    real = tmp_path / "real.json"
    (campaign / "campaign.json").rename(real)
    (campaign / "campaign.json").symlink_to(real)
    with pytest.raises(CampaignError, match="a symlink"):
        load_campaign_file(campaign)


def test_a_second_campaign_on_the_folder_is_refused_and_sets_nothing_aside(tmp_path, campaign):
    """While one campaign runs (here: holds the folder's lock), a --resume of the same folder would set
    aside the trial the first is writing; it is refused in one line instead."""
    from crawlerbench.trial.record import lock_folder

    running = campaign / "trials" / "02-short-3wd-pid"
    before = _tree(campaign)
    first = lock_folder(campaign, "campaign")
    try:
        with pytest.raises(CampaignError, match="another campaign is writing into this folder"):
            run_campaign(_campaign(tmp_path, resume=True), _hooks(), run_fn=_fake_trial)
    finally:
        first.release()
    assert _tree(campaign) == before and running.is_dir()
