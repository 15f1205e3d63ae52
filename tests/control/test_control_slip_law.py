"""The slip law's parts: smooth slip, κ, desired slip, switching, supervisor hysteresis, and the
derived torque actually producing ė = −k·e − ρ·s(e) on the model it was derived from."""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.control import Measurement, TorqueLimiter, driven_mask
from crawlerbench.control.pid import Pid
from crawlerbench.control.slip import (
    NominalModel,
    SlipController,
    SlipLawParams,
    Supervisor,
    desired_slip,
    smooth_slip,
    switching,
)

R_W, L2, J_W, B_W, J_C = 0.04, 0.54, 0.25, 0.5, 20.0
FLOOR = 0.1 * 0.05 * L2


def slip_of(omega: float, rate: float, a: float = 40.0):
    return smooth_slip(np.full((1, 3), omega), np.array([rate]), R_W, L2, a, FLOOR)


def test_smooth_slip_matches_eq12_away_from_the_switch() -> None:
    v = 0.05 * L2
    for ratio in (1.5, 2.0, 5.0):  # accelerating: λ = 1 − v/(R ω)
        st = slip_of(ratio * v / R_W, 0.05)
        assert st.slip[0, 0] == pytest.approx(1.0 - 1.0 / ratio, abs=2e-3)
    for ratio in (0.5, 0.8):  # braking: λ = (R ω − v)/v
        st = slip_of(ratio * v / R_W, 0.05)
        assert st.slip[0, 0] == pytest.approx(ratio - 1.0, abs=2e-3)


def test_kappa_is_the_inverse_slope_of_the_smooth_slip() -> None:
    v = 0.05 * L2
    for x in (0.8, 0.97, 1.0, 1.03, 1.075, 1.3, 3.0):
        h = 1e-6
        lo = slip_of((x - h) * v / R_W, 0.05).slip[0, 0]
        hi = slip_of((x + h) * v / R_W, 0.05).slip[0, 0]
        kappa = slip_of(x * v / R_W, 0.05).kappa[0, 0]
        assert kappa == pytest.approx(2 * h / (hi - lo), rel=1e-4)
        assert kappa > 0


def test_bidirectional_slip_is_the_same_backwards() -> None:
    v = 0.05 * L2
    fwd = slip_of(1.2 * v / R_W, 0.05)
    bwd = slip_of(-1.2 * v / R_W, -0.05)
    assert bwd.slip[0, 0] == pytest.approx(fwd.slip[0, 0])
    assert fwd.direction[0, 0] == 1.0 and bwd.direction[0, 0] == -1.0


def test_standstill_is_guarded() -> None:
    rest = slip_of(0.0, 0.0)
    assert np.all(rest.slip == 0.0) and not rest.moving.any()
    spinning = slip_of(5.0, 0.0)  # wheel turns, crawler does not move: full slip
    assert spinning.slip[0, 0] > 0.98  # 1 − floor/(R ω): the speed floor bounds it just below 1
    assert np.all(np.isfinite(spinning.kappa))


def test_desired_slip_follows_the_sign_of_the_slip() -> None:
    np.testing.assert_array_equal(desired_slip(np.array([0.2, 0.0, -0.3]), 0.07), [0.07, 0.07, -0.07])


def test_boundary_switching_is_linear_inside_the_layer_and_sign_outside() -> None:
    e = np.array([-0.1, -0.01, 0.0, 0.005, 0.05])
    np.testing.assert_allclose(switching(e, "boundary", 0.02), [-1.0, -0.5, 0.0, 0.25, 1.0])
    np.testing.assert_array_equal(switching(e, "sign", 0.02), [-1.0, -1.0, 0.0, 1.0, 1.0])


def test_supervisor_hysteresis_and_undriven_wheels() -> None:
    sup = Supervisor(0.10, 0.05, driven_mask([1, 3]))
    sup.reset(1)
    seq = [0.02, 0.08, 0.11, 0.08, 0.06, 0.049, 0.07, -0.12, -0.06, -0.04]
    expected = [False, False, True, True, True, False, False, True, True, False]
    got = [bool(sup.update(np.full((1, 3), s))[0, 0]) for s in seq]
    assert got == expected
    sup.update(np.full((1, 3), 0.5))
    assert sup.on[0].tolist() == [True, False, True]


def crawler_accel(rate: np.ndarray, f: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The synthetic crawler (Eq. 7 without gravity): what the test integrates, not the controller."""
    return L2 * (f.sum(axis=1) - 0.01 * normal.sum(axis=1)) / J_C


def synthetic_nominal(mu_peak: float = 0.15, normal_n: float = 3000.0) -> NominalModel:
    def traction(slip: np.ndarray, normal: np.ndarray) -> np.ndarray:
        return normal * mu_peak * np.tanh(slip / 0.05)

    return NominalModel(
        wheel_radius_m=R_W,
        wheel_inertia_kgm2=J_W,
        wheel_viscous_nms_per_rad=B_W,
        contact_radius_m=L2,
        normal_force_n=lambda th: np.full((np.shape(th)[0], 3), normal_n),
        traction_n=traction,
    )


@pytest.mark.parametrize("kind", ["sign", "boundary"])
@pytest.mark.parametrize("ratio", [1.02, 1.3, 0.9])
def test_sliding_torque_gives_the_designed_error_dynamics(kind: str, ratio: float) -> None:
    """Put the torque into the exact wheel + crawler model it was derived from:
    ė = −k·e − R_w·ρ_r·s(e)/(κ·J_w·v) − x·v̇/(κ·v)  (the last term: no crawler feedforward)."""
    nom = synthetic_nominal()
    params = SlipLawParams(switching=kind)
    limiter = TorqueLimiter(1e6, driven_mask([1, 2, 3]))
    ctrl = SlipController(Pid(0, 0, 0, 552.8, 1e6), limiter, nom, params, 0.05, FLOOR)
    ctrl.reset(1)
    rate = np.array([0.05])
    omega = np.full((1, 3), ratio * 0.05 * L2 / R_W)
    m = Measurement(0.0, rate, np.array([-1.1]), omega, np.zeros((1, 3)))
    st = smooth_slip(omega, rate, R_W, L2, params.a, FLOOR)
    normal = nom.normal_force_n(np.array([-1.1]))
    force = st.direction * nom.traction_n(st.slip, normal)
    tau = ctrl.sliding_torque(m, st, force)
    omega_dot = (tau - R_W * force - B_W * omega) / J_W
    rate_dot = crawler_accel(rate, force, normal)
    h = 1e-7
    later = smooth_slip(omega + h * omega_dot, rate + h * rate_dot, R_W, L2, params.a, FLOOR)
    e = st.slip - desired_slip(st.slip, params.desired_slip)
    gain = R_W / (st.kappa * J_W * st.contact_speed_m_s)  # slip rate per Nm of switching torque
    x = st.wheel_speed_m_s / st.contact_speed_m_s
    coupling = x * (L2 * rate_dot[:, None]) / (st.kappa * st.contact_speed_m_s)
    expected = -params.k_per_s * e - gain * params.rho_nm * switching(e, kind, params.boundary_layer) - coupling
    np.testing.assert_allclose((later.slip - st.slip) / h, expected, rtol=1e-3, atol=1e-6)


def test_limiter_nan_inf_give_zero_and_fault_clamp_and_undriven() -> None:
    lim = TorqueLimiter(54.0, driven_mask([1, 3]))
    torque, fault = lim.apply(np.array([[np.nan, 10.0, 100.0], [np.inf, 5.0, -np.inf], [-80.0, 70.0, 20.0]]))
    np.testing.assert_array_equal(torque, [[0.0, 0.0, 54.0], [0.0, 0.0, 0.0], [-54.0, 0.0, 20.0]])
    assert fault.tolist() == [True, True, False]
    nan_on_undriven, f2 = lim.apply(np.array([[1.0, np.nan, 1.0]]))
    assert nan_on_undriven.tolist() == [[1.0, 0.0, 1.0]] and f2.tolist() == [False]


def test_slip_controller_nan_measurement_never_gives_nan_torque() -> None:
    nom = synthetic_nominal()
    limiter = TorqueLimiter(54.0, driven_mask([1, 2, 3]))
    ctrl = SlipController(Pid(2436, 1241, -1.006, 552.8, 54.0), limiter, nom, SlipLawParams(), 0.05, FLOOR)
    ctrl.reset(2)
    omega = np.array([[np.nan, 0.7, 0.7], [0.7, 0.7, 0.7]])
    m = Measurement(0.0, np.array([np.nan, 0.05]), np.array([-1.1, -1.1]), omega, np.zeros((2, 3)))
    for _ in range(3):
        out = ctrl.update(m, 0.02)
        assert np.all(np.isfinite(out.torque_nm))
        assert out.fault.tolist() == [True, False]
        assert np.all(out.torque_nm[0] == 0.0)


def test_slip_estimate_filter_comes_from_the_profile(tmp_path) -> None:
    """rate_filter_time_s is a sourced profile value: 0 gives the slip estimate the raw IMU rate."""
    import yaml

    from crawlerbench.config import load_profile, load_scenario
    from crawlerbench.config.loader import DEFAULT_PROFILE, resolve
    from crawlerbench.control.factory import make_controller

    scenario = load_scenario("nom").doc
    prof = load_profile().doc
    assert (make_controller("slip", prof, "3wd", scenario).params.rate_filter_time_s
            == prof.controllers.slip.rate_filter_time_s.value > 0)
    doc = yaml.safe_load(resolve(DEFAULT_PROFILE, "profiles").read_text())
    doc["controllers"]["slip"]["rate_filter_time_s"] = {"value": 0.0, "source": "estimate: test, raw rate"}
    path = tmp_path / "raw-rate.yaml"
    path.write_text(yaml.safe_dump(doc))
    ctrl = make_controller("slip", load_profile(path).doc, "3wd", scenario)
    assert ctrl.params.rate_filter_time_s == 0.0
    rate = np.array([0.031])
    assert ctrl._filtered_rate(rate, np.full((1, 3), 0.5), 0.02)[0] == 0.031  # no filter: the IMU itself
