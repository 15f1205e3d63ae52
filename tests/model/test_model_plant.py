"""Crawler dynamics: rest angle, climbing limits, energy, step-halving convergence, batch = singles."""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.config import load_scenario
from crawlerbench.control.factory import make_controller
from crawlerbench.model.params import plant_params
from crawlerbench.model.plant import CrawlerPlant
from crawlerbench.trial.simulate import simulate

DT = 0.02


def run_torque(plant: CrawlerPlant, torque_nm, seconds: float, xi=1.0) -> None:
    for _ in range(round(seconds / DT)):
        plant.step(np.broadcast_to(np.asarray(torque_nm, float), (plant.batch, 3)), DT, xi)


def test_rest_angle_is_the_zero_torque_equilibrium(profile, nom):
    p = plant_params(profile, "3wd", nom)
    plant = CrawlerPlant(p)
    assert plant.gravity_torque_nm(np.array([-1.1]))[0] == pytest.approx(0.0, abs=1e-9)
    # restoring on both sides: the centre of mass hangs below the member at -1.1 rad
    assert plant.gravity_torque_nm(np.array([-1.0]))[0] < 0 < plant.gravity_torque_nm(np.array([-1.2]))[0]
    run_torque(plant, 0.0, 10.0)
    assert plant.state.theta_rad[0] == pytest.approx(-1.1, abs=1e-6)
    assert abs(plant.state.theta_dot_rad_s[0]) < 1e-6


def test_frictionless_swing_is_centred_on_rest_and_conserves_energy(profile, nom):
    """No torque, no friction (mu_r = mu_v = b = 0): energy stays within 1 % of the swing energy over 40 s."""
    p = plant_params(profile, "3wd", nom).with_changes(
        rolling_resistance_coeff=0.0, viscous_friction_ns_per_rad=0.0, wheel_viscous_nms_per_rad=0.0
    )
    plant = CrawlerPlant(p, theta0_rad=-0.9)
    e0 = plant.energy_j()[0]
    swing_j = p.com_distance_m * p.weight_in_plane_n * (1 - np.cos(0.2))
    thetas, energies = [], []
    for _ in range(2000):
        plant.step(np.zeros((1, 3)), DT, 1.0)
        thetas.append(plant.state.theta_rad[0])
        energies.append(plant.energy_j()[0])
    assert (min(thetas) + max(thetas)) / 2 == pytest.approx(-1.1, abs=1e-3)
    assert min(thetas) == pytest.approx(-1.3, abs=2e-3)
    assert np.max(np.abs(np.array(energies) - e0)) < 0.01 * swing_j


def test_1wd_with_84nm_cannot_climb_on_nom(profile, nom):
    plant = CrawlerPlant(plant_params(profile, "1wd", nom))
    run_torque(plant, [0.0, 84.0, 0.0], 20.0)
    assert plant.state.theta_rad[0] - (-1.1) < 0.05  # stalls: under 0.05 rad in 20 s
    out = plant.step(np.array([[0.0, 84.0, 0.0]]), DT, 1.0)
    assert out.slip[0, 1] > 0.9  # the one driven wheel spins


def test_3wd_with_54nm_moves_forward_on_nom(profile, nom):
    plant = CrawlerPlant(plant_params(profile, "3wd", nom))
    run_torque(plant, 54.0, 20.0)
    assert plant.state.theta_rad[0] - (-1.1) > 0.5
    assert plant.state.theta_dot_rad_s[0] > 0.02


def test_undriven_wheels_roll_and_carry_load(profile, nom):
    plant = CrawlerPlant(plant_params(profile, "2wd", nom))
    run_torque(plant, [70.0, 0.0, 70.0], 5.0)
    out = plant.step(np.array([[70.0, 0.0, 70.0]]), DT, 1.0)
    p = plant.params
    rim = out.state.omega_rad_s[0, 1] * p.wheel_radius_m
    contact = out.state.theta_dot_rad_s[0] * p.contact_radius_m
    assert contact > 0.005 and rim == pytest.approx(contact, rel=0.05)  # rolls with little slip
    assert out.normal_force_n[0, 1] > 5000
    assert out.traction_n[0, 1] < 0  # it is dragged: its traction opposes the motion


def test_large_step_at_the_control_rate_stays_finite(profile, nom):
    """One internal step per 20 ms period (where explicit Euler diverges) still gives a bounded answer."""
    p = plant_params(profile, "3wd", nom).with_changes(internal_step_s=DT)
    plant = CrawlerPlant(p)
    run_torque(plant, 54.0, 5.0)
    s = plant.state
    assert np.all(np.isfinite(s.omega_rad_s)) and 0 < s.theta_dot_rad_s[0] < 0.5


STEP_TOL_ANGLE_RAD = 1e-3
STEP_TOL_RATE_RAD_S = 1e-3  # 2 % of the 0.05 rad/s reference
STEP_TOL_SLIP = 5e-3


# 2wd + PID runs at ξ = 1.2: on NOM itself (below its 1.07 surface limit) its wheels run away and the
# instant of a runaway may move by one internal step (docs/model.md); the test is about smooth runs.
@pytest.mark.parametrize("setup,ctrl,xi", [("3wd", "open-loop", 1.0), ("3wd", "pid", 1.0), ("2wd", "pid", 1.2)])
def test_halving_the_internal_step_changes_a_20s_run_by_less_than_tolerance(profile, nom, setup, ctrl, xi):
    p = plant_params(profile, setup, nom)
    runs = []
    for h in (p.internal_step_s, p.internal_step_s / 2):
        controller = make_controller(ctrl, profile, setup, nom)
        runs.append(simulate(profile, setup, nom, controller, seed=3, xi_scale=xi,
                             params=p.with_changes(internal_step_s=h)))
    a, b = runs
    assert np.max(np.abs(a.crawler_angle_rad - b.crawler_angle_rad)) < STEP_TOL_ANGLE_RAD
    assert np.max(np.abs(a.crawler_rate_rad_s - b.crawler_rate_rad_s)) < STEP_TOL_RATE_RAD_S
    assert np.max(np.abs(a.slip - b.slip)) < STEP_TOL_SLIP


def test_batch_equals_single_runs(profile):
    s1 = load_scenario("s1").doc
    scales = [0.6, 0.9, 1.0, 1.3]
    batch = simulate(profile, "3wd", s1, make_controller("pid", profile, "3wd", s1), duration_s=4.0,
                     xi_scale=scales, noise=False)
    assert batch.batch == 4
    for i, sc in enumerate(scales):
        single = simulate(profile, "3wd", s1, make_controller("pid", profile, "3wd", s1), duration_s=4.0,
                          xi_scale=sc, noise=False)
        # each row is solved on its own: a batch element is its batch-of-one run, bit for bit
        assert np.array_equal(batch.crawler_angle_rad[:, i], single.crawler_angle_rad[:, 0])
        assert np.array_equal(batch.slip[:, i], single.slip[:, 0])
        assert np.array_equal(batch.torque_cmd_nm[:, i], single.torque_cmd_nm[:, 0])
    # the rows really differ: less traction, more slip
    assert batch.slip[:, 0, 1].mean() > batch.slip[:, 3, 1].mean()


def test_reversing_chattering_torques_stay_accurate_at_the_newton_cap(profile, monkeypatch):
    """Drive forward and back through standstill with noisy torque (S2): Newton may hit its cap at the
    slip kinks in a few steps; from the same state, the accepted iterate must be within 1e-5 rad and
    1e-3 rad/s of a 300-iteration solve (each row is solved on its own, so the rows' trajectories
    afterwards are chaotic in these errors and are not compared)."""
    import crawlerbench.model.plant as plant_module

    p = plant_params(profile, "3wd", load_scenario("s2").doc)
    plant, exact = CrawlerPlant(p, batch=3), CrawlerPlant(p, batch=3)
    rng = np.random.default_rng(0)
    driven = np.array(plant.params.driven, dtype=float)
    xi = np.array([0.5, 0.9, 1.3])
    capped_steps, thetas = 0, []
    monkeypatch.setattr(plant_module, "NEWTON_MAX_ITER", 20)
    for k in range(500):
        tq = (54.0 * np.sign(np.sin(2 * np.pi * k * DT / 6)) + rng.normal(0, 20, (3, 3))) * driven
        exact.state = plant.state.copy()
        out = plant.step(tq, DT, xi)
        assert np.all(np.isfinite(out.state.omega_rad_s)) and np.all(np.isfinite(out.traction_n))
        monkeypatch.setattr(plant_module, "NEWTON_MAX_ITER", 300)
        ref = exact.step(tq, DT, xi)
        monkeypatch.setattr(plant_module, "NEWTON_MAX_ITER", 20)
        capped_steps += out.newton_iterations >= 20
        assert np.max(np.abs(out.state.theta_rad - ref.state.theta_rad)) < 1e-5
        assert np.max(np.abs(out.state.theta_dot_rad_s - ref.state.theta_dot_rad_s)) < 1e-3
        thetas.append(out.state.theta_rad.copy())
    assert capped_steps >= 1  # the cap was really reached
    assert np.ptp(np.array(thetas)[:, 2]) > 0.01  # it really moved (and came back)


def test_nominal_runs_converge_well_below_the_newton_cap(profile, nom):
    import crawlerbench.model.plant as plant_module

    plant = CrawlerPlant(plant_params(profile, "3wd", nom))
    worst = max(plant.step(np.full((1, 3), 50.0), DT, 1.0).newton_iterations for _ in range(500))
    assert worst <= 10 < plant_module.NEWTON_MAX_ITER
