"""Operator steps (prompting, validation, --no-input, carry-over) and the verdict from limits."""

from __future__ import annotations

import io

import pytest
from campaign_helpers import short_scenario, write_scenario
from rich.console import Console

from crawlerbench.config import ConfigError, load_profile, load_scenario
from crawlerbench.config.scenario import Limit, OperatorStep
from crawlerbench.trial.steps import Prompter, StepRunner, StepsAborted, parse_value
from crawlerbench.trial.verdict import evaluate


def _prompter(answers: str) -> tuple[Prompter, io.StringIO]:
    out = io.StringIO()
    return Prompter(Console(file=out, width=120, color_system=None), stream=io.StringIO(answers)), out


def test_value_answers_take_units_and_are_checked():
    step = OperatorStep(id="p", text="pressure", kind="value", unit="bar", min=54, max=66, default=60)
    assert parse_value("61.5 bar", step) == 61.5
    assert parse_value(" 61,5 ", step) == 61.5
    with pytest.raises(ValueError, match="at most 66 bar"):
        parse_value("100 bar", step)
    with pytest.raises(ValueError, match="a number in bar"):
        parse_value("60 psi", step)
    p, out = _prompter("60 psi\n70\n\n")
    assert p.ask(step, "pressure", 1, 1, "before") == 60.0  # wrong unit, out of range, then Enter = default
    assert "a number in bar" in out.getvalue() and "at most 66 bar" in out.getvalue()


def test_confirm_yes_no_note_and_abort():
    confirm = OperatorStep(id="c", text="do it")
    p, _ = _prompter("what\n\n")
    assert p.ask(confirm, "do it", 1, 1, "before") is True
    p, _ = _prompter("abort\n")
    with pytest.raises(StepsAborted):
        p.ask(confirm, "do it", 1, 1, "before")
    yn = OperatorStep(id="y", text="spin?", kind="yes-no")
    p, _ = _prompter("\nmaybe\nN\n")
    assert p.ask(yn, "spin?", 1, 1, "after") is False  # Enter without a default is asked again
    note = OperatorStep(id="n", text="notes", kind="note", default="none seen")
    p, _ = _prompter("\n")
    assert p.ask(note, "notes", 1, 1, "after") == "none seen"


class _NoStdin:
    def __getattr__(self, name):
        raise AssertionError(f"stdin.{name} used with --no-input")


def test_no_input_never_reads_stdin(monkeypatch, tmp_path):
    """A whole scripted trial with a stdin and input() that raise when touched."""
    import builtins
    import sys

    from crawlerbench.trial.runner import RunOptions, run_trial

    monkeypatch.setattr(sys, "stdin", _NoStdin())
    monkeypatch.setattr(builtins, "input", lambda *a: (_ for _ in ()).throw(AssertionError("input() called")))
    scen = short_scenario(tmp_path)
    steps = StepRunner(no_input=True)
    res = run_trial(RunOptions(setup="2wd", ctrl="pid", scenario=str(scen), plant="sim", fast=True, no_input=True,
                               out=tmp_path / "t", realtime=False, plots=False, say=lambda _s: None, steps=steps))
    ans = {a["id"]: a for a in res.record["operator_steps"]["before"] + res.record["operator_steps"]["after"]}
    assert ans["motors"]["text"] == "Mount motors on drivetrains 1 and 3 (2wd)"
    assert ans["pressure"]["answer"] == 100 and ans["pressure"]["source"] == "default"
    assert ans["start"]["text"] == "Place the crawler at -63 deg"
    assert ans["spin"]["answer"] is False and ans["notes"]["answer"] == ""
    assert res.record["verdict"] in ("pass", "fail", "aborted") and "verdict_detail" in res.record


def test_mechanical_steps_are_carried_between_trials(tmp_path):
    scn = load_scenario(short_scenario(tmp_path)).doc
    prof = load_profile().doc
    runner = StepRunner(no_input=True)
    runner.trial_name = "t1"
    first = {a["id"]: a for a in runner.before(scn, prof, "3wd", "pid", 2.0)}
    runner.trial_name = "t2"
    second = {a["id"]: a for a in runner.before(scn, prof, "3wd", "slip", 2.0)}
    runner.trial_name = "t3"
    third = {a["id"]: a for a in runner.before(scn, prof, "2wd", "slip", 2.0)}
    assert first["motors"]["source"] == "default"
    assert second["motors"]["source"] == "carried" and second["motors"]["carried_from"] == "t1"
    assert second["start"]["source"] == "default", "steps without a mechanical key are asked every trial"
    assert third["motors"]["source"] == "default" and third["pressure"]["source"] == "carried"
    runner.forget_mechanical_state()
    runner.trial_name = "t4"
    assert all(a["source"] == "default" for a in runner.before(scn, prof, "2wd", "slip", 2.0))


def test_after_steps_keep_answers_when_interrupted(tmp_path):
    scn = load_scenario(short_scenario(tmp_path)).doc
    prof = load_profile().doc
    p, _ = _prompter("y\n")  # the note is never answered: end of input
    runner = StepRunner(no_input=False, prompter=p)
    after = runner.after(scn, prof, "3wd", "pid", 2.0)
    assert runner.interrupted
    assert after[0]["answer"] is True and after[0]["source"] == "operator"
    assert after[1]["source"] == "unanswered" and "EOFError" in after[1]["note"]


def _rec(**kw):
    base = {"setup": "3wd", "controller": "pid", "stop_reason": "completed", "duration_s": 20.0,
            "metrics": {"distance_rad": 0.8, "mean_abs_slip": 0.6, "iae": None}, "loop": {"lateness_p99_ms": 1.0}}
    return {**base, **kw}


def test_verdict_pass_fail_aborted_with_margins():
    lims = [Limit(metric="distance_rad", min=0.5, unit="rad", source="estimate: x"),
            Limit(metric="mean_abs_slip", max=0.5, unit="-", source="estimate: x"),
            Limit(metric="loop.lateness_p99_ms", max=10, unit="ms", source="convention: x"),
            Limit(metric="iae", max=0.02, unit="rad/s", ctrls=["slip"], source="estimate: x")]
    verdict, d = evaluate(_rec(), lims, 20.0)
    assert verdict == "fail" and len(d["limits"]) == 3  # the IAE limit is for slip only
    dist, slip, late = d["limits"]
    assert dist["passed"] and dist["margin"] == pytest.approx(0.3) and dist["margin_rel"] == pytest.approx(0.6)
    assert not slip["passed"] and slip["margin"] == pytest.approx(-0.1) and "mean_abs_slip" in d["reason"]
    assert late["measured"] == 1.0 and late["passed"]
    verdict, d = evaluate(_rec(controller="slip"), lims, 20.0)
    assert d["limits"][-1]["measured"] is None and not d["limits"][-1]["passed"]  # not measured fails
    verdict, d = evaluate(_rec(stop_reason="fault", stop_detail="node 5: EMCY"), lims, 20.0)
    assert verdict == "aborted" and "node 5" in d["reason"]
    verdict, d = evaluate(_rec(duration_s=2.0), lims, 20.0)
    assert verdict == "pass" and not d["limits_evaluated"] and "not evaluated" in d["reason"]


@pytest.mark.parametrize("snippet, needle", [
    ("limits:\n  - {metric: distance, min: 1, unit: rad, source: 'estimate: x'}\n", "limits.0.metric"),
    ("limits:\n  - {metric: distance_rad, min: 1, unit: deg, source: 'estimate: x'}\n", "unit 'rad'"),
    ("limits:\n  - {metric: iae, unit: rad/s, source: 'estimate: x'}\n", "a 'min' and/or a 'max'"),
    ("limits:\n  - {metric: iae, max: 1, unit: rad/s, source: 'because'}\n", "limits.0.source"),
    ("steps:\n  before:\n    - {id: p, text: t, kind: value}\n", "a 'unit'"),
    ("steps:\n  before:\n    - {id: p, text: t, kind: value, unit: bar, min: 1, max: 2, default: 5}\n", "within"),
    ("steps:\n  before:\n    - {id: p, text: 'at {angle}'}\n", "placeholders"),
    ("steps:\n  before:\n    - {id: p, text: t, setups: [4wd]}\n", "4wd"),
    ("steps:\n  before:\n    - {id: p, text: t}\n  after:\n    - {id: p, text: u}\n", "unique step ids"),
    ("steps:\n  before:\n    - {id: p, text: t, kind: confirm, unit: bar}\n", "only on value steps"),
])
def test_bad_steps_and_limits_are_one_line_errors(tmp_path, snippet, needle):
    base = "schema_version: 1\nname: x\nduration_s: 1\nsurface:\n  schedule:\n    - {at: 0, xi: 1.0}\n"
    path = write_scenario(tmp_path / "bad.yaml", base + snippet)
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert len(err.value.problems) == 1 and str(path) in err.value.problems[0]
    assert needle in err.value.problems[0], err.value.problems[0]


def test_builtin_scenarios_have_steps_and_sourced_limits():
    for name in ("nom", "s1", "s2"):
        scn = load_scenario(name).doc
        assert {s.id for s in scn.steps.before} >= {"motors", "clamping_pressure", "start_position"}
        assert all(s.mechanical for s in scn.steps.before if s.id in ("motors", "surface", "clamping_pressure"))
        assert {lim.metric for lim in scn.limits} >= {"distance_rad", "mean_abs_slip", "iae"}
    s2 = {s.id: s for s in load_scenario("s2").doc.steps.before}
    assert "40 %" in s2["clamping_pressure"].text and s2["clamping_pressure"].default == 60
