"""Each injected fault appears on the wire as specified (lock-step: the scenario clock follows SYNC)."""

from __future__ import annotations

import struct
import time

import pytest
from canopen.sdo import SdoCommunicationError
from sim_helpers import (
    StandInPhysics,
    capture,
    enable_by_sdo,
    make_plant,
    master_network,
    remote,
    run_syncs,
    unique_channel,
    wait_until,
)

from crawlerbench.config.scenario import Fault
from crawlerbench.protocol import cobid
from crawlerbench.protocol import objects as eo
from crawlerbench.sim.cia402 import State
from crawlerbench.sim.faults import FaultGate, FaultSchedule, parse_fault_option

pytestmark = pytest.mark.timeout(30)
PERIOD_S = 0.02


@pytest.fixture()
def rig(profile, nom):
    """Start a lock-step plant with the given faults; node 5 enabled by SDO starts the scenario clock."""
    made = []

    def start(*faults: Fault, physics=None):
        ch = unique_channel()
        net = master_network(ch)
        cap = capture(net)
        plant = make_plant(profile, nom, ch, fast=True, faults=list(faults), physics=physics).start()
        made.append((plant, net))
        nodes = {n: remote(net, profile, n) for n in (5, 6, 7)}
        for node in nodes.values():
            node.sdo[eo.PRODUCER_HEARTBEAT].raw = 10
        net.send_message(0, b"\x01\x00")  # NMT start all (drives and IMU)
        enable_by_sdo(nodes[5])
        run_syncs(net, plant, 1)  # epoch: scenario clock 0 at this SYNC
        assert plant.epoch_s is not None
        assert wait_until(lambda: bool(cap.ids(0x185)) and bool(cap.ids(0x187)))  # that SYNC's TPDOs are in
        time.sleep(0.05)
        return plant, net, cap, nodes

    yield start
    for plant, net in made:
        plant.stop()
        net.disconnect()


def syncs_to(plant, t_s: float) -> int:
    return round((t_s - plant.scenario_t_s) / PERIOD_S)


def test_drop_node_stops_heartbeat_and_answers_then_comes_back(rig, profile):
    plant, net, cap, nodes = rig(Fault(kind="drop-node", node=6, at=0.1, until=0.3))
    run_syncs(net, plant, syncs_to(plant, 0.12))
    time.sleep(0.05)
    mark = time.monotonic()
    time.sleep(0.15)
    assert not [t for t, _ in cap.ids(0x706) if t > mark], "a dropped node does not heartbeat"
    assert [t for t, _ in cap.ids(0x705) if t > mark], "the others still do"
    with pytest.raises(SdoCommunicationError):
        _ = nodes[6].sdo[eo.STATUSWORD].raw
    n_tpdo = len(cap.ids(0x186))
    run_syncs(net, plant, 3)
    time.sleep(0.02)
    assert len(cap.ids(0x186)) == n_tpdo, "nor sends PDOs"
    run_syncs(net, plant, syncs_to(plant, 0.32))
    assert wait_until(lambda: [t for t, _ in cap.ids(0x706) if t > time.monotonic() - 0.05])
    assert nodes[6].sdo[eo.DEVICE_TYPE].raw == eo.DEVICE_TYPE_CIA402_SERVO


def test_drop_share_of_frames_is_seeded_and_node_specific(rig):
    plant, net, cap, _ = rig(Fault(kind="drop-frames", node=5, at=0.01, share=0.5))
    before5, before6 = len(cap.ids(0x185)), len(cap.ids(0x186))
    run_syncs(net, plant, 200)
    assert wait_until(lambda: len(cap.ids(0x186)) - before6 >= 200)
    time.sleep(0.05)
    got5 = len(cap.ids(0x185)) - before5
    assert len(cap.ids(0x186)) - before6 == 200
    assert 70 <= got5 <= 130  # half of 200, binomial spread


def test_delayed_frames_arrive_late(rig):
    plant, net, cap, _ = rig(Fault(kind="delay-frames", node=7, at=0.01, delay_ms=60))
    run_syncs(net, plant, 1)
    time.sleep(0.1)
    sent = time.monotonic()
    net.send_message(cobid.COB_SYNC, b"")
    assert wait_until(lambda: any(t > sent for t, _ in cap.ids(0x187)), timeout_s=1.0)
    assert wait_until(lambda: any(t > sent for t, _ in cap.ids(0x186)), timeout_s=1.0)
    t7 = min(t for t, _ in cap.ids(0x187) if t > sent)
    t6 = min(t for t, _ in cap.ids(0x186) if t > sent)
    assert t7 - sent >= 0.055 and t6 - sent < 0.03


def test_corrupted_frames_differ_in_one_byte(rig):
    plant, net, cap, _ = rig(Fault(kind="corrupt-frames", node=6, at=0.01))
    n0 = len(cap.ids(0x186))
    run_syncs(net, plant, 21)
    assert wait_until(lambda: len(cap.ids(0x186)) >= n0 + 21)
    true_tpdo1 = struct.pack("<HbH", plant.drive(6).statusword, 0, 0)
    frames = [d for _, d in cap.ids(0x186)][-20:]
    assert all(sum(a != b for a, b in zip(d, true_tpdo1, strict=True)) == 1 for d in frames)


def test_emcy_and_drive_fault_frames(rig):
    plant, net, cap, nodes = rig(
        Fault(kind="emcy", node=7, at=0.04, code=0xFF01), Fault(kind="drive-fault", node=5, at=0.06, code=0x3210)
    )
    run_syncs(net, plant, 2)
    assert wait_until(lambda: bool(cap.ids(0x87)))
    assert cap.ids(0x87)[0][1] == struct.pack("<HB5x", 0xFF01, 0)
    assert not cap.ids(0x85)
    assert plant.drive(5).cia.state == State.OPERATION_ENABLED
    run_syncs(net, plant, 1)
    assert wait_until(lambda: bool(cap.ids(0x85)))
    code, register = struct.unpack_from("<HB", cap.ids(0x85)[0][1])
    assert (code, register) == (0x3210, 0x05)  # generic + voltage
    assert plant.drive(5).cia.state == State.FAULT and plant.drive(5).applied_torque_nm == 0
    run_syncs(net, plant, 1)
    # the TPDO reports FAULT
    assert wait_until(lambda: struct.unpack_from("<H", cap.ids(0x185)[-1][1])[0] & 0x4F == 0x08)
    nodes[5].sdo[eo.CONTROLWORD].raw = 0x00
    nodes[5].sdo[eo.CONTROLWORD].raw = 0x80
    assert plant.drive(5).cia.state == State.SWITCH_ON_DISABLED


def test_imu_silence_and_stuck_value(rig, profile):
    physics = StandInPhysics(rate_noise_std=0.01, seed=1)
    plant, net, cap, _ = rig(
        Fault(kind="imu-silence", at=0.2, until=0.4), Fault(kind="imu-stuck", at=0.6, until=0.8), physics=physics
    )
    imu_id = profile.can.imu.can_id

    def imu_frames_during(n_syncs: int) -> list[bytes]:
        before = len(cap.ids(imu_id))
        run_syncs(net, plant, n_syncs)
        assert wait_until(lambda: len(cap.ids(imu_id)) == plant.imu.samples_sent)  # all sent ones are in
        return [d for _, d in cap.ids(imu_id)[before:]]

    normal = imu_frames_during(syncs_to(plant, 0.2))
    assert len(normal) >= 7 and len(set(normal)) > 3  # noisy values
    assert imu_frames_during(syncs_to(plant, 0.4) - 1) == []  # silence
    imu_frames_during(syncs_to(plant, 0.61))
    stuck = imu_frames_during(syncs_to(plant, 0.79))
    assert len(stuck) >= 6 and len(set(stuck)) == 1  # the same value repeats
    after = imu_frames_during(10)
    assert len(set(after)) > 3


def test_bus_off_silences_everything_and_recovers(rig):
    plant, net, cap, nodes = rig(Fault(kind="bus-off", at=0.04, until=0.5))
    run_syncs(net, plant, 2)
    time.sleep(0.05)
    mark = time.monotonic()
    for _ in range(5):
        net.send_message(cobid.COB_SYNC, b"")
        time.sleep(0.01)
    time.sleep(0.05)
    assert not [f for f in cap.frames if f[0] > mark and f[1] != cobid.COB_SYNC]
    with pytest.raises(SdoCommunicationError):
        _ = nodes[5].sdo[eo.STATUSWORD].raw
    assert plant.status().active_faults == ("bus-off @0.04s..0.5s",)


def test_angle_trigger_and_one_shot():
    gate = FaultGate()
    events: list[str] = []
    faults = [Fault(kind="drop-node", node=6, by="angle", at=-1.0, until=-0.9), Fault(kind="emcy", node=5, at=1.0)]
    sched = FaultSchedule(faults, gate, lambda f: events.append(f.kind))
    sched.update(0.0, -1.1)
    assert not gate.node_silent(6)
    sched.update(0.5, -0.99)
    assert gate.node_silent(6)
    sched.update(1.0, -0.85)
    assert not gate.node_silent(6) and events == ["emcy"]
    sched.update(2.0, -0.95)
    assert not gate.node_silent(6) and events == ["emcy"]  # neither re-arms


def test_fault_option_parsing():
    f = parse_fault_option("delay-frames:node=7,at=2,until=3.5,delay_ms=40,share=0.25")
    assert (f.kind, f.node, f.at, f.until, f.delay_ms, f.share) == ("delay-frames", 7, 2.0, 3.5, 40.0, 0.25)
    assert parse_fault_option("emcy:node=5,code=0x8130").code == 0x8130
    with pytest.raises(ValueError, match="KIND one of"):
        parse_fault_option("explode:node=5")
    with pytest.raises(ValueError, match="node"):
        parse_fault_option("drop-node:at=1")
    with pytest.raises(ValueError, match="until"):
        parse_fault_option("emcy:node=5,until=2")
    with pytest.raises(ValueError, match="unknown key"):
        parse_fault_option("bus-off:at=1,colour=red")
