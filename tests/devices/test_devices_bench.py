"""The bench against fake EPOS4 peers on a virtual bus: bring-up in CST, streaming, stop, faults."""

from __future__ import annotations

import math
import struct
import time

import can
import pytest
from devices_peer import wait_until

from crawlerbench.bus import BusSettings
from crawlerbench.devices.bench import Bench, BringUpError, cycle_ms_for
from crawlerbench.devices.cia402 import State
from crawlerbench.devices.epos4 import DriveError, DriveMismatchError
from crawlerbench.protocol import objects as od
from crawlerbench.protocol import pdo

pytestmark = pytest.mark.timeout(20)

OE, SOD, QSA = 0x27, 0x40, 0x07


def _u(peer, index: int, sub: int, fmt: str) -> int:
    return struct.unpack(fmt, peer.node.get_data(index, sub))[0]


def _run(bench: Bench, torques: list[float], cycles: int):
    m = None
    for _ in range(cycles):
        m = bench.cycle(torques)
        time.sleep(bench.period_s)
    return m


def test_bring_up_configures_and_enables_every_drive_in_cst(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    for n, p in peers.drives.items():
        assert p.state == OE and p.node.nmt.state == "OPERATIONAL", n
        assert _u(p, od.MODES_OF_OPERATION, 0, "<b") == od.MODE_CST
        assert _u(p, od.INTERPOLATION_PERIOD, 1, "<B") == 10  # SYNC period ms at 100 Hz
        assert _u(p, od.PRODUCER_HEARTBEAT, 0, "<H") == 100
        assert _u(p, od.CONSUMER_HEARTBEAT, 1, "<I") == (1 << 16) | 300  # master node 1, 300 ms
        assert _u(p, od.ABORT_CONNECTION_OPTION, 0, "<h") == 3
        assert p._pdo_enabled(od.RPDO_COMM, od.RPDO_MAP, pdo.RPDO1)
        assert p._pdo_enabled(od.TPDO_COMM, od.TPDO_MAP, pdo.TPDO1)
        assert p._pdo_enabled(od.TPDO_COMM + 1, od.TPDO_MAP + 1, pdo.TPDO2)
        for k in (2, 3):
            assert _u(p, od.TPDO_COMM + k, 1, "<I") & 0x80000000
        for k in (1, 2, 3):
            assert _u(p, od.RPDO_COMM + k, 1, "<I") & 0x80000000
    assert all(d.ready_for_torque for d in bench.drives)


def test_torque_streams_in_per_mille_with_the_setup_limit(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    m = _run(bench, [10.0, -20.0, 100.0], 8)
    assert m is not None and m.ok, m.faults
    # 100 Nm is clamped to the 3wd limit of 54 Nm; 54 Nm is 1285.5 per mille, and rounding may never
    # take the command past the limit, so it goes down to 1285 (53.98 Nm)
    expected = [238, -476, int(54.0 / (0.085e-3 * 494.2))]
    assert list(m.command_permille) == expected
    for (n, p), want in zip(sorted(peers.drives.items()), expected, strict=True):
        assert p.rpdos[-1] == (0x0F, want, od.MODE_CST), n
        assert p.torques_applied[-1] == want
    assert m.torque_nm == pytest.approx([10.0, -20.0, 54.0], abs=0.03)
    assert m.wheel_speed_rad_s == pytest.approx([120 * 2 * math.pi / 60 / 494.2] * 3)
    assert m.wheel_angle_rad == pytest.approx([8192 / 4096 * 2 * math.pi / 494.2] * 3)
    assert m.crawler_rate_rad_s == pytest.approx(0.05, abs=1e-4) and not m.imu_stale
    assert not m.drive_stale.any()


def test_safe_stop_ends_every_drive_disabled_and_pre_operational(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    _run(bench, [30.0, 30.0, 30.0], 5)
    report = bench.safe_stop()
    assert report.all_confirmed, report
    for p in peers.drives.values():
        assert p.state == SOD and wait_until(lambda p=p: p.node.nmt.state == "PRE-OPERATIONAL")
        assert _u(p, od.CONSUMER_HEARTBEAT, 1, "<I") == 0  # the silent master leaves no heartbeat fault
        cws = [cw for cw, _t, _m in p.rpdos]
        assert 0x02 in cws and cws[-1] == 0x00  # quick stop, then disable voltage
        assert p.torques_applied[-1] == 0
        assert all(t == 0 for cw, t, _m in p.rpdos[cws.index(0x02):])  # no torque after the stop began


def test_2wd_leaves_drivetrain_2_disabled_with_zero_torque(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("2wd")
    bench.bring_up()
    m = _run(bench, [40.0, 40.0, 40.0], 5)
    assert m is not None and m.ok
    assert peers.drives[5].state == OE and peers.drives[7].state == OE
    assert peers.drives[6].state == SOD
    assert m.command_permille[1] == 0 and all(t == 0 for _cw, t, _m in peers.drives[6].rpdos)
    assert m.wheel_speed_rad_s[1] > 0  # the undriven wheel is still measured


def test_fault_at_start_is_reset_by_a_rising_edge(make_peers, make_bench) -> None:
    peers = make_peers()
    peers.drives[6].state = 0x08
    bench = make_bench("3wd")
    bench.bring_up()
    assert peers.drives[6].state == OE
    assert bench.drives[1].machine.fault_resets >= 1
    cws = [cw for cw, _t, _m in peers.drives[6].rpdos]
    i = cws.index(0x80)
    assert i == 0 or not cws[i - 1] & 0x80


def test_fault_mid_run_surfaces_the_emcy_and_stops_torque(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    _run(bench, [20.0, 20.0, 20.0], 3)
    peers.drives[5].inject_fault(code=0x3210, register=0x04)
    time.sleep(0.03)
    faults: list[str] = []
    emcys = []
    for _ in range(5):
        m = bench.cycle([20.0, 20.0, 20.0])
        faults.extend(m.faults)
        emcys.extend(m.emcy)
        time.sleep(bench.period_s)
    assert any("EMCY 0x3210" in f and "voltage" in f for f in faults), faults
    assert emcys and emcys[0].node_id == 5 and emcys[0].code == 0x3210 and emcys[0].register == 0x04
    assert any("node 5" in f and "left torque streaming" in f for f in faults)
    assert m.command_permille[0] == 0 and m.command_permille[1] != 0


def test_lost_heartbeat_is_detected_within_the_timeout(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    _run(bench, [0.0] * 3, 3)
    peers.drives[7].stop_heartbeat()
    stopped = time.monotonic()
    detected = None
    while time.monotonic() - stopped < 2.0:
        m = bench.cycle([0.0] * 3)
        if any("node 7: heartbeat lost" in f for f in m.faults):
            detected = time.monotonic()
            break
        time.sleep(bench.period_s)
    assert detected is not None
    last = bench.heartbeats.last_s[7]
    assert last is not None
    timeout_s = 0.3
    assert detected - last <= timeout_s + 3 * bench.period_s  # at the first cycle after the timeout
    assert detected - last > timeout_s
    assert not any("node 5" in f or "node 6" in f for f in m.faults)


def test_identity_mismatch_refuses_to_enable(make_peers, make_bench) -> None:
    peers = make_peers(rated_torque=90000)
    bench = make_bench("3wd")
    with pytest.raises(DriveMismatchError) as err:
        bench.bring_up()
    text = str(err.value)
    assert "node 5: 0x6076:00 motor rated torque µNm: expected 85000" in text and "found 90000" in text
    assert "refusing to enable" in text
    assert all(p.state == SOD and not p.rpdos for p in peers.drives.values())


def test_wrong_vendor_is_named(make_peers, make_bench) -> None:
    make_peers(vendor_id=0x1234)
    with pytest.raises(DriveMismatchError, match=r"0x1018:01 vendor ID: expected 0x000000FB .* found 0x00001234"):
        make_bench("3wd").bring_up()


def test_statusword_bit_12_is_not_needed_to_enable_but_a_persistent_drop_is_a_fault(make_peers, make_bench,
                                                                                   profile) -> None:
    """Bit 12's CST meaning on the EPOS4 is not confirmed: a drive that never sets it still enables; once
    streaming, a drop for a cycle is counted for the record and one that persists stops the run."""
    peers = make_peers()
    peers.drives[6].follow_bit12 = False
    bench = make_bench("3wd")
    bench.bring_up(timeout_s=2.0)
    ms = []
    for _ in range(profile.can.stale_cycles.value + 4):
        ms.append(bench.cycle([5.0] * 3))
        time.sleep(bench.period_s)
    assert any("node 6: statusword bit 12" in f and "clear for" in f for m in ms for f in m.faults)
    assert bench.wire_report()["bit12_drops"][6] >= 1 and bench.wire_report()["bit12_drops"][5] == 0


@pytest.mark.parametrize(("attr", "value", "needle"), [("report_mode", 9, "mode display 9, expected 10")])
def test_cst_not_confirmed_means_no_torque(make_peers, make_bench, attr: str, value: object, needle: str) -> None:
    peers = make_peers()
    setattr(peers.drives[6], attr, value)
    bench = make_bench("3wd")
    with pytest.raises(BringUpError, match=needle):
        bench.bring_up(timeout_s=0.5)
    assert all(t == 0 for _cw, t, _m in peers.drives[6].rpdos)


def test_stale_tpdo_is_a_fault(make_peers, make_bench, profile) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    _run(bench, [0.0] * 3, 3)
    peers.drives[6].silent = True
    n_cycles = profile.can.stale_cycles.value + 1
    ms = [bench.cycle([0.0] * 3) for _ in range(n_cycles + 1) if time.sleep(bench.period_s) is None]
    assert not ms[0].drive_stale[1]
    assert ms[-1].drive_stale[1] and any("node 6: no TPDO1" in f for f in ms[-1].faults)


@pytest.mark.timeout(10)
def test_absent_drive_times_out_with_a_message(make_peers, make_bench) -> None:
    make_peers(node_ids=(5, 6))
    bench = make_bench("3wd")
    start = time.monotonic()
    with pytest.raises(DriveError, match=r"node 7: SDO read 0x1000:00 \(device type\) failed"):
        bench.bring_up()
    assert time.monotonic() - start < 3.0


def test_silent_imu_blocks_bring_up(make_peers, make_bench) -> None:
    make_peers(imu=False)
    with pytest.raises(BringUpError, match=r"IMU: no sample at CAN ID 0x1F8"):
        make_bench("3wd").bring_up(timeout_s=0.4)


def test_undriven_drive_machine_state(make_peers, make_bench) -> None:
    make_peers()
    bench = make_bench("1wd")
    bench.bring_up()
    states = [d.machine.state for d in bench.drives]
    assert states == [State.SWITCH_ON_DISABLED, State.OPERATION_ENABLED, State.SWITCH_ON_DISABLED]


def test_rate_needs_whole_millisecond_period() -> None:
    assert cycle_ms_for(50) == 20 and cycle_ms_for(1000) == 1
    with pytest.raises(ValueError, match="43 Hz"):
        cycle_ms_for(43)


def test_split_write_wait_read_gives_this_syncs_answer(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    bench.write([10.0, 0.0, -10.0])
    assert bench.wait_responses(0.5)
    m = bench.read()
    assert m.ok and m.torque_nm == pytest.approx([10.0, 0.0, -10.0], abs=0.03)  # answered this SYNC
    assert bench.drive_states() == ["operation enabled"] * 3
    peers.drives[7].silent = True
    bench.write([0.0] * 3)
    start = time.monotonic()
    assert not bench.wait_responses(0.05)
    assert time.monotonic() - start < 0.5


def test_torque_shape_is_checked(make_peers, make_bench) -> None:
    make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    m = bench.cycle([[1.0, 2.0, 3.0]])  # a controller's (1, 3) output is accepted
    assert m.ok
    with pytest.raises(ValueError, match="expected 3 wheel torques"):
        bench.cycle([1.0, 2.0])


def test_imu_watchdog_counts_cycles_so_a_late_master_does_not_blame_the_imu(make_peers, make_bench) -> None:
    peers = make_peers()
    bench = make_bench("3wd")
    bench.bring_up()
    _run(bench, [0.0] * 3, 3)
    limit = bench._imu_stale_cycles
    assert limit == math.ceil(bench.imu.stale_s * bench.rate_hz)  # 0.2 s at the bench's rate
    # the master itself stalls for longer than imu_stale_s (GC, a busy CPU): the IMU is not at fault
    time.sleep(2.5 * bench.imu.stale_s)
    m = bench.cycle([0.0] * 3)
    assert m.imu_age_s > bench.imu.stale_s and not m.imu_stale and m.ok, m.faults
    # a silent IMU is caught once it has had `limit` cycles to speak
    _run(bench, [0.0] * 3, 2)
    peers.imu_silent = True
    time.sleep(0.05)
    ms = [bench.cycle([0.0] * 3) for _ in range(limit + 2) if time.sleep(bench.period_s) is None]
    assert not any(x.imu_stale for x in ms[: limit - 1])
    # the last sample may have come in before or after the first of these reads: stale after limit + 1 or + 2
    assert ms[-1].imu_stale and any(f.startswith((f"IMU: no sample for {limit + 1} cycles",
                                                  f"IMU: no sample for {limit + 2} cycles")) for f in ms[-1].faults)


def test_rpdo_order_is_confirmed_on_a_bus_that_echoes_own_frames(make_peers, channel, profile, tmp_path) -> None:
    """SocketCAN with receive_own_messages echoes each frame once sent (python-can's virtual bus does the
    same): the SYNC waits for the RPDOs' echoes; without the echo the record says the order is unchecked.
    The trace holds each frame the master sent once (T), never its echo as well."""
    make_peers()
    settings = BusSettings("virtual", channel, None, extra={"receive_own_messages": True})
    with Bench.open(settings, profile, "3wd", rate_hz=100.0, trace_path=tmp_path / "trace.log") as bench:
        bench.bring_up()
        _run(bench, [1.0] * 3, 10)
        order = bench.wire_report()["rpdo_order"]
        assert order["checked"] and order["cycles"] >= 10 and order["late"] <= order["cycles"] // 2
    with can.LogReader(str(tmp_path / "trace.log")) as reader:
        frames = list(reader)
    own = [m for m in frames if m.arbitration_id == 0x080 or 0x205 <= m.arbitration_id <= 0x207]
    assert own and all(not m.is_rx for m in own), "an echo of the master's own frame was traced as received"
    assert any(m.is_rx for m in frames if m.arbitration_id == 0x185)  # the drives' TPDOs are there, as R
    with Bench.open(BusSettings("virtual", channel, None), profile, "3wd", rate_hz=100.0) as bench:
        assert bench.wire_report()["rpdo_order"] == {"checked": False, "why": bench.rpdo_order["why"]}
        assert "not confirmed" in bench.rpdo_order["why"]


def test_master_heartbeat_continues_between_bring_up_and_the_first_cycle(make_peers, make_bench, profile) -> None:
    peers = make_peers()
    seen: list[float] = []
    peers.network.subscribe(0x700 + profile.can.master_node_id.value, lambda *a: seen.append(time.monotonic()))
    bench = make_bench("3wd")
    bench.bring_up()
    before = len(seen)
    time.sleep(3 * profile.can.master_heartbeat_ms.value / 1000.0)  # the runner sets up; no cycle yet
    assert len(seen) >= before + 2
    _run(bench, [0.0] * 3, 2)  # the loop took over: the hand-over thread has stopped
    assert not any(t.name == "bench-heartbeat-handover" and t.is_alive() for t in __import__("threading").enumerate())
