"""The plant's two clocks: real time follows the wall clock; lock-step follows SYNC and repeats for a seed."""

from __future__ import annotations

import time

import pytest
from sim_helpers import capture, enable_by_sdo, make_plant, master_network, remote, run_syncs, unique_channel

from crawlerbench.config.scenario import Fault
from crawlerbench.sim.physics import ModelPhysics


@pytest.mark.timeout(20)
def test_real_time_plant_advances_with_the_wall_clock(profile, nom):
    ch = unique_channel()
    plant = make_plant(profile, nom, ch).start()
    try:
        t0 = time.monotonic()
        time.sleep(0.5)
        elapsed = time.monotonic() - t0
        assert plant.t_s == pytest.approx(elapsed, abs=0.05)
        assert plant.syncs == 0
    finally:
        plant.stop()


def _lock_step_run(profile, scenario, seed: int) -> tuple[list[bytes], list[bytes], list[float]]:
    ch = unique_channel()
    net = master_network(ch)
    cap = capture(net)
    faults = [Fault(kind="drop-frames", node=6, at=0.1, share=0.3)]
    plant = make_plant(profile, scenario, ch, fast=True, seed=seed, faults=faults,
                       physics=ModelPhysics(profile, "3wd", scenario, seed=seed), record=True).start()
    try:
        nodes = {n: remote(net, profile, n) for n in (5, 6)}
        net.send_message(0, b"\x01\x00")
        enable_by_sdo(nodes[5], torque_permille=1200)
        enable_by_sdo(nodes[6], torque_permille=1200)
        run_syncs(net, plant, 60)
        time.sleep(0.05)
    finally:
        plant.stop()
        net.disconnect()
    imu = [d for _, d in cap.ids(profile.can.imu.can_id)]
    tpdo6 = [d for _, d in cap.ids(0x286)]
    return imu, tpdo6, [r.theta_rad for r in plant.trace]


@pytest.mark.timeout(30)
def test_lock_step_is_deterministic_for_a_seed(profile, nom):
    a = _lock_step_run(profile, nom, seed=11)
    b = _lock_step_run(profile, nom, seed=11)
    c = _lock_step_run(profile, nom, seed=12)
    assert len(a[2]) == 59  # one plant step per SYNC after the first
    assert a[2][-1] > a[2][0] + 1e-4, "torque moved the crawler"
    assert a == b
    assert a[0] != c[0] and a[1] != c[1]  # other noise, other dropped frames
    assert 30 <= len(a[1]) <= 55  # 30 % of TPDO2 of node 6 dropped after 0.1 s
