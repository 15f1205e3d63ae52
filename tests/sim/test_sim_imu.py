"""The simulated IMU: its own 43 Hz clock (not SYNC), the profile's framing, decoded by the master's decoder."""

from __future__ import annotations

import time

import numpy as np
import pytest
from sim_helpers import StandInPhysics, capture, make_plant, master_network, run_syncs, unique_channel, wait_until

from crawlerbench.devices.imu_codec import ImuDecoder

pytestmark = pytest.mark.timeout(20)


def test_imu_rate_and_framing_in_real_time(profile, nom):
    ch = unique_channel()
    net = master_network(ch)
    cap = capture(net)
    physics = StandInPhysics(damping=0.0)
    physics.theta_dot_rad_s = 0.05
    plant = make_plant(profile, nom, ch, physics=physics).start()
    framing = profile.can.imu
    try:
        time.sleep(0.1)
        assert not cap.ids(framing.can_id), "a CANopen-style IMU sends PDOs only when NMT-started"
        net.send_message(0, bytes([0x01, profile.can.imu_node_id.value]))
        time.sleep(1.0)
    finally:
        plant.stop()
        net.disconnect()
    frames = cap.ids(framing.can_id)
    decoder = ImuDecoder(framing)
    rates = [decoder.feed(framing.can_id, d, t) for t, d in frames]
    assert all(r == pytest.approx(0.05, abs=framing.scale) for r in rates)
    times = np.array([t for t, _ in frames])
    assert 40 <= len(frames) <= 45  # 43 Hz over 1 s
    assert np.median(np.diff(times)) == pytest.approx(1 / profile.sensors.imu_rate_hz.value, abs=0.004)
    assert not cap.ids(0x080), "no SYNC on the bus: the IMU runs on its own clock"


def test_imu_in_lock_step_follows_plant_time_with_profile_noise(profile, nom):
    from crawlerbench.sim.physics import ModelPhysics

    ch = unique_channel()
    net = master_network(ch)
    cap = capture(net)
    plant = make_plant(profile, nom, ch, fast=True, physics=ModelPhysics(profile, "3wd", nom, seed=3)).start()
    framing = profile.can.imu
    try:
        net.send_message(0, bytes([0x01, profile.can.imu_node_id.value]))
        time.sleep(0.05)
        run_syncs(net, plant, 101)  # 100 periods = 2.0 s of plant time
        assert wait_until(lambda: len(cap.ids(framing.can_id)) >= 87)
    finally:
        plant.stop()
        net.disconnect()
    decoder = ImuDecoder(framing)
    rates = np.array([decoder.feed(framing.can_id, d, t) for t, d in cap.ids(framing.can_id)])
    assert len(rates) == 87  # samples at k / 43 s for k = 0..86 within 2.0 s
    std = float(np.std(rates))  # the crawler rests: what varies is the Table 1 noise, quantised at 1e-4 rad/s
    assert std == pytest.approx(np.sqrt(profile.sensors.imu_noise_var_rad2_s2.value), rel=0.35)


@pytest.mark.timeout(20)
@pytest.mark.parametrize("kind", ["raw", "easyprofile"])
def test_other_framings_stream_without_nmt_and_decode(profile, nom, kind):
    from crawlerbench.config.profile import ImuFraming

    framing = ImuFraming(kind=kind, can_id=0x0F0, dtype="int32", scale=1e-6, axis=1)
    prof = profile.model_copy(update={"can": profile.can.model_copy(update={"imu": framing})})
    ch = unique_channel()
    net = master_network(ch)
    cap = capture(net)
    physics = StandInPhysics(damping=0.0)
    physics.theta_dot_rad_s = -0.0321
    plant = make_plant(prof, nom, ch, fast=True, physics=physics).start()
    try:
        run_syncs(net, plant, 51)  # 1.0 s of plant time, no NMT start needed
        assert wait_until(lambda: plant.imu.samples_sent == 44)
        time.sleep(0.05)
    finally:
        plant.stop()
        net.disconnect()
    decoder = ImuDecoder(framing)
    rates = [r for t, d in cap.ids(0x0F0) if (r := decoder.feed(0x0F0, d, t)) is not None]
    assert len(rates) == 44 and decoder.crc_errors == 0  # k / 43 s for k = 0..43
    assert rates == pytest.approx([-0.0321] * 44, abs=2e-6)
