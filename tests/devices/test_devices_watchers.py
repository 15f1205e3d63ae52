"""EMCY decoding, heartbeat timeouts and boot-up detection, the master heartbeat, IMU staleness.

These feed frames through ``Network.notify`` (what the notifier thread calls) with a fake clock.
"""

from __future__ import annotations

import canopen
import pytest

from crawlerbench.config import load_profile
from crawlerbench.devices.imu import Imu
from crawlerbench.devices.imu_codec import encode_rate
from crawlerbench.devices.watchers import EmcyWatcher, HeartbeatWatcher, MasterHeartbeat, decode_emcy, emcy_meaning


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.mark.parametrize(
    ("code", "meaning"),
    [(0x0000, "error reset"), (0x2310, "current"), (0x3210, "voltage"), (0x4310, "temperature"),
     (0x5113, "device hardware"), (0x6100, "device software"), (0x8130, "heartbeat"), (0x8120, "error passive"),
     (0x8180, "communication (CAN)"), (0x8611, "following error"), (0x8A00, "monitoring"), (0xFF01, "device specific"),
     (0x1000, "generic"), (0xA000, "unknown range")],
)
def test_emcy_meaning_by_range(code: int, meaning: str) -> None:
    assert meaning in emcy_meaning(code)


def test_decode_emcy_keeps_raw_code_register_and_manufacturer_bytes() -> None:
    e = decode_emcy(5, bytes([0x10, 0x32, 0x04, 1, 2, 3, 4, 5]), 1.0)
    assert e is not None and (e.code, e.register, e.manufacturer) == (0x3210, 0x04, b"\x01\x02\x03\x04\x05")
    assert "0x3210" in str(e) and "voltage" in str(e) and "node 5" in str(e)
    short = decode_emcy(6, bytes([0x30, 0x81, 0x11]), 1.0)  # canopen drops these silently; we don't
    assert short is not None and short.code == 0x8130 and short.manufacturer == bytes(5)
    assert decode_emcy(6, b"\x01", 1.0) is None


def test_emcy_watcher_collects_per_node() -> None:
    net = canopen.Network()
    w = EmcyWatcher(net, [5, 6], clock=Clock())
    net.notify(0x85, bytearray(b"\x10\x32\x04\x00\x00\x00\x00\x00"), 0.0)
    net.notify(0x87, bytearray(b"\x10\x32\x04\x00\x00\x00\x00\x00"), 0.0)  # not watched
    events = w.drain()
    assert [(e.node_id, e.code) for e in events] == [(5, 0x3210)] and w.drain() == []


def test_heartbeat_timeout_per_node() -> None:
    net, clock = canopen.Network(), Clock()
    w = HeartbeatWatcher(net, {5: 0.3, 6: 0.3}, clock=clock)
    assert w.check(clock.t + 10) == []  # not armed: nothing is a fault yet
    w.arm()
    for _ in range(3):
        clock.t += 0.1
        net.notify(0x705, bytearray(b"\x05"), 0.0)
        net.notify(0x706, bytearray(b"\x05"), 0.0)
    assert w.check(clock.t + 0.29) == []
    clock.t += 0.1
    net.notify(0x705, bytearray(b"\x05"), 0.0)  # node 6 goes silent
    assert w.check(clock.t + 0.25) == []  # overdue once: confirmed at the next check
    faults = w.check(clock.t + 0.27)
    assert len(faults) == 1 and "node 6: heartbeat lost" in faults[0]
    assert w.state[5] == 0x05


def test_a_late_master_does_not_call_a_live_node_lost() -> None:
    """The loop wakes 0.4 s late: the heartbeat that came meanwhile is read only after the first check."""
    net, clock = canopen.Network(), Clock()
    w = HeartbeatWatcher(net, {5: 0.3}, clock=clock)
    w.arm()
    net.notify(0x705, bytearray(b"\x05"), 0.0)
    clock.t += 0.4
    assert w.check(clock.t) == []  # overdue by the clock, not yet confirmed
    net.notify(0x705, bytearray(b"\x05"), 0.0)  # the notifier catches up
    clock.t += 0.02
    assert w.check(clock.t) == []
    clock.t += 0.4  # now silent for real: overdue twice
    assert w.check(clock.t) == [] and len(w.check(clock.t + 0.02)) == 1


def test_boot_up_mid_run_is_a_fault_but_not_before_arming() -> None:
    net, clock = canopen.Network(), Clock()
    w = HeartbeatWatcher(net, {5: 1.0}, clock=clock)
    net.notify(0x705, bytearray(b"\x00"), 0.0)
    w.arm()
    assert w.check(clock.t) == [] and w.bootups[5] == 1
    net.notify(0x705, bytearray(b"\x00"), 0.0)
    assert any("rebooted" in f for f in w.check(clock.t))


def test_master_heartbeat_is_sent_by_poll_at_its_period() -> None:
    sent: list[tuple[int, bytes]] = []
    hb = MasterHeartbeat(lambda cid, data: sent.append((cid, data)), node_id=1, period_s=0.1)
    times = [0.0, 0.02, 0.09, 0.1, 0.15, 0.2, 0.95, 0.97, 1.05]
    fired = [t for t in times if hb.poll(t)]
    assert fired == [0.0, 0.1, 0.2, 0.95, 1.05]  # no burst after the stall between 0.2 and 0.95
    assert sent[0] == (0x701, b"\x05")


def test_imu_staleness_watchdog() -> None:
    prof = load_profile().doc
    net, clock = canopen.Network(), Clock()
    imu = Imu(net, prof.can.imu, stale_s=0.2, clock=clock)
    r = imu.read(clock.t)
    assert r.stale and r.samples == 0
    [(cid, data)] = encode_rate(prof.can.imu, -0.25, 0.0)
    net.notify(cid, bytearray(data), 0.0)
    assert imu.read(clock.t + 0.1).rate_rad_s == pytest.approx(-0.25, abs=1e-4)
    assert not imu.read(clock.t + 0.19).stale
    assert imu.read(clock.t + 0.21).stale
