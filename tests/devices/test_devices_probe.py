"""`probe`: what is on the bus, and exit codes 0 (complete) / 1 (incomplete) / 3 (no bus)."""

from __future__ import annotations

import json
import threading

import pytest
from typer.testing import CliRunner

from crawlerbench.bus import BusSettings, connect_network
from crawlerbench.cli.app import app
from crawlerbench.devices.probe import probe

pytestmark = pytest.mark.timeout(20)


class _ImuDuringProbe:
    """The fake IMU sends a sample every 20 ms while the probe listens."""

    def __init__(self, peers) -> None:
        self.peers = peers
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.wait(0.02):
            self.peers.emit_imu()

    def join(self) -> None:
        self.stop.set()
        self.thread.join(1.0)


def _imu_during_probe(peers) -> _ImuDuringProbe:
    return _ImuDuringProbe(peers)


def test_probe_finds_drives_and_imu(make_peers, channel: str, profile) -> None:
    peers = make_peers()
    for d in peers.drives.values():
        d.node.nmt.start_heartbeat(50)
    net = connect_network(BusSettings("virtual", channel, None))
    try:
        timer = _imu_during_probe(peers)
        result = probe(net, profile, timeout_s=0.4)
        timer.join()
    finally:
        net.disconnect()
    by_id = {n.node_id: n for n in result.nodes}
    assert result.complete, result.missing
    for n in (5, 6, 7):
        node = by_id[n]
        assert node.kind == "EPOS4" and node.vendor_id == 0xFB and node.product_code == 0x65520000
        assert node.revision == 0x01700000 and node.nmt_state == "PRE-OPERATIONAL" and node.matches
    assert by_id[120].kind == "IMU" and by_id[120].matches
    assert set(by_id) == {5, 6, 7, 120}


def test_probe_flags_a_wrong_product(make_peers, channel: str, profile) -> None:
    make_peers(product_code=0x12345678, imu=False)
    net = connect_network(BusSettings("virtual", channel, None))
    try:
        result = probe(net, profile, timeout_s=0.2)
    finally:
        net.disconnect()
    assert not result.complete
    assert any("node 5" in m and "product 0x12345678, expected 0x65520000" in m for m in result.missing)


def test_cli_probe_exit_1_when_a_drive_is_missing(make_peers, channel: str) -> None:
    make_peers(node_ids=(5, 7), imu=False)
    result = CliRunner().invoke(app, ["probe", "-i", "virtual", "-c", channel, "--json", "--timeout", "0.3"])
    assert result.exit_code == 1, result.output
    doc = json.loads(result.stdout)
    assert not doc["complete"] and doc["bus"]["channel"] == channel
    assert doc["bus"]["origin"]["channel"] == "command line"
    assert any("node 6" in m for m in doc["missing"]) and any("node 120" in m for m in doc["missing"])
    assert {n["node_id"] for n in doc["nodes"]} == {5, 7}


def test_cli_probe_exit_0_table_when_complete(make_peers, channel: str) -> None:
    peers = make_peers()
    timer = _imu_during_probe(peers)
    result = CliRunner().invoke(app, ["probe", "-i", "virtual", "-c", channel, "--timeout", "0.4"])
    timer.join()
    assert result.exit_code == 0, result.output
    assert "EPOS4" in result.stdout and "all profile nodes present" in result.stdout


def test_cli_probe_rejects_bad_timeout() -> None:
    result = CliRunner().invoke(app, ["probe", "-i", "virtual", "-c", "x", "--timeout", "0"])
    assert result.exit_code == 2 and "--timeout" in result.output
