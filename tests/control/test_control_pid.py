"""PID: Table 4 gains, stable discretisation, anti-windup, reference from the scenario."""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.control import Measurement
from crawlerbench.control.factory import make_controller
from crawlerbench.control.pid import Pid, PidController, derivative_filter_pole

N_TABLE4 = 552.8
BUS_CEILING_HZ = 800.0  # spec/can.md "Bus load"


def meas(rate: float | np.ndarray, t_s: float = 0.0) -> Measurement:
    r = np.atleast_1d(np.asarray(rate, dtype=float))
    b = r.shape[0]
    return Measurement(t_s, r, np.full(b, -1.1), np.zeros((b, 3)), np.zeros((b, 3)))


@pytest.mark.parametrize("rate_hz", [50.0, BUS_CEILING_HZ])
def test_derivative_filter_pole_inside_unit_circle(rate_hz: float) -> None:
    pole = derivative_filter_pole(N_TABLE4, 1.0 / rate_hz, "backward")
    assert 0.0 < pole < 1.0


def test_forward_euler_would_be_unstable_at_50hz() -> None:
    assert abs(derivative_filter_pole(N_TABLE4, 1.0 / 50.0, "forward")) > 1.0


@pytest.mark.parametrize("rate_hz", [50.0, BUS_CEILING_HZ])
def test_derivative_filter_impulse_response_decays_at_pole_rate(rate_hz: float) -> None:
    """The implemented filter (not just the formula) decays geometrically with the pole."""
    dt = 1.0 / rate_hz
    pid = Pid(0.0, 0.0, 1.0, N_TABLE4, limit_nm=1e9)
    pid.reset(1)
    pid.update(np.array([0.0]), dt)
    out = [pid.update(np.array([1.0 if k == 0 else 0.0]), dt)[0] for k in range(30)]
    pole = derivative_filter_pole(N_TABLE4, dt)
    ratios = np.array(out[2:10]) / np.array(out[1:9])
    np.testing.assert_allclose(ratios, pole, rtol=1e-9)
    assert abs(out[-1]) < abs(out[1])


def test_proportional_and_integral_match_hand_computation() -> None:
    dt = 0.02
    pid = Pid(2436.0, 1241.0, 0.0, N_TABLE4, limit_nm=1e9)
    pid.reset(1)
    u = [pid.update(np.array([0.01]), dt)[0] for _ in range(5)]
    expected = [2436.0 * 0.01 + 1241.0 * 0.01 * dt * (k + 1) for k in range(5)]
    np.testing.assert_allclose(u, expected, rtol=1e-12)


def test_no_derivative_kick_on_first_sample() -> None:
    pid = Pid(0.0, 0.0, -1.006, N_TABLE4, limit_nm=1e9)
    pid.reset(1)
    assert pid.update(np.array([0.05]), 0.02)[0] == 0.0


def test_anti_windup_leaves_limit_promptly_when_error_reverses() -> None:
    dt, limit = 0.02, 54.0
    pid = Pid(2436.0, 1241.0, -1.006, N_TABLE4, limit_nm=limit)
    pid.reset(1)
    for _ in range(int(30.0 / dt)):  # 30 s hard in saturation
        u = pid.update(np.array([0.05]), dt)[0]
    assert limit <= u < limit + 5.0  # the integrator sits at the edge of the limit, not above it
    # the error reverses by a little: the output must leave the limit within two samples
    after = [float(np.clip(pid.update(np.array([-0.002]), dt)[0], -limit, limit)) for _ in range(2)]
    assert after[-1] < limit - 2.0


def test_without_anti_windup_the_output_would_stay_saturated() -> None:
    """Control for the test above: with tracking switched off the same reversal stays at the limit."""
    dt, limit = 0.02, 54.0
    pid = Pid(2436.0, 1241.0, -1.006, N_TABLE4, limit_nm=limit, tracking_time_s=1e12)
    pid.reset(1)
    for _ in range(int(30.0 / dt)):
        pid.update(np.array([0.05]), dt)
    after = [float(np.clip(pid.update(np.array([-0.002]), dt)[0], -limit, limit)) for _ in range(2)]
    assert after[-1] == limit


def test_nonfinite_error_gives_nan_and_keeps_state() -> None:
    pid = Pid(2436.0, 1241.0, -1.006, N_TABLE4, limit_nm=54.0)
    pid.reset(2)
    pid.update(np.array([0.01, 0.01]), 0.02)
    i_before = pid.integral_nm.copy()
    u = pid.update(np.array([np.nan, 0.01]), 0.02)
    assert np.isnan(u[0]) and np.isfinite(u[1])
    assert pid.integral_nm[0] == i_before[0]


def test_factory_pid_uses_table4_and_scenario_reference(profile, nom) -> None:
    ctrl = make_controller("pid", profile, "3wd", nom)
    assert isinstance(ctrl, PidController)
    assert (ctrl.pid.kp, ctrl.pid.ki, ctrl.pid.kd, ctrl.pid.n_rad_s) == (2436.0, 1241.0, -1.006, 552.8)
    assert ctrl.reference_rad_s == nom.reference_rad_s == 0.05
    ctrl.reset(1)
    out = ctrl.update(meas(0.05 - 0.001), 0.02)
    np.testing.assert_allclose(out.torque_nm, [[2436.0 * 0.001 + 1241.0 * 0.001 * 0.02] * 3])


def test_pid_2wd_leaves_wheel2_unpowered_and_clamps(profile, nom) -> None:
    ctrl = make_controller("pid", profile, "2wd", nom)
    ctrl.reset(1)
    out = ctrl.update(meas(0.0), 0.02)  # error 0.05 -> 122 Nm demanded, 84 Nm limit
    np.testing.assert_allclose(out.torque_nm, [[84.0, 0.0, 84.0]])


def test_pid_nan_measurement_gives_zero_torque_and_fault(profile, nom) -> None:
    ctrl = make_controller("pid", profile, "3wd", nom)
    ctrl.reset(2)
    out = ctrl.update(meas(np.array([np.nan, 0.04])), 0.02)
    assert out.fault.tolist() == [True, False]
    assert np.all(out.torque_nm[0] == 0.0) and np.all(np.isfinite(out.torque_nm))
