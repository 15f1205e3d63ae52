"""The scenario's `faults:` list: strict schema, one-line errors naming the field, loaded into the plant."""

from __future__ import annotations

from pathlib import Path

import pytest

from crawlerbench.config import ConfigError, load_scenario

BASE = """schema_version: 1
name: faulty
duration_s: 5
surface: {schedule: [{at: 0.0, xi: 1.0}]}
"""


def _write(tmp_path: Path, faults: str) -> Path:
    path = tmp_path / "faulty.yaml"
    path.write_text(BASE + faults, encoding="utf-8")
    return path


def test_faults_load_with_defaults(tmp_path):
    path = _write(tmp_path, """faults:
  - {kind: drop-node, node: 6, at: 2.0, until: 3.0}
  - {kind: delay-frames, at: 1.0, delay_ms: 30, share: 0.5}
  - {kind: emcy, node: 5, at: -0.9, by: angle, code: 0x8130}
""")
    faults = load_scenario(path).doc.faults
    assert [f.kind for f in faults] == ["drop-node", "delay-frames", "emcy"]
    assert faults[1].node is None and faults[1].share == 0.5
    assert faults[2].by == "angle" and faults[2].code == 0x8130
    assert load_scenario("s1").doc.faults == []


@pytest.mark.parametrize(
    ("fault", "needle"),
    [
        ("{kind: drop-node, node: 6, at: 1, colour: red}", "faults.0.colour: unknown key"),
        ("{kind: drop-node, at: 1}", "faults.0.node: expected a 'node' for fault kind drop-node"),
        ("{kind: emcy, node: 5, at: 1, until: 2}", "no 'until' for the one-shot fault kind emcy"),
        ("{kind: drop-frames, at: 1, share: 1.5}", "faults.0.share"),
        ("{kind: delay-frames, at: 1}", "delay_ms"),
        ("{kind: melt, at: 1}", "faults.0.kind"),
        ("{kind: bus-off, at: 2, until: 1}", "'until' after 'at'"),
    ],
)
def test_bad_faults_are_one_line_errors(tmp_path, fault, needle):
    path = _write(tmp_path, f"faults:\n  - {fault}\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    assert len(exc.value.problems) == 1
    assert needle in exc.value.problems[0] and str(path) in exc.value.problems[0]


def test_check_command_reports_a_bad_fault(cli, tmp_path):
    path = _write(tmp_path, "faults:\n  - {kind: drop-node, at: 1}\n")
    code, _, err = cli("check", str(path))
    assert code == 2 and "faults.0" in err
