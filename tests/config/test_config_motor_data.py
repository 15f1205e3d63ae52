"""The profile refuses motor data no maxon drive could hold: 0x6076 = 0x3001:01 x 0x3001:05 / 1000."""

from __future__ import annotations

from pathlib import Path

import pytest

from crawlerbench.config import ConfigError, load_profile
from crawlerbench.config.loader import builtin_dir


def _profile_with(tmp_path: Path, rated: int, current: int, kt: int) -> Path:
    text = (builtin_dir("profiles") / "lab-crawler.yaml").read_text()
    lines = []
    for line in text.splitlines():
        key = line.strip().split(":", 1)[0]
        value = {"motor_rated_torque_unm": rated, "nominal_current_ma": current, "torque_constant_unm_per_a": kt}
        if key in value and line.startswith("    "):
            line = f'    {key}: {{value: {value[key]}, source: "estimate: test"}}'
        lines.append(line)
    path = tmp_path / "p.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_the_built_in_motor_data_are_consistent() -> None:
    d = load_profile().doc.can.drive
    assert d.motor_rated_torque_unm.value == d.nominal_current_ma.value * d.torque_constant_unm_per_a.value / 1000


def test_an_inconsistent_triple_is_refused_in_one_line(tmp_path: Path) -> None:
    path = _profile_with(tmp_path, 85000, 3000, 28300)  # the old built-in values: 84,900 != 85,000
    with pytest.raises(ConfigError) as info:
        load_profile(path)
    (line,) = info.value.problems
    assert line.startswith(f"{path}: can.drive: expected motor_rated_torque_unm = ")
    assert "= 84900 " in line and line.endswith("found 85000")


@pytest.mark.parametrize("rated", [137261, 137262])
def test_the_drives_integer_rounding_is_accepted(tmp_path: Path, rated: int) -> None:
    # maxon's DCF of an EPOS4 50/8: 7350 mA x 18675 µNm/A / 1000 = 137261.25, held as 137261
    assert load_profile(_profile_with(tmp_path, rated, 7350, 18675)).doc.can.drive.motor_rated_torque_unm.value == rated


def test_one_whole_unit_off_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        load_profile(_profile_with(tmp_path, 137263, 7350, 18675))
