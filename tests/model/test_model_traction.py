"""Magic formula peaks (model.md §5), slip definitions (Eq. 12, Eqs. 15-16) and their guards."""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.model.params import plant_params
from crawlerbench.model.traction import slip_ratio, smooth_slip


@pytest.fixture(scope="module")
def magic(profile):
    return plant_params(profile, "3wd").magic


def test_peaks_match_model_md(magic):
    lam1, mu1 = magic.peak(0)
    lam2, mu2 = magic.peak(1)
    assert lam1 == pytest.approx(0.109, abs=0.003) and mu1 == pytest.approx(0.181, abs=0.002)
    assert lam2 == pytest.approx(0.158, abs=0.003) and mu2 == pytest.approx(0.130, abs=0.002)


def test_wheel3_saturates_from_005(magic):
    lam = np.linspace(0.0, 1.0, 2001)[:, None] * np.ones(3)
    mu3 = magic.mu(lam)[:, 2]
    assert np.all(np.diff(mu3) >= -1e-12)  # never falls: a saturating curve
    assert mu3[100] >= 0.97 * mu3[-1]  # λ = 0.05 already gives 97 % of the plateau
    assert mu3[-1] == pytest.approx(0.158, abs=0.002)


def test_wheels_1_and_2_fall_past_the_peak(magic):
    mu = magic.mu(np.array([[1.0, 1.0, 1.0]]))[0]
    assert mu[0] < 0.7 * magic.peak(0)[1] and mu[1] < 0.7 * magic.peak(1)[1]


def test_formula_is_odd_and_slope_is_its_derivative(magic):
    lam = np.linspace(-0.9, 0.9, 37)[:, None] * np.ones(3)
    assert np.allclose(magic.mu(-lam), -magic.mu(lam))
    h = 1e-7
    _, slope = magic.mu_and_slope(lam)
    fd = (magic.mu(lam + h) - magic.mu(lam - h)) / (2 * h)
    assert np.allclose(slope, fd, rtol=1e-4, atol=1e-6)


def test_slip_ratio_branches_match_eq12():
    # accelerating: (ωR − v)/(ωR); braking: (ωR − v)/v
    assert slip_ratio(np.array(0.04), np.array(0.03), 1e-3) == pytest.approx(0.25)
    assert slip_ratio(np.array(0.03), np.array(0.04), 1e-3) == pytest.approx(-0.25)
    # a spinning wheel on a still crawler, a locked wheel on a moving one
    assert slip_ratio(np.array(0.02), np.array(0.0), 1e-3) == pytest.approx(1.0)
    assert slip_ratio(np.array(0.0), np.array(0.02), 1e-3) == pytest.approx(-1.0)


def test_slip_ratio_guarded_at_standstill_and_signed_in_reverse():
    assert slip_ratio(np.array(0.0), np.array(0.0), 1e-3) == 0.0
    # reversing: the wheel drives backwards faster than the crawler moves back -> negative traction
    assert slip_ratio(np.array(-0.04), np.array(-0.03), 1e-3) == pytest.approx(-0.25)


def test_smooth_slip_follows_true_slip_and_is_finite_at_rest():
    v = np.array(0.027)
    for ratio in (2.0, 1.5, 0.5):
        true = float(slip_ratio(ratio * v, v, 1e-3))
        assert float(smooth_slip(ratio * v, v, 40.0, 1e-3)) == pytest.approx(true, abs=0.01)
    assert np.isfinite(smooth_slip(np.array(0.0), np.array(0.0), 40.0, 1e-3))
    assert float(smooth_slip(np.array(-2 * 0.027), np.array(-0.027), 40.0, 1e-3)) == pytest.approx(-0.5, abs=0.01)


def _eq12(w: float, v: float) -> float:
    """Eq. 12 as printed (model.md §4): the accelerating branch over R_w·ω, the braking one over v."""
    if w == v:
        return 0.0
    accelerating = abs(w) > abs(v) if w * v >= 0 else True  # opposite signs: the wheel drives against v
    lam = (w - v) / (abs(w) if accelerating else abs(v))
    return float(np.clip(lam, -1.0, 1.0))


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_smooth_slip_is_eq12_away_from_standstill_and_the_switch(direction):
    """Eqs. 15-16 approximate Eq. 12: within 1 % of it wherever R_w·ω/v is 15 % or more from 1."""
    a, floor = 40.0, 2.7e-3
    v = direction * 0.027  # the lab's 0.05 rad/s at the contact
    for ratio in (0.0, 0.3, 0.6, 0.85, 1.15, 1.5, 2.0, 4.0, 10.0):
        w = ratio * v
        assert float(smooth_slip(np.array(w), np.array(v), a, floor)) == pytest.approx(_eq12(w, v), abs=0.01), ratio


def test_smooth_slip_near_standstill_never_contradicts_eq12():
    """At rest it is 0; below the floor it carries Eq. 12's sign (or reads 0), never the opposite one."""
    a, floor = 40.0, 2.7e-3
    assert float(smooth_slip(np.array(0.0), np.array(0.0), a, floor)) == 0.0
    speeds = np.linspace(-0.01, 0.01, 81)
    for w in speeds:
        for v in speeds:
            lam = float(smooth_slip(np.array(w), np.array(v), a, floor))
            assert lam * _eq12(w, v) >= 0.0, (w, v, lam, _eq12(w, v))
    # a wheel spinning under a crawler at rest slips the way it turns (forward spin: positive traction)
    assert float(smooth_slip(np.array(0.02), np.array(0.0), a, floor)) > 0.8
    assert float(smooth_slip(np.array(-0.02), np.array(0.0), a, floor)) < -0.8


def test_the_controller_uses_the_same_smooth_slip():
    from crawlerbench.control.slip import smooth_slip as controller_slip

    rng = np.random.default_rng(3)
    omega = rng.uniform(-0.3, 0.3, (50, 3))
    rate = rng.uniform(-0.02, 0.02, 50)
    st = controller_slip(omega, rate, 0.04, 0.54, 40.0, 2.7e-3)
    model = smooth_slip(0.04 * omega, 0.54 * rate[:, None], 40.0, 2.7e-3)
    np.testing.assert_allclose(st.direction * st.slip, model, rtol=1e-12, atol=1e-12)  # a compiled copy may round
