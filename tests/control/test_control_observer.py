"""Disturbance observer (Fig. 14): traction steps 1000 -> 500 -> 0 N every 0.4 s, open loop.

A synthetic single wheel J_w·ω̇ = τ − R_w·F_t(t) − b·ω integrated finely, sampled at 50 Hz; the
observer only sees the sampled torque and wheel speed and a (deliberately wrong) nominal traction.
"""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.control.observer import DisturbanceObserver

J_W, R_W, B_W = 0.25, 0.04, 0.5
STEPS = [(0.0, 1000.0), (0.4, 500.0), (0.8, 0.0)]


def true_traction(t_s: float) -> float:
    return [f for at, f in STEPS if t_s + 1e-12 >= at][-1]


def run(rate_hz: float, torque_nm: float = 54.0, nominal_n: float = 300.0) -> tuple[np.ndarray, np.ndarray]:
    dt = 1.0 / rate_hz
    sub = 200
    obs = DisturbanceObserver(0.03, J_W, R_W, B_W)
    obs.reset(1)
    omega = 0.7
    times, estimates = [], []
    for k in range(round(1.2 * rate_hz)):
        t = k * dt
        # the torque applied over the last interval is what the torque sensor reports
        est = obs.update(np.full((1, 3), torque_nm), np.full((1, 3), omega), np.full((1, 3), nominal_n), dt)
        times.append(t)
        estimates.append(est[0, 0])
        h = dt / sub
        for j in range(sub):
            f = true_traction(t + j * h)
            omega += h * (torque_nm - R_W * f - B_W * omega) / J_W
    return np.array(times), np.array(estimates)


@pytest.mark.parametrize("rate_hz", [50.0, 200.0])
def test_observer_converges_within_5_percent_in_0_2_s_without_overshoot(rate_hz: float) -> None:
    t, est = run(rate_hz)
    for i, (at, force) in enumerate(STEPS):
        before = 300.0 if i == 0 else STEPS[i - 1][1]
        step = abs(force - before)
        end = STEPS[i + 1][0] if i + 1 < len(STEPS) else 1.2
        window = (t >= at + 0.2 - 1e-9) & (t < end - 1e-9)
        # the sample at at+dt only sees the interval before the step; allow settling from the next one
        assert np.all(np.abs(est[window] - force) <= 0.05 * step), (at, est[window])
        seg = (t > at) & (t < end - 1e-9)
        overshoot = np.max(np.sign(force - before) * (est[seg] - force))
        assert overshoot < 0.2 * step


def test_observer_settling_takes_about_0_1_to_0_2_s() -> None:
    """A filter, not a pass-through: the 1000 -> 500 step is not within 5 % for the first 0.06 s."""
    t, est = run(50.0)
    early = (t > 0.4) & (t <= 0.46 + 1e-9)
    assert np.all(np.abs(est[early] - 500.0) > 25.0)


def test_observer_ignores_nonfinite_samples() -> None:
    obs = DisturbanceObserver(0.03, J_W, R_W, B_W)
    obs.reset(1)
    obs.update(np.full((1, 3), 40.0), np.full((1, 3), 0.7), np.full((1, 3), 900.0), 0.02)
    before = obs.disturbance_nm.copy()
    obs.update(np.array([[np.nan, 40.0, 40.0]]), np.full((1, 3), 0.7), np.full((1, 3), 900.0), 0.02)
    assert np.all(np.isfinite(obs.disturbance_nm))
    assert obs.disturbance_nm[0, 0] == before[0, 0]  # held
    assert obs.disturbance_nm[0, 1] != before[0, 1]  # still filtering
