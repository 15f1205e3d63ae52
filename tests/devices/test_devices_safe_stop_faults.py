"""The safe stop cannot be cut short (issue 12): one drive's failing step never skips another drive's,
and no received frame, however malformed, can make a stop step or a notifier callback raise."""

from __future__ import annotations

import struct
import time

import pytest
from devices_peer import wait_until

from crawlerbench.protocol import cobid

pytestmark = pytest.mark.timeout(30)

SOD = 0x40


def _stream(bench, cycles: int = 5) -> None:
    for _ in range(cycles):
        bench.cycle([30.0, 30.0, 30.0])
        time.sleep(bench.period_s)


def test_a_corrupted_heartbeat_cannot_cut_the_safe_stop(make_peers, make_bench) -> None:
    """Seen: one corrupted heartbeat byte left canopen with an unknown NMT state, and its send_command
    raised KeyError in the safe stop: the stop ended after the first drive, with a traceback."""
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    _stream(bench)
    for node in (5, 6, 7):  # an operational heartbeat (0x05) with one byte flipped: state 0x33
        bench.network.notify(cobid.COB_HEARTBEAT + node, bytearray([0x05 ^ 0x36]), time.time())
    report = bench.safe_stop()
    assert report.errors == {} and report.all_confirmed, report
    for p in peers.drives.values():
        assert p.state == SOD and wait_until(lambda p=p: p.node.nmt.state == "PRE-OPERATIONAL")
        assert p.torques_applied[-1] == 0


def test_every_drive_is_stopped_when_another_drives_steps_raise(make_peers, make_bench, monkeypatch) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    _stream(bench)
    d5, _d6, d7 = bench.drives

    def boom_key() -> None:
        raise KeyError(51)

    def boom_rpdo(now_s: float) -> int:
        raise ZeroDivisionError("odd")

    monkeypatch.setattr(d5, "enter_pre_operational", boom_key)
    monkeypatch.setattr(d7, "send_rpdo", boom_rpdo)
    report = bench.safe_stop()
    assert report.errors[5] == ["NMT pre-operational: KeyError: 51"]
    assert report.errors[7] == ["RPDO: ZeroDivisionError: odd"]  # recorded once, not once per period
    assert 6 not in report.errors
    assert report.confirmed == {5: True, 6: True, 7: False}
    assert any("node 5: NMT pre-operational: KeyError" in p for p in report.problems)
    assert peers.drives[5].state == SOD and peers.drives[6].state == SOD  # the others were not skipped
    assert wait_until(lambda: peers.drives[6].node.nmt.state == "PRE-OPERATIONAL")
    assert wait_until(lambda: peers.drives[7].node.nmt.state == "PRE-OPERATIONAL")  # node 7's later steps still ran


def test_malformed_frames_are_counted_never_raised(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    peers.send(cobid.COB_EMCY + 6, b"\x10\x43\x01")  # a 3-byte EMCY: still an emergency, counted
    peers.send(cobid.COB_HEARTBEAT + 7, b"")  # empty heartbeat
    peers.send(cobid.COB_HEARTBEAT + 7, b"\x05\x00")  # two-byte heartbeat
    peers.send(cobid.COB_TPDO[0] + 5, b"\x37\x16")  # TPDO1 of 2 bytes
    peers.send(cobid.COB_TPDO[1] + 6, struct.pack("<i", 1))  # TPDO2 of 4 bytes
    peers.send(bench.profile.can.imu.can_id, b"\x01")  # an IMU frame too short for its value
    assert wait_until(lambda: len(bench.malformed_frames()) == 5), bench.malformed_frames()
    counts = bench.malformed_frames()
    assert counts["node 6 EMCY"] == 1 and counts["node 7 heartbeat"] == 2
    assert counts["node 5 TPDO1"] == 1 and counts["node 6 TPDO2"] == 1 and counts["IMU"] == 1
    m = bench.cycle([0.0, 0.0, 0.0])
    assert any("EMCY 0x4310" in f for f in m.faults)  # the short EMCY was still acted on
    report = bench.safe_stop()
    assert report.all_confirmed and report.errors == {}
