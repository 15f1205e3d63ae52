"""Which CAN bus to open, resolved the way python-can users expect.

Precedence per key: command line > environment (CAN_INTERFACE / CAN_CHANNEL / CAN_BITRATE, extra keys
from the JSON in CAN_CONFIG) > python-can config file ([default] section of ~/can.conf, ~/.canrc, ...)
> the profile's ``can:`` defaults. ``BusSettings`` records the values used and where each came from,
so a trial record can say exactly which bus it ran on.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from configparser import Error as ConfigParserError
from dataclasses import dataclass, field
from typing import Any

from can.util import CONFIG_FILES, cast_from_string, load_file_config

from ..errors import InputError

ENV_KEYS = {"interface": "CAN_INTERFACE", "channel": "CAN_CHANNEL", "bitrate": "CAN_BITRATE"}


class BusSettingsError(InputError, ValueError):
    """A bus setting that cannot be used (bad CAN_CONFIG JSON, a non-numeric bitrate, ...)."""


@dataclass(frozen=True)
class BusSettings:
    """The bus actually used: interface, channel, bitrate, extra python-can keys, and each one's origin."""

    interface: str
    channel: str
    bitrate: int | None
    extra: dict[str, Any] = field(default_factory=dict)
    origin: dict[str, str] = field(default_factory=dict)

    def bus_kwargs(self) -> dict[str, Any]:
        kwargs: dict[str, Any] = dict(self.extra)
        kwargs.update(interface=self.interface, channel=self.channel)
        if self.bitrate is not None:
            kwargs["bitrate"] = self.bitrate
        return kwargs

    def describe(self) -> str:
        rate = f" @ {self.bitrate} bit/s" if self.bitrate else ""
        return f"{self.interface}:{self.channel}{rate}"


def _env_layer(env: Mapping[str, str]) -> dict[str, Any]:
    layer: dict[str, Any] = {}
    raw = env.get("CAN_CONFIG")
    if raw:
        try:
            parsed = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise BusSettingsError(f"env CAN_CONFIG: expected a JSON object, found invalid JSON ({exc.msg})") from None
        if not isinstance(parsed, dict):
            raise BusSettingsError(f"env CAN_CONFIG: expected a JSON object, found {type(parsed).__name__}")
        layer.update(parsed)
    for key, var in ENV_KEYS.items():
        if env.get(var):
            layer[key] = env[var]
    return layer


def _file_layer(config_files: Sequence[str] | None) -> tuple[dict[str, Any], str]:
    files = list(config_files) if config_files is not None else list(CONFIG_FILES)
    found = [f for f in files if os.path.isfile(os.path.expanduser(f))]
    if not found:
        return {}, ""
    layer: dict[str, Any] = {}
    for f in reversed(found):  # ConfigParser semantics: later files override earlier ones
        try:
            layer.update({k: cast_from_string(v) for k, v in load_file_config(os.path.expanduser(f)).items()})
        except ConfigParserError as exc:
            raise BusSettingsError(f"{f}: not a valid python-can config file ({type(exc).__name__})") from None
    if "bustype" in layer and "interface" not in layer:
        layer["interface"] = layer.pop("bustype")
    layer.pop("bustype", None)
    return layer, ", ".join(found)


def _as_bitrate(value: Any, origin: str) -> int:
    try:
        rate = int(str(value).strip())
    except ValueError:
        raise BusSettingsError(f"{origin}: bitrate: expected an integer in bit/s, found {value!r}") from None
    if rate <= 0:
        raise BusSettingsError(f"{origin}: bitrate: expected a positive integer in bit/s, found {rate}")
    return rate


def resolve_bus_settings(
    interface: str | None = None,
    channel: str | None = None,
    bitrate: int | None = None,
    *,
    default_interface: str = "socketcan",
    default_channel: str = "can0",
    default_bitrate: int | None = None,
    env: Mapping[str, str] | None = None,
    config_files: Sequence[str] | None = None,
) -> BusSettings:
    """Resolve each key by command line > env > config file > profile default (see module doc)."""
    env = os.environ if env is None else env
    env_layer = _env_layer(env)
    file_layer, file_names = _file_layer(config_files)
    cli_values = (("interface", interface), ("channel", channel), ("bitrate", bitrate))
    cli_layer = {k: v for k, v in cli_values if v is not None}
    default_layer = {"interface": default_interface, "channel": default_channel, "bitrate": default_bitrate}
    layers = [
        ("command line", cli_layer),
        ("env", env_layer),
        (f"config file {file_names}", file_layer),
        ("profile", default_layer),
    ]
    values: dict[str, Any] = {}
    origin: dict[str, str] = {}
    for name, layer in layers:
        for key, value in layer.items():
            if key not in values and value is not None:
                values[key] = value
                origin[key] = name if name != "env" else f"env {ENV_KEYS.get(key, 'CAN_CONFIG')}"
    iface = str(values.pop("interface"))
    chan = str(values.pop("channel"))
    rate_raw = values.pop("bitrate", None)
    rate = None if rate_raw is None else _as_bitrate(rate_raw, origin.get("bitrate", "bitrate"))
    return BusSettings(interface=iface, channel=chan, bitrate=rate, extra=values, origin=origin)
