"""The device layer's Bench drives the simulated plant; lock-step equals the model-only simulation."""

from __future__ import annotations

import can
import numpy as np
import pytest
from sim_helpers import master_network, unique_channel, wait_until

from crawlerbench.config import load_scenario
from crawlerbench.control.base import TorqueLimiter
from crawlerbench.control.open_loop import OpenLoop
from crawlerbench.devices.bench import Bench
from crawlerbench.sim.cia402 import State
from crawlerbench.sim.plant import SimulatedPlant
from crawlerbench.trial.simulate import simulate


def _plant(profile, scenario, channel: str, fast: bool, seed: int = 0) -> SimulatedPlant:
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    return SimulatedPlant(profile, "3wd", scenario, bus, fast=fast, seed=seed, record=True)


@pytest.mark.timeout(30)
def test_bench_brings_up_simulated_drives_streams_torque_and_stops_them(profile):
    scenario = load_scenario("s1").doc
    ch = unique_channel()
    plant = _plant(profile, scenario, ch, fast=False).start()
    net = master_network(ch)
    try:
        bench = Bench(net, profile, "3wd")
        bench.bring_up(timeout_s=3.0)
        assert all(d.cia.state == State.OPERATION_ENABLED for d in plant.drives.values())
        for _ in range(25):
            m = bench._paced_cycle([30.0, 30.0, 30.0])
        assert not m.faults
        assert [d.applied_torque_nm for d in plant.drives.values()] == pytest.approx([30.0] * 3, abs=0.05)
        assert m.torque_nm == pytest.approx([30.0] * 3, abs=0.05)  # TPDO torque actual, through the wire scaling
        assert m.crawler_rate_rad_s > 0 and plant.physics.theta_dot_rad_s > 0
        assert m.wheel_speed_rad_s == pytest.approx(plant.physics.omega_rad_s, abs=0.02)
        report = bench.safe_stop()
        assert report.all_confirmed, report.problems
        # the simulated drives' own state: no torque, disabled
        assert all(d.applied_torque_nm == 0.0 for d in plant.drives.values())
        assert all(d.cia.state == State.SWITCH_ON_DISABLED for d in plant.drives.values())
        bench.close()
    finally:
        net.disconnect()
        plant.stop()


@pytest.mark.timeout(60)
def test_lock_step_run_matches_model_only_simulation(profile):
    """Open-loop 54 Nm on s1: the bench run through the wire vs trial.simulate, same scenario and seed.

    The wire quantises the torque to 1 ‰ of 0x6076, never past the limit (54 Nm → 1285 ‰ = 53.97 Nm).
    Tolerances: against the model run at that quantised torque the trajectories agree to 1e-6 rad and
    1e-6 rad/s (same code path, same steps);
    against the model at the nominal 54 Nm they differ by no more than 1.2 x the difference the quantisation
    itself makes in the model (about 0.15 % of the distance here, since only the torque above gravity moves it).
    """
    scenario = load_scenario("s1").doc
    n = 150  # 3 s at 50 Hz
    ch = unique_channel()
    plant = _plant(profile, scenario, ch, fast=True, seed=7).start()
    net = master_network(ch)
    try:
        bench = Bench(net, profile, "3wd")
        bench.bring_up(timeout_s=3.0)
        for _ in range(n + 2):
            target = plant.syncs + 1
            bench.cycle([54.0, 54.0, 54.0])
            assert wait_until(lambda t=target: plant.syncs >= t, timeout_s=2.0, step_s=0.0002)
        bench.safe_stop()
        bench.close()
    finally:
        net.disconnect()
        plant.stop()
    rows = plant.trace
    r0 = next(i for i, r in enumerate(rows) if any(r.torque_nm))
    wire_nm = rows[r0].torque_nm[0]
    assert 53.9 < wire_nm <= 54.0
    assert all(r.torque_nm == pytest.approx((wire_nm,) * 3, abs=1e-9) for r in rows[r0 : r0 + n])
    theta_start = rows[r0 - 1].theta_rad
    assert theta_start == pytest.approx(scenario.start_angle_rad, abs=1e-6)  # at rest until torque flows
    bench_theta = np.array([rows[r0 - 1 + k].theta_rad for k in range(n)])
    bench_rate = np.array([rows[r0 - 1 + k].theta_dot_rad_s for k in range(n)])
    applied_nm = rows[r0].torque_nm[0]

    def model(torque_nm: float) -> tuple[np.ndarray, np.ndarray]:
        # a limiter that never binds, so the model sees exactly the requested torque
        ctrl = OpenLoop(torque_nm, TorqueLimiter(torque_nm + 1.0, np.ones(3, dtype=bool)))
        sim = simulate(profile, "3wd", scenario, ctrl, duration_s=n / 50.0, seed=7)
        return sim.crawler_angle_rad[:, 0], sim.crawler_rate_rad_s[:, 0]

    quant_theta, quant_rate = model(applied_nm)
    assert abs(quant_theta[-1] - quant_theta[0]) > 0.1, "the crawler must move for the comparison to mean anything"
    assert np.max(np.abs(bench_theta - quant_theta)) <= 1e-6
    assert np.max(np.abs(bench_rate - quant_rate)) <= 1e-6
    nominal_theta, nominal_rate = model(54.0)
    quantisation_theta = np.max(np.abs(quant_theta - nominal_theta))
    quantisation_rate = np.max(np.abs(quant_rate - nominal_rate))
    assert 0 < quantisation_theta < 1e-3
    assert np.max(np.abs(bench_theta - nominal_theta)) <= 1.2 * quantisation_theta
    assert np.max(np.abs(bench_rate - nominal_rate)) <= 1.2 * quantisation_rate + 1e-9


@pytest.mark.timeout(30)
def test_drives_quick_stop_on_their_own_when_the_bench_falls_silent(profile):
    """A hung master sends nothing: the drives' heartbeat consumers (0x1016, 300 ms) take the torque away."""
    scenario = load_scenario("s1").doc
    ch = unique_channel()
    plant = _plant(profile, scenario, ch, fast=False).start()
    net = master_network(ch)
    try:
        bench = Bench(net, profile, "3wd")
        bench.bring_up(timeout_s=3.0)
        for _ in range(10):
            bench._paced_cycle([20.0, 20.0, 20.0])
        assert all(d.applied_torque_nm == pytest.approx(20.0, abs=0.05) for d in plant.drives.values())
        timeout_s = profile.can.drive_consumer_timeout_ms.value / 1000.0
        assert wait_until(lambda: all(d.cia.state == State.QUICK_STOP_ACTIVE for d in plant.drives.values()),
                          timeout_s=timeout_s + 0.5)
        assert wait_until(lambda: all(d.applied_torque_nm == 0.0 for d in plant.drives.values()), timeout_s=0.2)
        assert all(d.status().error_code == 0x8130 for d in plant.drives.values())
        bench.close()
    finally:
        net.disconnect()
        plant.stop()


@pytest.mark.timeout(30)
def test_safe_stop_takes_torque_away_within_one_sync(profile):
    scenario = load_scenario("s1").doc
    ch = unique_channel()
    plant = _plant(profile, scenario, ch, fast=True).start()
    net = master_network(ch)
    try:
        bench = Bench(net, profile, "3wd")
        bench.bring_up(timeout_s=3.0)
        for _ in range(5):
            bench._paced_cycle([40.0, 40.0, 40.0])
        first_stop_sync = plant.syncs + 1
        report = bench.safe_stop()
        bench.close()
    finally:
        net.disconnect()
        plant.stop()
    assert report.all_confirmed, report.problems
    after = [row for row in plant.sync_log if row.sync_index >= first_stop_sync]
    assert all(t == 0.0 for t in after[0].torque_nm.values()), "zero torque from the first stop cycle on"
    assert all(s == State.SWITCH_ON_DISABLED for s in after[-1].states.values())
