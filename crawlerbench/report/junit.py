"""junit.xml: one test case per trial, for CI systems."""

from __future__ import annotations

import datetime as dt
import json
import xml.etree.ElementTree as ET

from .data import ReportData, TrialEntry, bounds, fmt


def _wall_s(rec: dict) -> float:
    try:
        a = dt.datetime.fromisoformat(rec["started_at"])
        b = dt.datetime.fromisoformat(rec["finished_at"])
        return max(0.0, (b - a).total_seconds())
    except (KeyError, TypeError, ValueError):
        return 0.0


def _case_time_s(e: TrialEntry) -> float:
    """The campaign's measured wall time of the trial, else the record's (second-resolution) times."""
    wall = e.plan.get("wall_s")
    if isinstance(wall, int | float):
        return float(wall)
    return _wall_s(e.record) if e.record else 0.0


def junit_xml(data: ReportData) -> str:
    """One <testcase> per trial; <failure> for fail / aborted with the reason, <skipped> when not run."""
    cases = []
    failures = skipped = 0
    total_time = 0.0
    for e in data.entries:
        rec = e.record
        case = ET.Element("testcase", {
            "classname": f"crawlerbench.{e.plan.get('scenario_name')}.{e.plan.get('setup')}",
            "name": f"{e.name}", "time": f"{_case_time_s(e):.3f}"})
        if rec is None:
            ET.SubElement(case, "skipped", {"message": "not run (no record.json)"})
            skipped += 1
        else:
            total_time += _case_time_s(e)
            verdict = rec.get("verdict")
            reason = (rec.get("verdict_detail") or {}).get("reason", "")
            if verdict != "pass":
                failures += 1
                f = ET.SubElement(case, "failure", {"message": f"{verdict}: {reason}"[:500],
                                                    "type": "aborted" if verdict == "aborted" else "verdict"})
                f.text = "\n".join(
                    [f"stop_reason: {rec.get('stop_reason')} {rec.get('stop_detail') or ''}".rstrip()]
                    + [f"{lim['metric']}: measured {fmt(lim['measured'], 4)} {lim['unit']}, limit {bounds(lim)}, "
                       f"margin {fmt(lim['margin'], 3)} {lim['unit']}"
                       for lim in (rec.get("verdict_detail") or {}).get("limits", []) if not lim["passed"]])
            out = ET.SubElement(case, "system-out")
            out.text = json.dumps({"metrics": rec.get("metrics"), "verdict_detail": rec.get("verdict_detail")},
                                  default=str)
        cases.append(case)
    first = next((e.record for e in data.entries if e.record), {}) or {}
    suite = ET.Element("testsuite", {
        "name": f"crawlerbench {data.kind} {data.root.name}", "tests": str(len(cases)), "failures": str(failures),
        "errors": "0", "skipped": str(skipped), "time": f"{total_time:.3f}",
        "timestamp": str(first.get("started_at", dt.datetime.now(dt.UTC).isoformat(timespec="seconds")))[:19],
        "hostname": str((first.get("software") or {}).get("host", "localhost")),
    })
    props = ET.SubElement(suite, "properties")
    for k, v in (first.get("software") or {}).items():
        ET.SubElement(props, "property", {"name": f"software.{k}", "value": str(v)})
    ET.SubElement(props, "property", {"name": "plant", "value": str(first.get("plant"))})
    suite.extend(cases)
    suites = ET.Element("testsuites", {"name": "crawlerbench", "tests": str(len(cases)), "failures": str(failures),
                                       "errors": "0", "time": f"{total_time:.3f}"})
    suites.append(suite)
    ET.indent(suites)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, encoding="unicode") + "\n"
