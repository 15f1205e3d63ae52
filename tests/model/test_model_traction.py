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
