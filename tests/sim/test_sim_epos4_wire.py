"""A simulated EPOS4 on the virtual bus, seen from a master: identity, SDO rules, PDOs, NMT, heartbeat."""

from __future__ import annotations

import struct
import time

import pytest
from canopen.sdo import SdoAbortedError
from sim_helpers import capture, make_plant, master_network, remote, unique_channel, wait_until

from crawlerbench.protocol import cobid, pdo
from crawlerbench.protocol import objects as eo
from crawlerbench.sim.cia402 import State
from crawlerbench.sim.epos4_od import SIM_MARKER_TEXT, sim_serial

pytestmark = pytest.mark.timeout(20)


@pytest.fixture()
def bench(profile, nom):
    """(plant, master network, capture) on a fresh virtual channel; everything closed afterwards."""
    ch = unique_channel()
    net = master_network(ch)
    cap = capture(net)
    plant = make_plant(profile, nom, ch).start()
    yield plant, net, cap
    plant.stop()
    net.disconnect()


def nmt(net, cmd: int, node: int = 0) -> None:
    net.send_message(0, bytes([cmd, node]))


def sync(net, n: int = 1, gap_s: float = 0.01) -> None:
    for _ in range(n):
        net.send_message(cobid.COB_SYNC, b"")
        time.sleep(gap_s)


def test_boot_up_frames_and_identity_say_simulated(bench, profile):
    _plant, net, cap = bench
    assert wait_until(lambda: all(cap.ids(0x700 + n) for n in (5, 6, 7)))
    for n in (5, 6, 7):
        assert cap.ids(0x700 + n)[0][1] == b"\x00"  # boot-up
    node = remote(net, profile, 6)
    ident = profile.can.drive
    assert node.sdo[eo.DEVICE_TYPE].raw == ident.device_type.value
    assert node.sdo[eo.IDENTITY][1].raw == ident.vendor_id.value
    assert node.sdo[eo.IDENTITY][2].raw == ident.product_code.value
    assert node.sdo[eo.IDENTITY][4].raw == sim_serial(6)
    assert node.sdo[eo.SIM_MARKER].raw == SIM_MARKER_TEXT


def test_scaling_objects_match_profile(bench, profile):
    _, net, _ = bench
    node = remote(net, profile, 5)
    d = profile.can.drive
    assert node.sdo[eo.MOTOR_RATED_TORQUE].raw == d.motor_rated_torque_unm.value
    assert node.sdo[eo.MOTOR_DATA][1].raw == d.nominal_current_ma.value
    assert node.sdo[eo.MOTOR_DATA][5].raw == d.torque_constant_unm_per_a.value
    assert node.sdo[eo.AXIS_CONFIG][5].raw == d.encoder_increments_per_rev.value
    assert node.sdo[eo.SI_UNIT_VELOCITY].raw == d.velocity_unit.value
    limit_ma = node.sdo[eo.MOTOR_DATA][2].raw
    # the current limit lets the motor reach the profile's maximum wheel torque, not more than 1 mA beyond
    gear = profile.drive.gear_internal.value * profile.drive.gear_shaft.value
    max_nm = limit_ma / 1000 * d.torque_constant_unm_per_a.value * 1e-6 * gear
    assert profile.drive.torque_max_nm.value <= max_nm < profile.drive.torque_max_nm.value + 0.02
    assert node.sdo[eo.SUPPORTED_DRIVE_MODES].raw & (1 << (eo.MODE_CST - 1))
    assert node.sdo[eo.AXIS_CONFIG][eo.AXIS_CONFIG_MISC].raw == 0  # polarity object, normal
    assert node.sdo[eo.MAX_MOTOR_SPEED].raw > 0


def test_rated_torque_follows_the_motor_data_as_on_maxon_drives(bench, profile):
    _, net, _ = bench
    node = remote(net, profile, 6)
    node.sdo[eo.MOTOR_DATA][1].raw = 7350
    node.sdo[eo.MOTOR_DATA][5].raw = 18675
    assert node.sdo[eo.MOTOR_RATED_TORQUE].raw == 137261  # 7350 mA x 18675 µNm/A / 1000, whole µNm (maxon DCF)
    with pytest.raises(SdoAbortedError):
        node.sdo.upload(0x6072, 0)  # EPOS4 has no max torque object


def test_tpdo_record_has_no_event_timer_and_mapping_rules_hold(bench, profile):
    _, net, _ = bench
    node = remote(net, profile, 5)
    with pytest.raises(SdoAbortedError) as exc:
        node.sdo.download(eo.TPDO_COMM, 5, struct.pack("<H", 10))
    assert exc.value.code == 0x06090011  # sub-index does not exist
    with pytest.raises(SdoAbortedError):  # mapping while the PDO is valid
        node.sdo.download(eo.TPDO_MAP, 0, b"\x00")
    node.sdo.download(eo.TPDO_COMM, 1, struct.pack("<I", 0x80000185))
    with pytest.raises(SdoAbortedError):  # entries only after sub 0 = 0
        node.sdo.download(eo.TPDO_MAP, 1, struct.pack("<I", 0x60410010))
    node.sdo.download(eo.TPDO_MAP, 0, b"\x00")
    with pytest.raises(SdoAbortedError) as exc:  # not mappable
        node.sdo.download(eo.TPDO_MAP, 1, struct.pack("<I", 0x60760020))
    assert exc.value.code == 0x06040041
    with pytest.raises(SdoAbortedError):  # an RPDO cannot map a read-only object
        node.sdo.download(eo.RPDO_COMM, 1, struct.pack("<I", 0x80000205))
        node.sdo.download(eo.RPDO_MAP, 0, b"\x00")
        node.sdo.download(eo.RPDO_MAP, 1, struct.pack("<I", 0x60410010))


def _remap_tpdo1(node, entries: list[int], trans_type: int) -> None:
    node.sdo.download(eo.TPDO_COMM, 1, struct.pack("<I", 0x80000185))
    node.sdo.download(eo.TPDO_MAP, 0, b"\x00")
    for i, e in enumerate(entries, start=1):
        node.sdo.download(eo.TPDO_MAP, i, struct.pack("<I", e))
    node.sdo.download(eo.TPDO_MAP, 0, bytes([len(entries)]))
    node.sdo.download(eo.TPDO_COMM, 2, bytes([trans_type]))
    node.sdo.download(eo.TPDO_COMM, 1, struct.pack("<I", 0x185))


def test_remapping_is_honoured_and_tpdos_follow_sync(bench, profile):
    plant, net, cap = bench
    node = remote(net, profile, 5)
    _remap_tpdo1(node, [0x60640020, 0x60410010], trans_type=2)  # position, statusword; every 2nd SYNC
    sync(net, 3)
    assert not cap.ids(0x185) and not cap.ids(0x285), "no PDOs before NMT start"
    nmt(net, 0x01)
    assert wait_until(lambda: plant.drive(5).nmt_state == 5)
    sync(net, 10)
    assert wait_until(lambda: len(cap.ids(0x286)) == 10)
    time.sleep(0.05)
    t1 = cap.ids(0x185)
    assert len(t1) == 5  # transmission type 2: one TPDO1 every second SYNC
    assert all(len(d) == 6 for _, d in t1)
    _pos, sw = struct.unpack("<iH", t1[-1][1])
    assert sw & 0x4F == 0x40  # switch on disabled, statusword now at bytes 4..5
    assert len(cap.ids(0x285)) == 10 and len(cap.ids(0x287)) == 10  # default plan, type 1: one per SYNC
    assert len(cap.ids(0x186)) == 10 and all(len(d) == 5 for _, d in cap.ids(0x186))


def test_nmt_reset_node_boots_again_and_restores_defaults(bench, profile):
    plant, net, cap = bench
    node = remote(net, profile, 7)
    _remap_tpdo1(node, [0x60410010], trans_type=1)
    node.sdo[eo.PRODUCER_HEARTBEAT].raw = 50
    n_boot = len(cap.ids(0x707))
    nmt(net, 0x81, 7)
    assert wait_until(lambda: len([d for _, d in cap.ids(0x707) if d == b"\x00"]) > 1)
    assert len(cap.ids(0x707)) >= n_boot + 1
    assert plant.drive(7).nmt_state == 127
    assert node.sdo[eo.TPDO_MAP][0].raw == len(pdo.TPDO1)
    assert node.sdo[eo.PRODUCER_HEARTBEAT].raw == 0


def test_heartbeat_producer_period(bench, profile):
    _plant, net, cap = bench
    node = remote(net, profile, 6)
    node.sdo[eo.PRODUCER_HEARTBEAT].raw = 20
    t0 = time.monotonic()
    time.sleep(0.5)
    beats = [t for t, d in cap.ids(0x706) if t > t0 and d == bytes([127])]
    assert 20 <= len(beats) <= 27  # 25 expected at 20 ms
    nmt(net, 0x01, 6)
    time.sleep(0.1)
    assert cap.ids(0x706)[-1][1] == bytes([5])  # heartbeat carries the NMT state


def _enable_by_sdo(node) -> None:
    node.sdo[eo.MODES_OF_OPERATION].raw = eo.MODE_CST
    for cw in (0x06, 0x07, 0x0F):
        node.sdo[eo.CONTROLWORD].raw = cw


def test_torque_saturates_at_2000_permille_and_current_limit(bench, profile):
    plant, net, _ = bench
    node = remote(net, profile, 5)
    drive = plant.drive(5)
    node.sdo[eo.TARGET_TORQUE].raw = 500
    assert drive.applied_torque_permille == 0  # not enabled: no torque
    _enable_by_sdo(node)
    assert drive.cia.state == State.OPERATION_ENABLED
    assert node.sdo[eo.STATUSWORD].raw & 0x106F == 0x1027  # enabled, bit 12 set in CST
    assert drive.applied_torque_permille == 500
    assert node.sdo[eo.TORQUE_ACTUAL].raw == 500
    gear = profile.drive.gear_internal.value * profile.drive.gear_shaft.value
    assert drive.applied_torque_nm == pytest.approx(0.5 * 0.085 * gear)
    with pytest.raises(SdoAbortedError):
        node.sdo[eo.TARGET_TORQUE].raw = 3000  # outside 0x6071's -2000..2000 (maxon's DCF): refused
    node.sdo[eo.TARGET_TORQUE].raw = 2000
    assert drive.applied_torque_permille == pytest.approx(drive.permille_limit())
    assert drive.permille_limit() <= 2000
    kt, rated = profile.can.drive.torque_constant_unm_per_a.value, profile.can.drive.motor_rated_torque_unm.value
    node.sdo[eo.MOTOR_DATA][2].raw = 3000  # 3 A * 34 mNm/A = 102 mNm: 1200 per mille, under the 2000 limit
    assert drive.applied_torque_permille == pytest.approx(1000 * 3000 * kt / 1000 / rated)
    node.sdo[eo.TARGET_TORQUE].raw = -2000
    assert drive.applied_torque_permille == pytest.approx(-1000 * 3000 * kt / 1000 / rated)
    node.sdo[eo.CONTROLWORD].raw = 0x02  # quick stop
    assert drive.cia.state == State.QUICK_STOP_ACTIVE
    assert wait_until(lambda: drive.applied_torque_permille == 0, timeout_s=1.0)
    assert drive.cia.state == State.QUICK_STOP_ACTIVE  # 0x605A = 6: stays in quick stop active
    with pytest.raises(SdoAbortedError):
        node.sdo[eo.MODES_OF_OPERATION].raw = 2  # not supported by 0x6502


def test_fault_and_fault_reset_on_rising_edge(bench, profile):
    plant, net, cap = bench
    node = remote(net, profile, 6)
    drive = plant.drive(6)
    node.sdo[eo.TARGET_TORQUE].raw = 800
    _enable_by_sdo(node)
    drive.inject_fault(0x2310)
    assert drive.cia.state == State.FAULT and drive.applied_torque_permille == 0
    assert wait_until(lambda: bool(cap.ids(0x86)))
    code, reg = struct.unpack_from("<HB", cap.ids(0x86)[-1][1])
    assert (code, reg & 0x03) == (0x2310, 0x03)  # generic + current bits
    assert node.sdo[eo.ERROR_CODE].raw == 0x2310
    assert node.sdo[eo.ERROR_HISTORY][1].raw == 0x2310
    node.sdo[eo.CONTROLWORD].raw = 0x06
    assert drive.cia.state == State.FAULT  # no edge on bit 7
    node.sdo[eo.CONTROLWORD].raw = 0x80
    assert drive.cia.state == State.SWITCH_ON_DISABLED
    node.sdo[eo.CONTROLWORD].raw = 0x80
    assert wait_until(lambda: cap.ids(0x86)[-1][1][:2] == b"\x00\x00")  # EMCY error reset
    assert node.sdo[eo.ERROR_CODE].raw == 0


def test_heartbeat_consumer_quick_stops_when_master_falls_silent(bench, profile):
    plant, net, cap = bench
    node = remote(net, profile, 5)
    drive = plant.drive(5)
    master_id = profile.can.master_node_id.value
    # 400 ms against a heartbeat every 50 ms: a loaded machine's late sleeps do not trip it
    node.sdo[eo.CONSUMER_HEARTBEAT][1].raw = (master_id << 16) | 400
    node.sdo[eo.TARGET_TORQUE].raw = 1000
    _enable_by_sdo(node)
    for _ in range(8):  # the master's heartbeat keeps the drive running
        net.send_message(0x700 + master_id, bytes([5]))
        time.sleep(0.05)
    assert drive.cia.state == State.OPERATION_ENABLED and drive.applied_torque_permille == 1000
    silent_since = time.monotonic()
    assert wait_until(lambda: drive.cia.state == State.QUICK_STOP_ACTIVE, timeout_s=5.0)
    assert time.monotonic() - silent_since >= 0.3  # not before the consumer timeout (less the last sleep)
    assert wait_until(lambda: drive.applied_torque_permille == 0, timeout_s=2.0)
    assert wait_until(lambda: bool(cap.ids(0x85)), timeout_s=2.0)  # the EMCY reaches the master's side
    emcy = [d for _, d in cap.ids(0x85)]
    assert struct.unpack_from("<H", emcy[-1])[0] == 0x8130 and len(emcy[-1]) == 8


@pytest.mark.timeout(20)
def test_heartbeat_consumer_stops_torque_in_lock_step_without_sync(profile, nom):
    ch = unique_channel()
    net = master_network(ch)
    plant = make_plant(profile, nom, ch, fast=True).start()
    try:
        node = remote(net, profile, 7)
        drive = plant.drive(7)
        node.sdo[eo.CONSUMER_HEARTBEAT][2].raw = (1 << 16) | 100
        node.sdo[eo.TARGET_TORQUE].raw = 700
        _enable_by_sdo(node)
        net.send_message(0x701, bytes([5]))
        assert drive.applied_torque_permille == 700
        assert wait_until(lambda: drive.cia.state == State.QUICK_STOP_ACTIVE, timeout_s=1.0)
        assert wait_until(lambda: drive.applied_torque_permille == 0, timeout_s=0.5)
        assert plant.syncs == 0 and plant.t_s == 0.0  # plant time stood still
    finally:
        plant.stop()
        net.disconnect()


def test_rpdo_moved_to_another_cob_id_and_remapped_is_decoded(bench, profile):
    plant, net, _ = bench
    node = remote(net, profile, 6)
    drive = plant.drive(6)
    node.sdo[eo.MODES_OF_OPERATION].raw = eo.MODE_CST
    node.sdo[eo.RPDO_COMM + 1][1].raw = 0x80000000 | 0x321  # RPDO2, disabled, moved to 0x321
    node.sdo[eo.RPDO_MAP + 1][0].raw = 0
    node.sdo[eo.RPDO_MAP + 1][1].raw = 0x60710010  # target torque first,
    node.sdo[eo.RPDO_MAP + 1][2].raw = 0x60400010  # then controlword
    node.sdo[eo.RPDO_MAP + 1][0].raw = 2
    node.sdo[eo.RPDO_COMM + 1][2].raw = 1  # synchronous: acts at the next SYNC
    node.sdo[eo.RPDO_COMM + 1][1].raw = 0x321
    nmt(net, 0x01, 6)
    assert wait_until(lambda: drive.nmt_state == 5)
    for cw in (0x06, 0x07, 0x0F):
        net.send_message(0x321, struct.pack("<hH", 640, cw))
        sync(net, 1)
    assert wait_until(lambda: drive.cia.state == State.OPERATION_ENABLED)
    net.send_message(0x321, struct.pack("<hH", -320, 0x0F))
    time.sleep(0.05)
    assert drive.applied_torque_permille == 640, "a synchronous RPDO waits for the SYNC"
    sync(net, 1)
    assert wait_until(lambda: drive.applied_torque_permille == -320)


def test_heartbeat_consumer_confirms_a_timeout_on_the_next_tick(profile, nom):
    """A plant whose ticker wakes late must not call the master lost for a heartbeat its notifier has not
    read yet: the timeout stands only if it still holds at the next tick."""
    plant = make_plant(profile, nom, unique_channel(), fast=True)  # not started: ticked by hand
    try:
        drive = plant.drive(5)
        drive.boot()
        drive._set_consumer(1, (1 << 16) | 100)  # the master (node 1), 100 ms
        drive._on_heartbeat(0x701, b"\x05", 0.0)
        time.sleep(0.15)
        drive.tick(time.monotonic())  # late: 150 ms since the last heartbeat, once
        drive._on_heartbeat(0x701, b"\x05", 0.0)  # the backlog is read
        drive.tick(time.monotonic())
        assert drive.status().error_code == 0
        time.sleep(0.15)  # now the master is silent for real
        drive.tick(time.monotonic())
        assert drive.status().error_code == 0
        drive.tick(time.monotonic())
        assert drive.status().error_code == 0x8130
    finally:
        plant.bus.shutdown()


def test_heartbeat_loss_applies_0x6007_then_0x1029(bench, profile):
    """maxon's DCF: 0x6007 = 3 quick stop, 0x1029:01 = 0 pre-operational (the PDOs stop); 1 keeps NMT."""
    plant, net, _cap = bench
    drive = plant.drive(6)
    node = remote(net, profile, 6)
    master = profile.can.master_node_id.value
    for behaviour, nmt_after in ((0, "PRE-OPERATIONAL"), (1, "OPERATIONAL")):
        net.send_message(0x000, bytes([0x01, 6]))  # NMT start
        assert wait_until(lambda: drive.status().nmt_state == "OPERATIONAL", timeout_s=1.0)
        node.sdo[0x1029][1].raw = behaviour
        node.sdo[eo.CONSUMER_HEARTBEAT][1].raw = (master << 16) | 100
        _enable_by_sdo(node)
        net.send_message(0x700 + master, bytes([5]))
        assert wait_until(lambda: drive.cia.state == State.QUICK_STOP_ACTIVE, timeout_s=2.0)
        assert wait_until(lambda nmt_after=nmt_after: drive.status().nmt_state == nmt_after, timeout_s=1.0)
        node.sdo[eo.CONSUMER_HEARTBEAT][1].raw = 0
        node.sdo[eo.CONTROLWORD].raw = 0x00
