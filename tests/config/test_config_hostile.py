"""Issue 12's seen cases, one test each: every one of these files passed `check` (and `run`) before, or
gave a traceback, a minute-long hang or a misleading message. Each is now refused with one line
``FILE: field: expected ..., found ...`` and exit 2."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
import yaml

from crawlerbench.config import ConfigError, check_run, load_profile, load_scenario, resolve
from crawlerbench.config.loader import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES

BUILTIN_PROFILE = Path(resolve("lab-crawler", "profiles"))
NOM = Path(resolve("nom", "scenarios"))
LINE = re.compile(r"^error: .+?: .+: expected .+, found .+$")


def mutated(tmp_path: Path, source: Path, mutate, name: str = "hostile.yaml") -> Path:
    data = yaml.safe_load(source.read_text())
    mutate(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def refusal(load, path: Path) -> list[str]:
    with pytest.raises(ConfigError) as exc:
        load(path)
    return exc.value.problems


def one_refusal(load, path: Path, field: str) -> str:
    (line,) = refusal(load, path)
    assert line.startswith(f"{path}: {field}: expected "), line
    assert ", found " in line and "\n" not in line
    return line


def check_refuses(cli, *args: str) -> list[str]:
    code, _out, err = cli("check", *args)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert lines and all(LINE.match(x) for x in lines), err
    assert "Traceback" not in err
    return lines


# --- node IDs, COB-IDs, heartbeats, comm-loss action ----------------------------------------------


def test_master_node_id_equal_to_a_drive_is_refused(tmp_path, cli):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["master_node_id"].update(value=5))
    line = one_refusal(load_profile, path, "can.master_node_id.value")
    assert "drivetrain 1 has node 5" in line and line.endswith("found 5")
    check_refuses(cli, str(path))


@pytest.mark.parametrize("node", [0, 128, 2047])
def test_master_node_id_outside_1_127_is_refused(tmp_path, node):
    """Above 127 the master's heartbeat (0x700 + id) is no longer a CANopen ID (it went out as 29-bit)."""
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["master_node_id"].update(value=node))
    line = one_refusal(load_profile, path, "can.master_node_id.value")
    assert "an integer in [1, 127]" in line and line.endswith(f"found {node}")


def test_drive_node_ids_must_be_distinct(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["drivetrains"][2]["node_id"].update(value=6))
    line = one_refusal(load_profile, path, "drivetrains.2.node_id.value")
    assert "drivetrain 2 has node 6" in line


@pytest.mark.parametrize(("can_id", "owner"), [(0x701, "heartbeat of the master"), (0x185, "TPDO1 of drivetrain 1"),
                                               (0x080, "SYNC"), (0x606, "SDO request of drivetrain 2"),
                                               (0x778, "heartbeat of the IMU")])
def test_imu_cob_id_colliding_with_another_nodes_id_is_refused(tmp_path, can_id, owner):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["imu"].update(can_id=can_id))
    line = one_refusal(load_profile, path, "can.imu.can_id")
    assert owner in line and f"0x{can_id:03x}" in line


def test_imu_cob_id_beyond_11_bits_is_refused(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["imu"].update(can_id=0x800))
    assert "11-bit" in one_refusal(load_profile, path, "can.imu.can_id")


def test_drive_consumer_timeout_below_a_millisecond_is_refused(tmp_path):
    """0.4 ms went out as round(0.4) = 0 in 0x1016:01: the drives' watch on the master was switched off."""
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["drive_consumer_timeout_ms"].update(value=0.4))
    line = one_refusal(load_profile, path, "can.drive_consumer_timeout_ms.value")
    assert line.endswith("found 0.4")


def test_drive_consumer_timeout_must_outlast_two_master_heartbeats(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["drive_consumer_timeout_ms"].update(value=150))
    line = one_refusal(load_profile, path, "can.drive_consumer_timeout_ms.value")
    assert "at least 2 x master_heartbeat_ms" in line and "= 210 ms" in line


def test_drive_consumer_timeout_is_capped_so_a_dead_master_stops_the_drives(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["drive_consumer_timeout_ms"].update(value=5000))
    assert "at most 1000 ms" in one_refusal(load_profile, path, "can.drive_consumer_timeout_ms.value")


def test_fractional_heartbeat_is_refused_not_rounded(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["drive_heartbeat_ms"].update(value=100.5))
    assert "whole number of ms" in one_refusal(load_profile, path, "can.drive_heartbeat_ms.value")


@pytest.mark.parametrize("action", [0, 4, -1])
def test_comm_loss_action_that_does_not_stop_the_drive_is_refused(tmp_path, action):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["drive"]["comm_loss_action"].update(value=action))
    line = one_refusal(load_profile, path, "can.drive.comm_loss_action.value")
    assert "3 (quick stop)" in line
    if action == 0:
        assert line.endswith("found 0 (no action)")


@pytest.mark.parametrize("rate", [30, 7, 2000])
def test_loop_rate_must_fit_0x60c2(tmp_path, rate):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["controllers"]["rate_hz"].update(value=rate))
    one_refusal(load_profile, path, "controllers.rate_hz.value")


# --- torque limits -------------------------------------------------------------------------------


def test_setup_torque_limit_above_the_drive_is_refused(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["setups"]["3wd"]["torque_limit_nm"].update(value=120.0))
    line = one_refusal(load_profile, path, "setups.3wd.torque_limit_nm.value")
    assert "at most 84 Nm, what the drive can give" in line and line.endswith("found 120.0")


def test_setup_torque_limit_above_2000_permille_of_the_rated_torque_is_refused(tmp_path):
    """0x6071 carries at most ±2000 ‰ of 0x6076: a smaller motor cannot give the 2wd 84 Nm."""
    def mutate(d):
        d["can"]["drive"]["motor_rated_torque_unm"]["value"] = 60000  # 2000 ‰ = 59.3 Nm at the wheel
        d["can"]["drive"]["nominal_current_ma"]["value"] = 2000  # 0x6076 = 0x3001:01 x 0x3001:05 / 1000
        d["can"]["drive"]["torque_constant_unm_per_a"]["value"] = 30000
    lines = refusal(load_profile, mutated(tmp_path, BUILTIN_PROFILE, mutate))
    assert {x.split(": ")[1] for x in lines} == {"setups.1wd.torque_limit_nm.value",
                                                 "setups.2wd.torque_limit_nm.value"}
    assert all("at most 59.3 Nm" in x for x in lines)


def test_open_loop_torque_above_the_setup_limit_is_refused(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["setups"]["3wd"]["open_loop_torque_nm"].update(value=60))
    one_refusal(load_profile, path, "setups.3wd.open_loop_torque_nm.value")


def test_scenario_torque_above_the_setup_limit_is_refused_by_check_and_run(tmp_path, cli):
    def mutate(d):
        d["torque_schedule"] = [{"at_s": 0.0, "torque_nm": 0.0}, {"at_s": 0.5, "torque_nm": 70.0}]
    path = mutated(tmp_path, NOM, mutate)
    cli_ok = cli("check", str(path))  # 70 Nm is within the 2wd limit (84 Nm)
    assert cli_ok[0] == 0, cli_ok[2]
    (line,) = check_refuses(cli, str(path), "--setup", "3wd")
    assert "torque_schedule.1.torque_nm: expected a torque within ±54 Nm" in line
    with pytest.raises(ConfigError) as exc:
        check_run(load_profile(), load_scenario(path), "3wd")
    assert exc.value.problems == [line.removeprefix("error: ")]


# --- non-finite values ---------------------------------------------------------------------------


def test_infinite_duration_is_refused(tmp_path, cli):
    path = tmp_path / "inf.yaml"
    path.write_text(NOM.read_text().replace("duration_s: 20.0", "duration_s: .inf"))
    assert one_refusal(load_scenario, path, "duration_s").endswith("expected a finite number, found inf")
    check_refuses(cli, str(path))


def test_nan_start_angle_is_refused(tmp_path):
    path = tmp_path / "nan.yaml"
    path.write_text(NOM.read_text().replace("start_angle_rad: -1.1", "start_angle_rad: .nan"))
    assert one_refusal(load_scenario, path, "start_angle_rad").endswith("found nan")


def test_nan_magic_formula_coefficient_is_refused(tmp_path):
    path = tmp_path / "nan.yaml"
    path.write_text(BUILTIN_PROFILE.read_text().replace("b: 8.92,", "b: .nan,"))
    assert one_refusal(load_profile, path, "wheels.1.b").endswith("found nan")


def test_duration_option_goes_through_the_schema(tmp_path, cli):
    code, _out, err = cli("run", "--plant", "sim", "--fast", "--duration", "inf", "--no-input",
                          "--out", str(tmp_path / "never"))
    assert code == 2 and err.strip() == "error: --duration: expected a finite number, found inf"
    assert not (tmp_path / "never").exists()


def test_rate_option_goes_through_the_schema(tmp_path):
    """--rate is validated as controllers.rate_hz: finite, 0x60C2's range, and the heartbeat rules at the
    new loop period (the master's heartbeat goes out in whole loop periods)."""
    def mutate(d):
        d["can"]["master_heartbeat_ms"]["value"] = 150  # 160 ms on a 50 Hz loop, 200 ms on a 10 Hz loop
        d["can"]["drive_consumer_timeout_ms"]["value"] = 350  # >= 2 x 160 + 10, < 2 x 200 + 10
    prof = load_profile(mutated(tmp_path, BUILTIN_PROFILE, mutate))
    nom = load_scenario("nom")
    check_run(prof, nom, "3wd", rate_hz=50.0)
    with pytest.raises(ConfigError) as exc:
        check_run(prof, nom, "3wd", rate_hz=10.0)
    (line,) = exc.value.problems
    assert line.startswith(f"{prof.path} (with --rate 10.0): can.drive_consumer_timeout_ms.value: expected at "
                           "least 2 x master_heartbeat_ms") and "= 410 ms" in line and line.endswith("found 350.0")
    with pytest.raises(ConfigError) as exc:
        check_run(prof, nom, "3wd", rate_hz=float("nan"))
    assert exc.value.problems == ["--rate: expected a finite number, found nan"]
    with pytest.raises(ConfigError) as exc:
        check_run(prof, nom, "3wd", rate_hz=3.0)
    assert exc.value.problems[0].startswith("--rate: expected a number in [10, 1000] Hz")


def test_torque_option_within_the_setup_limit(cli, tmp_path):
    code, _out, err = cli("run", "--plant", "sim", "--fast", "--ctrl", "open-loop", "--torque-nm", "90",
                          "--no-input", "--out", str(tmp_path / "never"))
    assert code == 2 and "--torque-nm: expected a torque within ±54 Nm (the 3wd torque limit), found 90" in err


# --- YAML loading --------------------------------------------------------------------------------


def test_duplicate_key_is_refused_naming_both_lines(tmp_path, cli):
    text = NOM.read_text().replace("duration_s: 20.0\n", "duration_s: 20.0\nduration_s: 2000.0\n")
    path = tmp_path / "dup.yaml"
    path.write_text(text)
    first = text.splitlines().index("duration_s: 20.0") + 1
    (line,) = refusal(load_scenario, path)
    assert line == f"{path}: duration_s: expected each key once in a mapping, found it twice, at lines " \
                   f"{first} and {first + 1}"
    check_refuses(cli, str(path))


def test_nested_duplicate_key_names_its_path(tmp_path):
    text = BUILTIN_PROFILE.read_text().replace("  mass_kg: {value: 120.0,", "  mass_kg: {value: 1.0, source: "
                                               "\"estimate: x\"}\n  mass_kg: {value: 120.0,")
    path = tmp_path / "dup.yaml"
    path.write_text(text)
    (line,) = refusal(load_profile, path)
    assert line.startswith(f"{path}: crawler.mass_kg: expected each key once")


@pytest.mark.timeout(30)  # before: over a minute and a gigabyte
def test_alias_bomb_is_refused_fast_with_one_line(tmp_path, cli):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\nschema_version: 1\n")
    (line,) = refusal(load_scenario, path)
    assert f"expected at most {MAX_NODES} values once aliases are expanded" in line
    check_refuses(cli, str(path))


def test_recursive_alias_is_refused(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text("schema_version: 1\nname: &n [1, *n]\n")
    (line,) = refusal(load_scenario, path)
    assert "recursive alias" in line or "levels deep" in line


def test_a_few_aliases_still_work(tmp_path):
    text = NOM.read_text().replace("duration_s: 20.0", "duration_s: &d 20.0").replace(
        "reference_rad_s: 0.05", "reference_rad_s: 0.05\nx_unused: *d")
    path = tmp_path / "alias.yaml"
    path.write_text(text)
    (line,) = refusal(load_scenario, path)  # the alias itself is fine; the extra key is the problem
    assert "x_unused: unknown key" in line


def test_non_utf8_bytes_are_one_line_with_the_byte_offset(tmp_path, cli):
    data = NOM.read_bytes()
    at = data.index(b"Nominal")
    path = tmp_path / "latin1.yaml"
    path.write_bytes(data[:at] + b"\xe9" + data[at:])
    (line,) = refusal(load_scenario, path)
    assert line == f"{path}: byte {at}: expected UTF-8 text, found byte 0xe9"
    check_refuses(cli, str(path))


def test_control_character_is_one_line(tmp_path):
    path = tmp_path / "nul.yaml"
    path.write_bytes(NOM.read_bytes().replace(b"Nominal", b"Nom\x00inal"))
    (line,) = refusal(load_scenario, path)
    assert line.startswith(f"{path}: line 3: expected printable YAML text, found the character")


@pytest.mark.parametrize("text", ["[" * 5000 + "]" * 5000, "a:\n" + "".join(" " * i + "a:\n" for i in range(1, 200))])
def test_deep_nesting_is_one_line_not_a_traceback(tmp_path, cli, text):
    path = tmp_path / "deep.yaml"
    path.write_text(text)
    (line,) = refusal(load_scenario, path)
    assert f"expected nesting at most {MAX_DEPTH} levels deep" in line
    check_refuses(cli, str(path))


def test_huge_integer_is_one_line(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text(NOM.read_text().replace("duration_s: 20.0", "duration_s: " + "9" * 5000))
    (line,) = refusal(load_scenario, path)
    assert "\n" not in line and len(line) < 400


def test_oversized_file_is_refused(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text(NOM.read_text() + "#" * MAX_FILE_BYTES)
    (line,) = refusal(load_scenario, path)
    assert f"expected at most {MAX_FILE_BYTES} bytes" in line


def test_a_directory_is_named_as_such(tmp_path, cli):
    folder = tmp_path / "profiles.yaml"
    folder.mkdir()
    for arg in (str(folder), str(tmp_path)):
        code, _out, err = cli("check", arg)
        assert code == 2 and "is a directory" in err and "not found" not in err
    with pytest.raises(ConfigError) as exc:
        load_profile(folder)
    assert "is a directory" in exc.value.problems[0]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
@pytest.mark.timeout(30)
def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError) as exc:
        load_scenario(fifo)
    assert "is not a regular file" in exc.value.problems[0]


def test_a_whole_mapping_is_never_printed(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["crawler"]["mass_kg"].update(
        value={"a": 1, "b": 2, "c": "x" * 500}))
    line = one_refusal(load_profile, path, "crawler.mass_kg.value")
    assert line.endswith("found a mapping with 3 keys")


def test_newline_in_a_key_stays_on_one_line(tmp_path):
    path = tmp_path / "nl.yaml"
    path.write_text(NOM.read_text() + '"bad\\nkey": 1\n')
    (line,) = refusal(load_scenario, path)
    assert "bad\\nkey: unknown key" in line and "\n" not in line


def test_record_hash_is_of_the_bytes_validated(tmp_path):
    import hashlib

    path = tmp_path / "nom.yaml"
    path.write_bytes(NOM.read_bytes())
    assert load_scenario(path).sha256 == hashlib.sha256(NOM.read_bytes()).hexdigest()


def test_bus_load_rule_matches_the_protocol_layer():
    from crawlerbench.config.protocol_rules import bus_load
    from crawlerbench.protocol.busload import bus_load as protocol_bus_load

    for rate, bitrate, imu in ((50, 1_000_000, 43.0), (500, 250_000, 100.0), (1000, 1_000_000, 0.0)):
        assert bus_load(rate, bitrate, imu) == pytest.approx(protocol_bus_load(rate, bitrate, imu))


def test_loop_rate_the_profiles_bus_cannot_carry_is_refused_by_check(tmp_path):
    path = mutated(tmp_path, BUILTIN_PROFILE, lambda d: d["can"]["bitrate"].update(value=50_000))
    line = one_refusal(load_profile, path, "controllers.rate_hz.value")
    assert "of a 0.05 Mbit/s bus" in line


@pytest.mark.parametrize(("path", "key"), [(("can", "imu"), "sign"), ((), "schema_version")])
def test_true_is_not_the_number_one(tmp_path, path, key):
    def mutate(d):
        node = d
        for k in path:
            node = node[k]
        node[key] = True
    line = one_refusal(load_profile, mutated(tmp_path, BUILTIN_PROFILE, mutate), ".".join((*path, key)))
    assert line.endswith("found true")
