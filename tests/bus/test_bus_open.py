"""A bus that cannot be opened is a one-line BusOpenError (exit 3 in the CLI), never a traceback."""

from __future__ import annotations

import socket

import can
import pytest
from typer.testing import CliRunner

from crawlerbench.bus import BusOpenError, BusSettings, open_bus
from crawlerbench.cli.app import app


def _kernel_has_can() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        return True
    except (OSError, AttributeError):
        return False


@pytest.mark.timeout(10)
def test_missing_socketcan_channel_is_a_clear_error() -> None:
    with pytest.raises(BusOpenError) as err:
        open_bus(BusSettings("socketcan", "can9", None))
    text = str(err.value)
    assert "-i socketcan -c can9" in text and "\n" not in text
    if not _kernel_has_can():
        assert "errno 97" in text and "no SocketCAN support" in text
    else:
        assert "no such network interface" in text


def test_unknown_interface() -> None:
    with pytest.raises(BusOpenError, match="interface not available"):
        open_bus(BusSettings("no-such-iface", "x", None))


def test_virtual_bus_opens_on_its_channel_and_carries_frames() -> None:
    """Two buses opened with the same settings share the channel: a frame sent on one arrives on the other."""
    settings = BusSettings("virtual", "cb-bus-open-test", 1_000_000)
    sender, receiver = open_bus(settings), open_bus(settings)
    other = open_bus(BusSettings("virtual", "cb-bus-open-other", 1_000_000))
    try:
        assert sender.channel_info and "cb-bus-open-test" in str(sender.channel_info)
        sender.send(can.Message(arbitration_id=0x705, data=[0x7F], is_extended_id=False))
        got = receiver.recv(timeout=2.0)
        assert got is not None and got.arbitration_id == 0x705 and bytes(got.data) == b"\x7f"
        assert other.recv(timeout=0.05) is None  # another channel is another bus
    finally:
        for bus in (sender, receiver, other):
            bus.shutdown()


@pytest.mark.timeout(20)
def test_cli_maps_bus_open_error_to_exit_3() -> None:
    result = CliRunner().invoke(app, ["probe", "-i", "socketcan", "-c", "can9", "--timeout", "0.1"])
    assert result.exit_code == 3, result.output
    assert "can9" in result.output and "Traceback" not in result.output


def test_cli_bad_env_config_is_exit_2() -> None:
    result = CliRunner().invoke(app, ["probe", "-i", "virtual"], env={"CAN_CONFIG": "{bad"})
    assert result.exit_code == 2 and "CAN_CONFIG" in result.output
