"""The identifiable quantities of a magic-formula curve, the slip-noise estimate and the fragment writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from crawlerbench.config import load_profile
from crawlerbench.config.profile import Profile
from crawlerbench.identify.fit import identifiable_quantities, mu_of, peak_region, rate_noise_rad_s
from crawlerbench.identify.fragment import profile_fragment
from crawlerbench.model.params import plant_params


def test_peak_matches_the_models_own_peak_search():
    mf = plant_params(load_profile().doc, "3wd").magic
    for wheel, expected_kind in ((0, "interior"), (1, "interior"), (2, "saturating")):
        p = [mf.b[wheel], mf.c[wheel], mf.d[wheel], mf.e[wheel]]
        k, mu_pk, lam_pk, kind = identifiable_quantities(p)
        assert kind == expected_kind
        assert k == pytest.approx(p[0] * p[1] * p[2])
        lam_grid, mu_grid = mf.peak(wheel)
        assert mu_pk == pytest.approx(mu_grid, rel=1e-6)
        if kind == "interior":
            assert lam_pk == pytest.approx(lam_grid, abs=1e-4)
        else:  # the knee: 99 % of the plateau, reached well before λ = 1
            assert mu_of(np.array(p), np.array([lam_pk]))[0] == pytest.approx(0.99 * mu_pk, rel=1e-4)
            assert lam_pk < 0.05


def test_slope_at_zero_is_the_slip_stiffness():
    p = np.array([8.92, 1.94, 0.13, 0.79])
    h = 1e-7
    slope = (mu_of(p, np.array([h]))[0] - mu_of(p, np.array([-h]))[0]) / (2 * h)
    assert slope == pytest.approx(identifiable_quantities(p)[0], rel=1e-6)
    half, lo, hi = peak_region(p, identifiable_quantities(p)[1])
    assert 0 < half < lo < identifiable_quantities(p)[2] < hi


def test_rate_noise_estimate_recovers_white_noise():
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 0.02
    sigma = 1.33e-3
    rate = 0.05 * np.sin(0.3 * t) + rng.normal(0, sigma, t.size)
    from scipy.signal import savgol_coeffs

    g = float(np.sum(savgol_coeffs(15, 2) ** 2))
    assert rate_noise_rad_s(rate, 15, 2) == pytest.approx(sigma * np.sqrt(g), rel=0.1)


def test_fragment_without_fits_keeps_the_profile_wheels():
    prof = load_profile().doc
    text = profile_fragment({}, prof, ["runs/a"], "2026-01-01")
    wheels = yaml.safe_load(text)["wheels"]
    assert [w["b"] for w in wheels] == pytest.approx([w.b for w in prof.wheels])
    assert wheels[0]["source"] == prof.wheels[0].source
    data = yaml.safe_load(Path(load_profile().path).read_text(encoding="utf-8"))
    Profile.model_validate({**data, "wheels": wheels})
