"""Profiles and scenarios: built-ins load, broken files give one clear line per problem and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

from crawlerbench.config import ConfigError, builtin_names, load_profile, load_scenario, resolve
from crawlerbench.config.common import Sourced

BUILTIN_PROFILE = Path(resolve("lab-crawler", "profiles"))


def write_profile(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load(BUILTIN_PROFILE.read_text())
    mutate(data)
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def problems_of(path: Path) -> list[str]:
    with pytest.raises(ConfigError) as exc:
        load_profile(path)
    return exc.value.problems


def test_every_builtin_validates(cli):
    names = builtin_names("scenarios") + builtin_names("profiles")
    assert {"nom", "s1", "s2", "table6", "observer-step", "step-validation"} <= set(names)
    code, out, err = cli("check", *names)
    assert code == 0, err
    assert "valid" in out


def test_every_profile_parameter_says_where_it_comes_from(profile):
    """Every Sourced value names paper/datasheet/estimate/... and a reason or reference.

    The file walk must meet every parameter the schema declares as sourced (counted on the loaded
    profile), so the check cannot pass by finding nothing.
    """
    seen: list[str] = []

    def walk(node, path=""):
        if isinstance(node, dict):
            if "value" in node and "source" in node:
                kind, _, why = node["source"].partition(":")
                assert kind.strip() in {"paper", "datasheet", "estimate", "calibrated", "derived", "guess",
                                        "measured", "convention"}, path
                assert why.strip(), path
                seen.append(path)
            for k, v in node.items():
                walk(v, f"{path}.{k}")
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, f"{path}[{i}]")

    def sourced_in_schema(node) -> int:
        if isinstance(node, Sourced):
            return 1
        if isinstance(node, BaseModel):
            return sum(sourced_in_schema(getattr(node, name)) for name in type(node).model_fields)
        if isinstance(node, dict):
            return sum(sourced_in_schema(v) for v in node.values())
        if isinstance(node, list | tuple):
            return sum(sourced_in_schema(v) for v in node)
        return 0

    walk(yaml.safe_load(BUILTIN_PROFILE.read_text()))
    expected = sourced_in_schema(profile)
    assert expected >= 20, expected  # masses, geometry, traction, drives, controllers, sensors, CAN
    assert len(seen) == expected, (len(seen), expected)


def test_wrong_type_names_file_field_expected_and_found(tmp_path):
    path = write_profile(tmp_path, lambda d: d["crawler"]["mass_kg"].update(value="heavy"))
    (line,) = problems_of(path)
    assert line.startswith(f"{path}: crawler.mass_kg.value: expected a valid number")
    assert "'heavy'" in line


def test_negative_inertia_rejected(tmp_path):
    path = write_profile(tmp_path, lambda d: d["crawler"]["inertia_kgm2"].update(value=-2.0))
    (line,) = problems_of(path)
    assert "crawler.inertia_kgm2.value" in line and "expected a number in (0, 10000] kg m2" in line and "-2.0" in line


def test_missing_field(tmp_path):
    path = write_profile(tmp_path, lambda d: d["crawler"].pop("wheel_radius_m"))
    (line,) = problems_of(path)
    assert line == f"{path}: crawler.wheel_radius_m: missing: expected this required field, found nothing"


def test_unknown_key_is_an_error_not_ignored(tmp_path):
    path = write_profile(tmp_path, lambda d: d["crawler"].update(mass_kgs={"value": 1, "source": "estimate: x"}))
    (line,) = problems_of(path)
    assert "crawler.mass_kgs: unknown key" in line


def test_unknown_setup(tmp_path):
    path = write_profile(tmp_path, lambda d: d["setups"].update({"4wd": d["setups"]["3wd"]}))
    (line,) = problems_of(path)
    assert "setups.4wd" in line and "'1wd', '2wd' or '3wd'" in line


def test_source_must_say_where_from(tmp_path):
    path = write_profile(tmp_path, lambda d: d["crawler"]["mass_kg"].update(source="I think"))
    (line,) = problems_of(path)
    assert "crawler.mass_kg.source" in line and "paper" in line and "estimate" in line


def test_all_problems_reported_at_once(tmp_path):
    def mutate(d):
        d["crawler"]["mass_kg"]["value"] = -1
        d["drive"]["gear_internal"]["value"] = "x"
        d.pop("sensors")
    assert len(problems_of(write_profile(tmp_path, mutate))) == 3


def test_yaml_syntax_error_has_line_number(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: nom\nsurface: [1, 2\nduration_s: 3\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    (line,) = exc.value.problems
    assert line.startswith(f"{path}: line ") and "YAML syntax error" in line


def test_empty_file(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    assert exc.value.problems == [f"{path}: (top level): expected a YAML mapping, found an empty file"]


def test_scenario_schedule_must_be_sorted(tmp_path):
    data = yaml.safe_load(Path(resolve("table6", "scenarios")).read_text())
    data["surface"]["schedule"].reverse()
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    assert "increasing 'at'" in exc.value.problems[0]


def test_unknown_builtin_name_lists_the_known_ones():
    with pytest.raises(ConfigError) as exc:
        load_scenario("nmo")
    assert "nmo: no such scenario" in exc.value.problems[0] and "nom" in exc.value.problems[0]


def test_check_command_exit_codes(cli, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\nname: x\nduration_s: -3\nsurface: {schedule: [{at: 0, xi: 1}]}\n")
    code, _out, err = cli("check", "nom", str(bad))
    assert code == 2
    assert f"{bad}: duration_s: expected a number in (0, 600] s, found -3" in err
    assert "Traceback" not in err


def test_user_yaml_by_path_works_from_any_folder(tmp_path, monkeypatch):
    src = Path(resolve("nom", "scenarios"))
    mine = tmp_path / "my-trial.yaml"
    mine.write_text(src.read_text().replace("name: nom", "name: my-trial"))
    monkeypatch.chdir(tmp_path)
    assert load_scenario("my-trial.yaml").doc.name == "my-trial"
    assert load_scenario("nom").doc.name == "nom"
