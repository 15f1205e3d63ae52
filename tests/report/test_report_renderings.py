"""report.md, report.html and junit.xml render one set of sections: they agree, escape, and validate."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path

import pytest
from report_helpers import HOSTILE, RecordedTrials

from crawlerbench.campaign.run import CampaignHooks, CampaignOptions, run_campaign
from crawlerbench.report.data import load
from crawlerbench.report.sections import build
from crawlerbench.report.write import write_report
from crawlerbench.trial.steps import StepRunner

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report") / "c"
    run_campaign(CampaignOptions(setups=["2wd", "3wd"], ctrls=["pid", "slip"], scenarios=["nom"], out=out,
                                 plant="sim", no_input=True, plots=False),
                 CampaignHooks(steps=StepRunner(no_input=True), say=lambda _s: None), run_fn=RecordedTrials())
    write_report(out)
    return out


class _Text(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.text: list[str] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)

    def handle_data(self, data):
        self.text.append(data)


def test_the_three_renderings_say_the_same_for_every_trial(campaign: Path) -> None:
    report = build(load(campaign))
    md = (campaign / "report.md").read_text(encoding="utf-8")
    page = _Text()
    page.feed((campaign / "report.html").read_text(encoding="utf-8"))
    html_text = "".join(page.text)
    cases = {c.get("name"): c for c in ET.parse(campaign / "junit.xml").getroot().iter("testcase")}
    assert [t.name for t in report.trials] == list(cases) and len(cases) == 4
    verdicts = {t.name: t.verdict for t in report.trials}
    assert sorted(verdicts.values()) == ["fail", "fail", "pass", "pass"]  # 2wd cannot drive the distance
    for t in report.trials:
        assert f"### {t.name}" in md and f"**{t.verdict.upper()}**: {t.reason}" in md
        assert t.reason in html_text and f"{t.name} {t.verdict.upper()}" in html_text
        failure = cases[t.name].find("failure")
        assert (failure is None) == (t.verdict == "pass")
        if failure is not None:
            assert failure.get("message") == f"{t.verdict}: {t.reason}"
            assert all(line in failure.text for line in t.failed_limits) and t.failed_limits
        for table in t.tables:  # every cell of every table is in both the Markdown and the page
            for cell in (c for row in table.rows for c in row):
                assert cell.replace("|", "\\|") in md and cell in html_text, (table.cls, cell)
    assert report.summary is not None
    for cell in (c for row in report.summary.matrix.rows for c in row if c):
        assert cell in md and cell in html_text


def test_html_escapes_what_records_say(campaign: Path) -> None:
    text = (campaign / "report.html").read_text(encoding="utf-8")
    assert HOSTILE not in text and "<script" not in text
    assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt; &amp; &lt;b&gt;" in text
    page = _Text()
    page.feed(text)
    assert HOSTILE in "".join(page.text)  # shown to the reader as written


def test_junit_validates_against_the_schema(campaign: Path) -> None:
    xmlschema = pytest.importorskip("xmlschema")
    xmlschema.XMLSchema(str(HERE / "junit.xsd")).validate(str(campaign / "junit.xml"))
    suite = ET.parse(campaign / "junit.xml").getroot().find("testsuite")
    assert suite is not None and suite.get("tests") == "4" and suite.get("failures") == "2"
    assert suite.get("hostname") == "bench-1" and suite.get("timestamp") == "2026-01-01T00:00:00"
    out = json.loads(suite.find("testcase").find("system-out").text)
    assert set(out) == {"metrics", "verdict_detail"}


def test_the_template_ships_inside_the_package() -> None:
    templates = resources.files("crawlerbench.report") / "templates"
    assert (templates / "report.html.j2").is_file() and (templates / "report.css").is_file()
    pyproject = (HERE.parents[1] / "pyproject.toml").read_text()
    assert '"report/templates/*"' in pyproject and '"jinja2' in pyproject
