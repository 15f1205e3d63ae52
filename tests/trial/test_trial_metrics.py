"""compute_metrics against hand computations (model.md §8)."""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.trial.metrics import compute_metrics


def _signals():
    t = np.array([0.0, 0.5, 1.0, 1.5])
    angle = np.array([-1.1, -1.08, -1.05, -1.02])
    rate = np.array([0.0, 0.04, 0.06, 0.05])
    slip = np.array([[0.1, 0.5, -0.2], [0.0, 0.3, 0.2], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.2]])
    torque = np.array([[10.0, 99.0, -20.0], [10.0, 99.0, 20.0], [30.0, 99.0, 0.0], [10.0, 99.0, 10.0]])
    omega = np.array([[1.0, 5.0, 1.0], [1.0, 5.0, 2.0], [2.0, 5.0, 1.0], [1.0, 5.0, 1.0]])
    return t, angle, rate, slip, torque, omega


def test_metrics_equal_hand_computation():
    t, angle, rate, slip, torque, omega = _signals()
    driven = [True, False, True]  # 2wd: wheel 2's (large) slip and torque must not count
    m = compute_metrics(t, 0.05, angle, rate, slip, torque, omega, driven)
    assert m.duration_s == pytest.approx(2.0)  # 4 samples of 0.5 s
    assert m.distance_rad == pytest.approx(0.08)
    assert m.mean_abs_slip == pytest.approx((0.1 + 0.2 + 0.0 + 0.2 + 0.1 + 0.0 + 0.1 + 0.2) / 8)
    assert m.iae == pytest.approx((0.05 + 0.01 + 0.01 + 0.0) * 0.5 / 2.0)
    assert m.meaci == pytest.approx((30 + 30 + 30 + 20) / 4)
    energy = (10 * 1 + 20 * 1 + 10 * 1 + 20 * 2 + 30 * 2 + 0 + 10 * 1 + 10 * 1) * 0.5
    assert m.energy_j == pytest.approx(energy)
    assert m.energy_per_rad == pytest.approx(energy / 0.08)
    assert np.isnan(m.mean_abs_slip_per_wheel[1])
    assert m.mean_abs_slip_per_wheel[0] == pytest.approx(0.075)


def test_theta_end_overrides_last_sample_and_standstill_gives_no_energy_per_rad():
    t, angle, rate, slip, torque, omega = _signals()
    m = compute_metrics(t, 0.05, angle, rate, slip, torque, omega, [True, True, True], theta_end_rad=-1.0)
    assert m.distance_rad == pytest.approx(0.1)
    still = compute_metrics(t, 0.05, np.full(4, -1.1), rate, slip, torque, omega, [True, True, True])
    assert np.isnan(still.energy_per_rad) and still.as_dict()["energy_per_rad"] is None


def test_batched_metrics_match_per_row():
    t, angle, rate, slip, torque, omega = _signals()
    b_angle = np.stack([angle, angle * 2], axis=1)
    b_rate = np.stack([rate, rate], axis=1)
    b_w = [np.stack([x, x], axis=1) for x in (slip, torque, omega)]
    m = compute_metrics(t, 0.05, b_angle, b_rate, *b_w, [True, False, True])
    single = compute_metrics(t, 0.05, angle, rate, slip, torque, omega, [True, False, True])
    assert m.iae[0] == pytest.approx(single.iae) and m.distance_rad[1] == pytest.approx(2 * single.distance_rad)
    assert m.as_dict(row=0)["meaci"] == pytest.approx(single.meaci)


def test_bad_shapes_are_reported():
    t, angle, rate, slip, torque, omega = _signals()
    with pytest.raises(ValueError, match="slip: expected 4 samples x 3 wheels"):
        compute_metrics(t, 0.05, angle, rate, slip[:, :2], torque, omega, [True, True, True])


def test_table7_units_eq41_normalised_torque_and_eq42_as_printed():
    """MEACI (Eq. 41) in units of the nominal torque; IAE (Eq. 42) as printed: Σ|e| over samples / duration."""
    t, angle, rate, slip, torque, omega = _signals()
    m = compute_metrics(t, 0.05, angle, rate, slip, torque, omega, [True, False, True], torque_nominal_nm=42.0)
    assert m.meaci_nominal == pytest.approx((30 + 30 + 30 + 20) / 4 / 42.0)
    assert m.iae_paper == pytest.approx((0.05 + 0.01 + 0.01 + 0.0) / 2.0)
    assert m.iae_paper == pytest.approx(m.iae / 0.5)  # the sample period: rate_hz x the mean error
    d = m.as_dict()
    assert d["meaci_nominal"] == pytest.approx(m.meaci_nominal) and d["iae_paper"] == pytest.approx(m.iae_paper)
    unknown = compute_metrics(t, 0.05, angle, rate, slip, torque, omega, [True, False, True])
    assert np.isnan(unknown.meaci_nominal) and unknown.as_dict()["meaci_nominal"] is None
