"""Which bus is opened: command line > env > python-can config file > profile default."""

from __future__ import annotations

from pathlib import Path

import pytest

from crawlerbench.bus import BusSettingsError, resolve_bus_settings


def _conf(tmp_path: Path, text: str) -> list[str]:
    p = tmp_path / "can.conf"
    p.write_text(text)
    return [str(p)]


PROFILE = {"default_interface": "socketcan", "default_channel": "can0", "default_bitrate": 1_000_000}


def test_profile_default_when_nothing_else(tmp_path: Path) -> None:
    s = resolve_bus_settings(env={}, config_files=[str(tmp_path / "absent.conf")], **PROFILE)
    assert (s.interface, s.channel, s.bitrate) == ("socketcan", "can0", 1_000_000)
    assert s.origin == {"interface": "profile", "channel": "profile", "bitrate": "profile"}


def test_config_file_beats_profile(tmp_path: Path) -> None:
    files = _conf(tmp_path, "[default]\ninterface = virtual\nchannel = filechan\nbitrate = 500000\nfd = True\n")
    s = resolve_bus_settings(env={}, config_files=files, **PROFILE)
    assert (s.interface, s.channel, s.bitrate) == ("virtual", "filechan", 500_000)
    assert s.extra == {"fd": True}
    assert s.origin["channel"].startswith("config file")


def test_env_beats_config_file(tmp_path: Path) -> None:
    files = _conf(tmp_path, "[default]\ninterface = virtual\nchannel = filechan\nbitrate = 500000\n")
    env = {"CAN_CHANNEL": "envchan", "CAN_BITRATE": "250000"}
    s = resolve_bus_settings(env=env, config_files=files, **PROFILE)
    assert (s.interface, s.channel, s.bitrate) == ("virtual", "envchan", 250_000)
    assert s.origin["channel"] == "env CAN_CHANNEL" and s.origin["interface"].startswith("config file")


def test_env_can_config_json_adds_keys_below_explicit_vars(tmp_path: Path) -> None:
    env = {"CAN_CONFIG": '{"channel": "jsonchan", "receive_own_messages": true}', "CAN_CHANNEL": "envchan"}
    s = resolve_bus_settings(env=env, config_files=[], **PROFILE)
    assert s.channel == "envchan" and s.extra == {"receive_own_messages": True}


def test_command_line_beats_everything(tmp_path: Path) -> None:
    files = _conf(tmp_path, "[default]\ninterface = pcan\nchannel = PCAN_USBBUS1\nbitrate = 500000\n")
    env = {"CAN_INTERFACE": "kvaser", "CAN_CHANNEL": "0", "CAN_BITRATE": "250000"}
    s = resolve_bus_settings("virtual", "clichan", 125_000, env=env, config_files=files, **PROFILE)
    assert (s.interface, s.channel, s.bitrate) == ("virtual", "clichan", 125_000)
    assert set(s.origin.values()) == {"command line"}
    assert s.bus_kwargs() == {"interface": "virtual", "channel": "clichan", "bitrate": 125_000}


def test_legacy_bustype_key_in_config_file(tmp_path: Path) -> None:
    files = _conf(tmp_path, "[default]\nbustype = virtual\nchannel = x\n")
    assert resolve_bus_settings(env={}, config_files=files, **PROFILE).interface == "virtual"


@pytest.mark.parametrize(
    ("env", "needle"),
    [
        ({"CAN_CONFIG": "{nope"}, "CAN_CONFIG"),
        ({"CAN_CONFIG": "[1]"}, "JSON object"),
        ({"CAN_BITRATE": "fast"}, "bitrate"),
    ],
)
def test_bad_settings_are_one_line_errors(env: dict[str, str], needle: str) -> None:
    with pytest.raises(BusSettingsError) as err:
        resolve_bus_settings(env=env, config_files=[], **PROFILE)
    assert needle in str(err.value) and "\n" not in str(err.value)
