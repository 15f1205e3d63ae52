"""`probe`: what is on the bus, and exit codes 0 (complete) / 1 (incomplete) / 3 (no bus)."""

from __future__ import annotations

import errno
import json
import threading

import can
import pytest
from full_queue_bus import FullQueueBus
from full_queue_bus import virtual as full_queue_virtual
from typer.testing import CliRunner

from crawlerbench.bus import BenchNetwork, BusSettings, connect_network, pacing
from crawlerbench.bus import network as network_module
from crawlerbench.cli.app import app
from crawlerbench.devices.occupancy import nodes_answering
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


# ---- pacing for the transmit queue (SocketCAN txqueuelen 10: errno 105 on a burst) -----------------

def _network_on(bus: FullQueueBus) -> BenchNetwork:
    net = BenchNetwork(bus, BusSettings("virtual", "full-queue", 1_000_000))
    net.NOTIFIER_CYCLE = 0.05
    net.connect()
    return net


def _requests(bus: FullQueueBus) -> list[int]:
    """Node IDs sent the scan's SDO upload of 0x1000 (identity reads of 0x1018 left out), with repeats."""
    return sorted(m.arbitration_id - 0x600 for m in bus.sent
                  if 0x601 <= m.arbitration_id <= 0x67F and bytes(m.data[1:4]) == b"\x00\x10\x00")


def test_an_unpaced_burst_overflows_a_txqueuelen_10_queue(channel: str) -> None:
    bus = full_queue_virtual(channel, depth=10)
    try:
        with pytest.raises(can.CanOperationError) as info:
            for n in range(1, 128):
                bus.send(can.Message(arbitration_id=0x600 + n, data=bytes(8), is_extended_id=False))
        assert info.value.error_code == errno.ENOBUFS
    finally:
        bus.shutdown()


def test_probe_all_is_paced_for_a_txqueuelen_10_queue(make_peers, channel: str, profile) -> None:
    make_peers(imu=False)
    bus = full_queue_virtual(channel, depth=10, frame_s=135e-6)  # 1 Mbit/s worst-case frames
    net = _network_on(bus)
    try:
        result = probe(net, profile, timeout_s=0.3, all_ids=True)
    finally:
        net.disconnect()
    assert bus.refused == 0 and result.send_retries == 0
    assert _requests(bus) == list(range(1, 128)) and result.asked == list(range(1, 128))
    assert {n.node_id for n in result.nodes if n.kind == "EPOS4"} == {5, 6, 7}


def test_probe_retries_with_backoff_when_the_queue_is_full(make_peers, channel: str, profile) -> None:
    make_peers(imu=False)
    bus = full_queue_virtual(channel, depth=3, frame_s=0.002)  # drains slower than the pacing: must retry
    net = _network_on(bus)
    try:
        result = probe(net, profile, timeout_s=0.3, all_ids=True)
    finally:
        net.disconnect()
    assert result.send_retries > 0 and bus.refused >= result.send_retries  # identity reads retry too
    assert _requests(bus) == list(range(1, 128))  # every request went out exactly once
    assert {n.node_id for n in result.nodes if n.kind == "EPOS4"} == {5, 6, 7}


def test_probe_asks_only_the_profile_nodes_by_default(make_peers, channel: str, profile) -> None:
    make_peers(imu=False)
    bus = full_queue_virtual(channel)
    net = _network_on(bus)
    try:
        result = probe(net, profile, timeout_s=0.2)
    finally:
        net.disconnect()
    assert _requests(bus) == [5, 6, 7, 120] == result.asked


@pytest.mark.parametrize("code, text", [(errno.ENOBUFS, "transmit queue still full after 0.2 s"),
                                        (errno.ENETDOWN, "Network is down")])
def test_cli_probe_on_a_refusing_bus_is_one_line_exit_3(monkeypatch, channel: str, code: int, text: str) -> None:
    refusing = full_queue_virtual(channel, depth=0, error_code=code)
    monkeypatch.setattr(network_module, "open_bus", lambda settings: refusing)
    monkeypatch.setattr(pacing, "DEFAULT_RETRY_S", 0.2)
    result = CliRunner().invoke(app, ["probe", "-i", "virtual", "-c", channel, "--timeout", "0.1"])
    assert result.exit_code == 3, result.output
    assert "Traceback" not in result.output and isinstance(result.exception, SystemExit | None)
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0] and "node 5" in lines[0]


def test_occupancy_scan_is_paced_and_retried(make_peers, channel: str) -> None:
    make_peers(imu=False)
    bus = full_queue_virtual(channel, depth=2, frame_s=0.002)
    try:
        assert nodes_answering(bus, list(range(1, 40)), timeout_s=0.3) == [5, 6, 7]
    finally:
        bus.shutdown()
    assert bus.refused > 0 and _requests(bus) == list(range(1, 40))
