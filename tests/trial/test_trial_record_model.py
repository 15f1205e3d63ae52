"""record.json through its typed model: a run's record reads back field for field, older records (no
version) still read, a newer version or a wrong type is one line."""

from __future__ import annotations

import json

import pytest
from run_helpers import run_sim

from crawlerbench.trial.records import RECORD_VERSION, RecordFileError, TrialRecord, load_record, parse_record


@pytest.fixture(scope="module")
def record_file(tmp_path_factory):
    result, _plant = run_sim(tmp_path_factory.mktemp("rec"), duration_s=1.0)
    return result.out_dir / "record.json"


def test_a_runs_record_reads_back_through_the_model_with_every_field(record_file):
    raw = json.loads(record_file.read_text())
    rec = load_record(record_file)
    assert raw["version"] == RECORD_VERSION == rec.version
    assert rec.as_dict() == raw  # nothing added, nothing lost
    assert rec.verdict == "pass" and rec.stop_reason == "completed" and rec.cycles > 0
    assert {f.name for f in rec.files.written} >= {"signals.csv", "trace.log"} and rec.files.errors() == []
    assert rec.safe_stop is not None and rec.safe_stop.problems == []


def test_an_older_record_without_version_still_reads(record_file):
    raw = json.loads(record_file.read_text())
    for key in ("version", "files", "bus_load_worst", "signals_lost"):
        raw.pop(key)
    rec = parse_record("old/record.json", json.dumps(raw))
    assert rec.version == 1 and rec.files.signals == "signals.csv" and "version" not in rec.as_dict()


@pytest.mark.parametrize(("change", "expect"), [
    (lambda r: r.__setitem__("version", RECORD_VERSION + 1), "version: expected 1 or older"),
    (lambda r: r.__setitem__("verdict", "maybe"), "verdict: expected 'pass', 'fail' or 'aborted', found 'maybe'"),
    (lambda r: r.pop("setup"), "setup: missing"),
    (lambda r: r["files"].__setitem__("written", "all of them"), "files.written: expected a valid list"),
])
def test_a_record_it_cannot_read_is_one_line(record_file, change, expect):
    raw = json.loads(record_file.read_text())
    change(raw)
    with pytest.raises(RecordFileError) as err:
        parse_record("x/record.json", json.dumps(raw))
    text = str(err.value)
    assert "\n" not in text and text.startswith("x/record.json: ") and expect in text, text


def test_dicts_from_tests_and_tools_are_validated_into_the_model():
    rec = TrialRecord.of({"setup": "3wd", "controller": "pid", "scenario": "nom", "plant": "sim", "verdict": "fail",
                          "safe_stop": {"problems": ["node 5: not disabled"]}})
    assert rec.safe_stop.problems == ["node 5: not disabled"] and rec.stop_reason == "completed"
    assert TrialRecord.of(rec) is rec
