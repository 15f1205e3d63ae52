"""Surface schedules (time / angle / per wheel / per row) and the Table 1 sensor model."""

from __future__ import annotations

import numpy as np
import pytest

from crawlerbench.config.scenario import Surface
from crawlerbench.model.sensors import SensorModel, SensorSpec
from crawlerbench.model.surface import SurfaceSchedule


def test_time_schedule_table6(profile):
    from crawlerbench.config import load_scenario

    sch = SurfaceSchedule.from_surfaces([load_scenario("table6").doc.surface])
    xi = [sch.evaluate(t, np.array([0.0]))[0, 0] for t in (0.0, 0.19, 0.2, 0.45, 0.6, 0.79, 0.8, 0.99)]
    assert xi == pytest.approx([1.33, 1.33, 1.0, 0.9, 0.53, 0.53, 1.0, 1.0])


def test_angle_schedule_per_wheel_and_per_row():
    by_angle = Surface(by="angle", schedule=[{"at": -2.0, "xi": 1.0}, {"at": -0.5, "xi": (0.5, 0.6, 0.7)}])
    by_time = Surface(schedule=[{"at": 0.0, "xi": 0.8}])
    sch = SurfaceSchedule.from_surfaces([by_angle, by_time])
    xi = sch.evaluate(100.0, np.array([-1.0, -1.0]))
    assert xi.tolist() == [[1.0, 1.0, 1.0], [0.8, 0.8, 0.8]]
    xi = sch.evaluate(0.0, np.array([-0.4, 5.0]))
    assert xi.tolist() == [[0.5, 0.6, 0.7], [0.8, 0.8, 0.8]]


@pytest.fixture()
def spec(profile):
    return SensorSpec.from_profile(profile.sensors)


def _run(spec, seed, n=500, batch=2):
    sm = SensorModel(spec, batch=batch, seed=seed)
    out = []
    for k in range(n):
        t = k / 50.0
        r = sm.measure(t, np.full(batch, t), np.full(batch, 0.05 + t), np.full((batch, 3), 1.0 + t),
                       np.full((batch, 3), t), np.full((batch, 3), 40.0))
        out.append(np.concatenate([r.crawler_rate_rad_s, r.wheel_speed_rad_s.ravel(), r.torque_nm.ravel()]))
    return np.array(out)


def test_same_seed_same_measurements(spec):
    a, b, c = _run(spec, 7), _run(spec, 7), _run(spec, 8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_imu_is_sampled_at_43hz_and_held(spec):
    sm = SensorModel(spec.noiseless(), batch=1)
    rates = []
    for k in range(500):  # 10 s polled at 50 Hz, true rate ramps so every new sample differs
        t = k / 50.0
        rates.append(sm.measure(t, np.zeros(1), np.array([t]), np.zeros((1, 3)), np.zeros((1, 3)),
                                np.zeros((1, 3))).crawler_rate_rad_s[0])
    new_samples = np.count_nonzero(np.diff(rates)) + 1
    assert new_samples == pytest.approx(430, abs=2)  # 43 Hz for 10 s; the rest are held values


def test_noise_variances_match_table1(spec):
    sm = SensorModel(spec, batch=2000, seed=1)
    r = sm.measure(0.0, np.zeros(2000), np.zeros(2000), np.zeros((2000, 3)), np.zeros((2000, 3)),
                   np.zeros((2000, 3)))
    assert np.var(r.crawler_rate_rad_s) == pytest.approx(1.77e-6, rel=0.1)
    assert np.var(r.torque_nm) == pytest.approx(4.85e-8, rel=0.1)
    assert np.all(r.wheel_speed_rad_s == 0.0)  # encoder noise ~0 (Table 1)
