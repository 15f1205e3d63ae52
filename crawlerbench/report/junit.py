"""junit.xml: the report's trial sections as one test case each, for CI systems.

Written with ElementTree and checked against the JUnit schema (tests/report/junit.xsd, the
Jenkins/Ant flavour CI servers read) in tests/report: a <failure> per trial that failed or was
aborted (type "verdict" or "aborted", the reason as message, the limits missed as text), <skipped>
for a trial not run, the metrics and verdict detail as JSON in <system-out>.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .data import ReportData
from .sections import Report, TrialSection, build

MESSAGE_CHARS = 500  # CI front ends show the message on one line


def _case(t: TrialSection) -> ET.Element:
    case = ET.Element("testcase", {"classname": t.classname, "name": t.name, "time": f"{t.time_s:.3f}"})
    if not t.ran:
        ET.SubElement(case, "skipped", {"message": "not run (no record.json)"})
        return case
    if t.verdict != "pass":
        failure = ET.SubElement(case, "failure", {"message": f"{t.verdict}: {t.reason}"[:MESSAGE_CHARS],
                                                  "type": "aborted" if t.verdict == "aborted" else "verdict"})
        failure.text = "\n".join([f"stop_reason: {t.stop}", *t.failed_limits])
    ET.SubElement(case, "system-out").text = t.detail_json
    return case


def render_junit(r: Report) -> str:
    cases = [_case(t) for t in r.trials]
    failures = sum(1 for t in r.trials if t.ran and t.verdict != "pass")
    skipped = sum(1 for t in r.trials if not t.ran)
    total_time = f"{sum(t.time_s for t in r.trials if t.ran):.3f}"
    counts = {"tests": str(len(cases)), "failures": str(failures), "errors": "0"}
    suite = ET.Element("testsuite", {"name": f"crawlerbench {r.kind} {r.folder}", **counts, "skipped": str(skipped),
                                     "time": total_time, "timestamp": r.started_at[:19], "hostname": r.host})
    props = ET.SubElement(suite, "properties")
    for name, value in r.properties:
        ET.SubElement(props, "property", {"name": name, "value": value})
    suite.extend(cases)
    suites = ET.Element("testsuites", {"name": "crawlerbench", **counts, "time": total_time})
    suites.append(suite)
    ET.indent(suites)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, encoding="unicode") + "\n"


def junit_xml(data: ReportData) -> str:
    return render_junit(build(data))
