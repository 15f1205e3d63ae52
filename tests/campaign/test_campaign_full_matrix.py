"""The CI campaign: all of 2wd/3wd x open-loop/pid/slip x nom/s1/s2 on the simulated plant, then its report."""

from __future__ import annotations

import itertools
import json
import math
import time
from html.parser import HTMLParser
from pathlib import Path

import pytest
from campaign_helpers import SIM, run_cli

from crawlerbench.campaign.summary import PAPER_TABLE7, orderings, paper_cells

HERE = Path(__file__).parent
MATRIX = [(s, c, scn) for scn in ("nom", "s1", "s2") for s in ("2wd", "3wd") for c in ("open-loop", "pid", "slip")]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("ci-campaign")
    out = root / "campaign"
    t0 = time.monotonic()
    proc = run_cli(["campaign", "--out", str(out), "--no-input", *SIM], cwd=root, close_stdin=True, timeout_s=290)
    wall_s = time.monotonic() - t0
    print(f"\nfull 18-trial campaign: {wall_s:.1f} s wall")
    return {"out": out, "proc": proc, "wall_s": wall_s, "root": root}


def _records(out: Path) -> dict[tuple[str, str, str], dict]:
    recs = {}
    for rp in sorted((out / "trials").glob("*/record.json")):
        r = json.loads(rp.read_text())
        recs[(r["setup"], r["controller"], r["scenario"])] = r
    return recs


def test_campaign_runs_every_combination_in_the_papers_order(campaign):
    proc, out = campaign["proc"], campaign["out"]
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    # some trials fail their limits (2wd on S1/S2), so the campaign completes with exit 1
    assert proc.returncode == 1, proc.stdout[-3000:] + proc.stderr[-2000:]
    doc = json.loads((out / "campaign.json").read_text())
    assert doc["status"] == "complete"
    assert len(doc["trials"]) == 18
    recs = _records(out)
    assert set(recs) == set(MATRIX)
    cases = [t["surface_case"] for t in doc["trials"]]
    assert cases == sorted(cases, key=["NOM", "S1", "S2"].index), "NOM first, then the test surfaces"
    setups = [t["setup"] for t in doc["trials"]]
    swaps = sum(1 for a, b in itertools.pairwise(setups) if a != b)
    assert swaps == 3, f"trials sharing a mechanical setup are grouped (snake order): {setups}"
    assert (out / "summary.md").is_file()


def test_two_wheel_drive_on_s2_is_run_and_fails_with_its_reasons(campaign):
    recs = _records(campaign["out"])
    for ctrl in ("open-loop", "pid", "slip"):
        r = recs[("2wd", ctrl, "s2")]
        detail = r["verdict_detail"]
        assert r["verdict"] in ("fail", "aborted")
        # the limits are evaluated over the full S2 run either way, and 2wd cannot start: distance fails
        assert detail["limits_evaluated"], detail
        failed = [lim for lim in detail["limits"] if not lim["passed"]]
        assert any(lim["metric"] == "distance_rad" for lim in failed), detail
        if r["verdict"] == "aborted":  # a protection stopped it (e.g. an overrun under load): it says which
            assert r["stop_reason"] != "completed" and detail["reason"].startswith(f"stopped early: {r['stop_reason']}")
        else:
            for lim in failed:
                assert lim["margin"] < 0 and lim["measured"] is not None


def test_operator_steps_ask_only_what_changes(campaign):
    out = campaign["out"]
    doc = json.loads((out / "campaign.json").read_text())
    prev_setup = None
    for t in doc["trials"]:
        r = json.loads((out / t["dir"] / "record.json").read_text())
        before = {a["id"]: a for a in r["operator_steps"]["before"]}
        assert before["start_position"]["source"] == "default", "per-trial steps are asked every trial"
        motors = before["motors"]
        assert motors["source"] == ("carried" if t["setup"] == prev_setup else "default"), t["name"]
        prev_setup = t["setup"]
    first_s2 = next(t for t in doc["trials"] if t["surface_case"] == "S2")
    r = json.loads((out / first_s2["dir"] / "record.json").read_text())
    steps = {a["id"]: a for a in r["operator_steps"]["before"]}
    assert steps["clamping_pressure"]["source"] == "default" and steps["clamping_pressure"]["answer"] == 60
    assert steps["surface"]["source"] == "carried", "S2 uses the S1 surface: no refit asked"


def test_summary_orderings_are_computed_from_the_records(campaign):
    out = campaign["out"]
    summary = json.loads((out / "campaign.json").read_text())["summary"]
    recs = _records(out)
    # independent recomputation of "3wd travels further than 2wd" from the raw records
    comps = []
    for ctrl in ("open-loop", "pid", "slip"):
        for scn in ("nom", "s1", "s2"):
            a, b = recs[("3wd", ctrl, scn)], recs[("2wd", ctrl, scn)]
            if a["verdict"] != "aborted" and b["verdict"] != "aborted":
                comps.append(a["metrics"]["distance_rad"] > b["metrics"]["distance_rad"])
    further = next(o for o in summary["orderings"] if o["id"] == "3wd-further")
    assert (further["held"], further["total"]) == (sum(comps), len(comps))
    # the orderings the model should reproduce (model.md §9): 3wd drives further, open loop tracks worst
    status = {o["id"]: o["status"] for o in summary["orderings"]}
    assert status["3wd-further"] in ("holds", "holds mostly"), summary["orderings"]
    assert status["open-loop-worst"] in ("holds", "holds mostly"), summary["orderings"]
    # cells carry the paper's numbers beside the measured ones; 2wd on S2 has none
    cells = {(c["ctrl"], c["scenario"], c["setup"]): c for c in summary["cells"]}
    assert cells[("pid", "nom", "3wd")]["paper"]["distance_rad"] == PAPER_TABLE7[("pid", "NOM")]["3wd"][1]
    assert cells[("pid", "s2", "2wd")]["paper"] is None and cells[("pid", "s2", "2wd")]["paper_note"]
    e = summary["energy"]
    assert e["cells_compared"] >= 1 and math.isfinite(e["difference_2wd_vs_3wd_pct"])


def test_orderings_on_the_papers_own_table():
    """The same checks on Table 7: 3wd drives further in all 6 pairs, but not always tracks better."""
    rows = {o["id"]: o for o in orderings(paper_cells())}
    assert (rows["3wd-further"]["held"], rows["3wd-further"]["total"]) == (6, 6)
    assert rows["3wd-tracks-better"]["held"] == 4  # CT on NOM and S1: 3wd's IAE is higher in the lab


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs: list[dict] = []
        self.tables: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a)
        elif tag == "table":
            self.tables.append(a.get("class", ""))
        elif tag in ("link", "script") and (a.get("href") or a.get("src")):
            self.links.append(a.get("href") or a.get("src"))


@pytest.fixture(scope="module")
def report(campaign):
    proc = run_cli(["report", str(campaign["out"])], cwd=campaign["root"], close_stdin=True)
    assert proc.returncode == 0, proc.stderr
    return campaign["out"]


def test_report_html_is_self_contained_with_every_plot_and_table(report):
    text = (report / "report.html").read_text(encoding="utf-8")
    p = _Collect()
    p.feed(text)
    assert p.links == [], "no external CSS / JS"
    assert "http://" not in text and "https://" not in text
    assert all(i["src"].startswith("data:image/png;base64,") for i in p.imgs)
    recs = _records(report)
    for (setup, ctrl, scn), r in recs.items():
        for plot in r["files"]["plots"]:
            assert any(i["alt"].endswith(f"-{scn}-{setup}-{ctrl} {plot}") for i in p.imgs), (setup, ctrl, scn, plot)
    assert sum(1 for i in p.imgs if i["class"] == "overview") == 3  # one per surface
    for cls in ("matrix", "energy", "orderings", "trials"):
        assert p.tables.count(cls) == 1, cls
    for cls in ("limits", "metrics", "timing", "answers"):
        assert p.tables.count(cls) == 18, cls
    assert "3wd travels further than 2wd" in text and "holds" in text
    md = (report / "report.md").read_text(encoding="utf-8")
    assert "## Table 7 layout" in md and md.count("### ") == 18


def test_junit_validates_against_the_schema(report):
    import xml.etree.ElementTree as ET

    root = ET.parse(report / "junit.xml").getroot()
    assert root.tag == "testsuites" and [c.tag for c in root] == ["testsuite"]
    suite = root.find("testsuite")
    cases = suite.findall("testcase")
    assert len(cases) == 18 == int(suite.get("tests"))
    recs = {r_name.parent.name: json.loads(r_name.read_text()) for r_name in (report / "trials").glob("*/record.json")}
    failed = {c.get("name") for c in cases if c.find("failure") is not None}
    assert failed == {n for n, r in recs.items() if r["verdict"] != "pass"}
    assert int(suite.get("failures")) == len(failed) > 0
    for c in cases:
        f = c.find("failure")
        if f is not None:
            assert f.get("message").startswith(recs[c.get("name")]["verdict"])
            assert f.get("type") in ("verdict", "aborted") and f.text
        assert set(c.attrib) >= {"name", "classname", "time"} and float(c.get("time")) >= 0
    xmlschema = pytest.importorskip("xmlschema")  # a test dependency (pyproject [test]); the XSD is junit.xsd
    xmlschema.XMLSchema(str(HERE.parent / "report" / "junit.xsd")).validate(str(report / "junit.xml"))


def test_campaign_time_is_minutes(campaign):
    assert campaign["wall_s"] < 240, f"the CI campaign took {campaign['wall_s']:.0f} s"
