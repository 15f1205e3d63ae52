"""A drive's EDS/DCF against the master's assumptions: one refusal line per mismatch, before anything opens."""

from __future__ import annotations

import configparser
import io
from pathlib import Path

import pytest
from typer.testing import CliRunner

from crawlerbench.cli.app import app
from crawlerbench.config import ConfigError, load_profile
from crawlerbench.config.loader import builtin_dir
from crawlerbench.devices.bench import cycle_ms_for
from crawlerbench.devices.od_check import check_od_file, interpolation_range_ms, load_od_file, require_od_file
from crawlerbench.sim.epos4_eds import shipped_eds_path

pytestmark = pytest.mark.timeout(60)


def _edited_eds(tmp_path: Path, name: str, edits: dict[str, dict[str, str] | None]) -> Path:
    """The shipped EDS with sections changed (None: removed)."""
    cp = configparser.RawConfigParser()
    cp.optionxform = str  # type: ignore[assignment]
    cp.read_string(shipped_eds_path().read_text())
    for section, keys in edits.items():
        if keys is None:
            cp.remove_section(section)
        else:
            for key, value in keys.items():
                cp.set(section, key, value)
    out = io.StringIO()
    cp.write(out)
    path = tmp_path / name
    path.write_text(out.getvalue())
    return path


DIFFERENT = {
    "60C2sub1": {"HighLimit": "10"},  # another range: the 20 ms loop period does not fit
    "6071": {"LowLimit": "-1000", "HighLimit": "1000"},  # another range than the ±2000 ‰ the bench streams
    "6077": None,  # a missing object
    "6060": {"DataType": "0x0005"},  # another data type (UNSIGNED8 for INTEGER8)
    "606C": {"PDOMapping": "0"},  # an object the bench maps, not mappable
    "6076": {"AccessType": "wo"},  # an object the bench reads, not readable
}


@pytest.fixture
def different(tmp_path: Path) -> Path:
    return _edited_eds(tmp_path, "different.eds", DIFFERENT)


def _expected_lines(path: Path) -> list[str]:
    return [
        f"{path}: 0x6060:00 modes of operation: expected data type INTEGER8, found UNSIGNED8",
        f"{path}: 0x606C:00 velocity actual value: expected PDO-mappable (the bench maps it into a TPDO), "
        "found not mappable",
        f"{path}: 0x6071:00 target torque: expected a range holding -2000..2000 (the bench sends it), "
        "found -1000..1000",
        f"{path}: 0x6076:00 motor rated torque: expected readable (the bench reads it), found access wo",
        f"{path}: 0x6077:00 torque actual value: expected in the object dictionary, found nothing",
        f"{path}: 0x60C2:01 interpolation time period value: expected a range holding 20 (the bench sends it), "
        "found 0..10",
    ]


def test_the_shipped_eds_fits_the_master(profile) -> None:
    assert check_od_file(shipped_eds_path(), profile, cycle_ms=20) == []


def test_each_difference_is_one_refusal_line(different: Path, profile) -> None:
    assert sorted(check_od_file(different, profile, cycle_ms=20)) == _expected_lines(different)


def test_the_interpolation_period_range_comes_from_the_file(different: Path) -> None:
    assert interpolation_range_ms(load_od_file(shipped_eds_path())) == (1, 100)
    assert interpolation_range_ms(load_od_file(different)) == (1, 10)
    assert cycle_ms_for(10.0) == 100
    with pytest.raises(ValueError, match=r"in 1\.\.100"):
        cycle_ms_for(5.0)  # 200 ms: 0x60C2:01 is U8 0..100 on the EPOS4


def test_run_with_od_refuses_before_anything_opens(different: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "--plant", "hw", "-i", "socketcan", "-c", "nosuchcan9", "--od",
                                      str(different), "--out", str(out), "--no-input"])
    assert result.exit_code == 2, result.output  # not 3: the bus was never opened
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert sorted(lines) == [f"error: {ln}" for ln in _expected_lines(different)]  # one line each, nothing else
    assert not out.exists()


@pytest.mark.parametrize("command", ["probe", "commission"])
def test_probe_and_commission_check_the_file_first(different: Path, command: str) -> None:
    result = CliRunner().invoke(app, [command, "-i", "socketcan", "-c", "nosuchcan9", "--od", str(different)])
    assert result.exit_code == 2, result.output
    assert sum(ln.startswith("error: ") for ln in result.output.splitlines()) == 6


def test_the_profile_names_its_file_relative_to_itself(different: Path, tmp_path: Path) -> None:
    builtin = builtin_dir("profiles") / "lab-crawler.yaml"
    text = builtin.read_text().replace("  drive:\n", "  drive:\n    od_file: different.eds\n", 1)
    path = tmp_path / "with-od.yaml"
    path.write_text(text)
    loaded = load_profile(path)
    with pytest.raises(ConfigError) as info:
        require_od_file(loaded.doc, loaded.path, None, 20)
    assert len(info.value.problems) == 6 and all(str(different) in p for p in info.value.problems)
    assert require_od_file(loaded.doc, loaded.path, shipped_eds_path(), 20) == shipped_eds_path()  # --od wins


def test_an_unreadable_file_is_one_line(tmp_path: Path, profile) -> None:
    bad = tmp_path / "bad.eds"
    bad.write_text("[1000]\nDataType=oops\n")
    with pytest.raises(ConfigError) as info:
        check_od_file(bad, profile)
    (line,) = info.value.problems
    assert line.startswith(f"{bad}: cannot read as an EDS/DCF")
    with pytest.raises(ConfigError, match="not found"):
        check_od_file(tmp_path / "none.eds", profile)


def test_plant_refuses_a_file_without_an_object_the_simulation_needs(different: Path) -> None:
    result = CliRunner().invoke(app, ["plant", "-i", "virtual", "-c", "cb-od-x", "--od", str(different),
                                      "--duration", "0.1"])
    assert result.exit_code == 2, result.output
    assert "0x6077:00 torque actual value: expected in the object dictionary (the simulated drive needs it)" \
        in result.output
