"""Closed-loop reproductions on the model-only simulation (crawlerbench.trial.simulate).

Seeded runs, so every number below is deterministic; docs/results.md states which paper facts the
calibrated model reproduces and which it cannot.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from crawlerbench.config import load_scenario
from crawlerbench.control import DisturbanceObserver
from crawlerbench.control.factory import make_controller, make_slip
from crawlerbench.model.params import plant_params
from crawlerbench.model.traction import smooth_slip
from crawlerbench.trial.simulate import SimResult, simulate

REF = 0.05


@pytest.fixture(scope="module")
def table6():
    return load_scenario("table6").doc


@pytest.fixture(scope="module")
def t6_slip(profile, table6) -> SimResult:
    return simulate(profile, "3wd", table6, make_controller("slip", profile, "3wd", table6), seed=0)


@pytest.fixture(scope="module")
def t6_pid(profile, table6) -> SimResult:
    return simulate(profile, "3wd", table6, make_controller("pid", profile, "3wd", table6), seed=0)


def window(r: SimResult, lo: float, hi: float) -> np.ndarray:
    return (r.t_s >= lo - 1e-9) & (r.t_s < hi - 1e-9)


def test_pid_tracks_nom_within_20_percent_after_the_start(profile, nom) -> None:
    r = simulate(profile, "3wd", nom, make_controller("pid", profile, "3wd", nom), seed=0)
    assert r.t_s[-1] > 19.9
    rate = r.crawler_rate_rad_s[:, 0]
    after = r.t_s >= 3.0  # start transient: the integral closes the load error with Kp/Ki = 2 s
    assert np.all(np.abs(rate[after] - REF) <= 0.2 * REF)
    assert not np.any(r.fault)


def test_table6_slip_supervisor_on_near_0_6_s(t6_slip) -> None:
    on = t6_slip.supervisor_on[:, 0, :]
    t = t6_slip.t_s
    first = t[np.argmax(on.any(axis=1) & (t >= 0.55))]
    assert 0.55 <= first <= 0.66
    assert on[window(t6_slip, 0.62, 0.72)].all()  # every wheel held by the slip law in the 0.53 window


def test_table6_slip_supervisor_off_after_traction_returns(t6_slip) -> None:
    on = t6_slip.supervisor_on[:, 0, :]
    assert not on[window(t6_slip, 0.9, 1.0)].any()


def test_table6_slip_keeps_moving_forward_through_the_053_window(t6_slip) -> None:
    w = window(t6_slip, 0.6, 0.8)
    assert np.all(t6_slip.crawler_rate_rad_s[w, 0] > 0.0)
    angle = t6_slip.crawler_angle_rad[w, 0]
    assert angle[-1] > angle[0]


def test_table6_pid_reaches_full_slip_and_slip_control_holds_less(t6_pid, t6_slip) -> None:
    w = window(t6_pid, 0.62, 0.8)
    pid_slip = np.abs(t6_pid.slip[w, 0, :])
    assert pid_slip.min() > 0.8 and pid_slip.mean() > 0.9  # λ → 1 on every wheel, for the whole window
    assert np.abs(t6_slip.slip[w, 0, :]).mean() < 0.6 * pid_slip.mean()
    before = np.abs(t6_pid.slip[window(t6_pid, 0.2, 0.6), 0, :])
    # no wheel past its traction peak before ξ drops to 0.53: at ξ = 0.9 (0.4-0.6 s) the PID is at its
    # Table 6 limit (0.90; ours 0.89), so wheel 2 carries up to 0.105 slip, below its 0.158 peak and
    # below the sweep's 0.15 "without slipping" bound
    assert before.max() < 0.15
    assert np.abs(t6_pid.slip[window(t6_pid, 0.2, 0.4), 0, :]).max() < 0.1  # ξ = 1: well inside
    after = np.abs(t6_pid.slip[window(t6_pid, 0.9, 1.0), 0, :]).mean()
    assert after < 0.5 * pid_slip.mean()  # recovery starts only once ξ is back at 1


def test_bumpless_no_torque_jump_at_a_hand_over(t6_slip) -> None:
    on = t6_slip.supervisor_on[:, 0, :]
    tq = t6_slip.torque_cmd_nm[:, 0, :]
    switched = on[1:] != on[:-1]
    assert switched.sum() >= 3  # on and off hand-overs happen in this run
    jumps = np.abs(tq[1:] - tq[:-1])
    assert np.all(jumps[switched] < 1e-9)
    assert np.median(jumps[~switched & on[1:]]) > 0.1  # elsewhere the torque does move


def test_bumpless_offset_decays_to_the_slip_law(profile, nom) -> None:
    """Synthetic measurements: a wheel jumps to 30 % slip; the torque starts where it was and then
    converges to the sliding-mode torque with the transfer time constant."""
    ctrl = make_slip(profile, "3wd", nom)
    ctrl.reset(1)
    p = plant_params(profile, "3wd", nom)
    rate = np.array([0.05])
    omega = np.full((1, 3), 0.05 * p.contact_radius_m / p.wheel_radius_m)
    angle = np.array([-1.1])
    from crawlerbench.control import Measurement

    for k in range(20):
        out = ctrl.update(Measurement(k * 0.02, rate, angle, omega, np.full((1, 3), 40.0)), 0.02)
    before = out.torque_nm.copy()
    spinning = omega.copy()
    spinning[0, 1] /= 0.7  # wheel 2 at 30 % slip
    seq = [ctrl.update(Measurement(0.4, rate, angle, spinning, before), 0.02)]
    law_first = ctrl.slip_torque_nm[0, 1]
    assert seq[0].supervisor_on[0, 1] and not seq[0].supervisor_on[0, 0]
    assert seq[0].torque_nm[0, 1] == pytest.approx(before[0, 1], abs=1e-9)
    for k in range(1, 18):
        seq.append(ctrl.update(Measurement(0.4 + 0.02 * k, rate, angle, spinning, seq[-1].torque_nm), 0.02))
    limit = ctrl.limiter.limit_nm
    gap0 = abs(before[0, 1] - np.clip(law_first, -limit, limit))
    assert gap0 > 5.0  # the slip law wanted a different torque: without the transfer it would jump
    target = np.clip(ctrl.slip_torque_nm[0, 1], -limit, limit)
    assert abs(seq[-1].torque_nm[0, 1] - target) < 0.05 * gap0  # 18 samples = 9 transfer time constants
    steps = np.abs(np.diff([o.torque_nm[0, 1] for o in seq]))
    assert steps.max() < 0.75 * gap0  # it got there gradually


def test_observer_on_the_plant_fig14(profile) -> None:
    """Open loop on the plant with the imposed traction 1000 -> 500 -> 0 N (scenario observer-step):
    the observer fed with the measurements tracks each level within 5 % of the step by 0.2 s."""
    scen = load_scenario("observer-step").doc
    r = simulate(profile, "3wd", scen, make_controller("open-loop", profile, "3wd", scen), seed=0)
    p = plant_params(profile, "3wd", scen)
    obs = DisturbanceObserver(profile.controllers.slip.observer_time_constant_s.value, p.wheel_inertia_kgm2,
                              p.wheel_radius_m, p.wheel_viscous_nms_per_rad)
    obs.reset(1)
    est = []
    for k in range(r.t_s.size):
        v = p.contact_radius_m * r.crawler_rate_meas_rad_s[k]
        w = p.wheel_radius_m * r.wheel_speed_meas_rad_s[k]
        lam = smooth_slip(w, v[:, None], profile.controllers.slip.a.value, p.slip_speed_floor_m_s)
        fn = r.normal_force_n[k] * p.magic.mu(lam)
        est.append(obs.update(r.torque_meas_nm[k], r.wheel_speed_meas_rad_s[k], fn, r.dt_s)[0])
    est_a = np.array(est)
    levels = [(0.0, 0.4, 1000.0), (0.4, 0.8, 500.0), (0.8, 1.2, 0.0)]
    for lo, hi, force in levels:
        settled = window(r, lo + 0.2, hi)
        assert np.all(np.abs(est_a[settled] - force) <= 0.05 * 500.0), (lo, est_a[settled].round(1))
        if lo > 0:  # both steps are down: overshoot is undershoot below the new level
            assert np.min(est_a[window(r, lo + 0.02, hi)] - force) > -0.2 * 500.0


@pytest.mark.parametrize("ctrl", ["pid", "slip"])
def test_cli_sim_runs_pid_and_slip(cli, ctrl: str) -> None:
    code, out, _err = cli("sim", "--ctrl", ctrl, "--scenario", "table6", "--json")
    assert code == 0
    rec = json.loads(out)
    assert rec["ctrl"] == ctrl and rec["metrics"]["meaci"] > 0
