"""Round trip on the simulator: run accel-brake with the built-in wheels, fit, recover what is identifiable.

Tolerances (stated in docs/identify.md): peak μ within 5 % on every wheel; wheel 2, whose curve rises
slowly enough to be resolved by the slip noise, also its slip stiffness within 10 % and peak slip
within 10 %; wheels 1 and 3 rise within the slip noise (B·C·D = 17.6 and 180): the fit must say the
stiffness is not resolved and give a lower bound that the truth satisfies; wheel 1's true peak slip
lies inside the reported region where μ is within 1 % of its peak.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from identify_helpers import cli_invoke, real_run, write_sim_run

from crawlerbench.config import load_profile
from crawlerbench.config.profile import Profile
from crawlerbench.identify import fit_runs, identifiable_quantities, load_run
from crawlerbench.model.traction import MagicFormula


@pytest.fixture(scope="module")
def accel_brake_run(tmp_path_factory):
    return real_run(tmp_path_factory.mktemp("ab") / "run", "accel-brake", seed=0)


@pytest.fixture(scope="module")
def fitted(accel_brake_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "wheels.yaml"
    code, stdout, stderr = cli_invoke("fit", str(accel_brake_run), "--out", str(out), "--json")
    assert code == 0, stderr
    return json.loads(stdout), out, stderr


def truth(wheel: int) -> tuple[float, float, float, str]:
    w = load_profile().doc.wheels[wheel - 1]
    return identifiable_quantities([w.b, w.c, w.d, w.e])


def by_wheel(report: dict) -> dict[int, dict]:
    return {w["wheel"]: w for w in report["wheels"]}


def test_peak_mu_recovered_on_every_wheel(fitted):
    wheels = by_wheel(fitted[0])
    assert sorted(wheels) == [1, 2, 3]
    for wheel, w in wheels.items():
        true_mu = truth(wheel)[1]
        assert w["peak_mu"]["value"] == pytest.approx(true_mu, rel=0.05), wheel
        assert w["passes_peak"], wheel


def test_wheel2_stiffness_and_peak_slip_recovered(fitted):
    w = by_wheel(fitted[0])[2]
    k_true, _, lam_true, kind = truth(2)
    assert kind == "interior" and w["peak_slip"]["kind"] == "interior"
    assert w["stiffness_resolved"]
    assert w["slip_stiffness"]["value"] == pytest.approx(k_true, rel=0.10)
    assert w["peak_slip"]["value"] == pytest.approx(lam_true, rel=0.10)
    assert w["r2"] > 0.9


def test_steep_wheels_report_unresolved_stiffness_with_a_true_lower_bound(fitted):
    wheels = by_wheel(fitted[0])
    for wheel in (1, 3):
        w = wheels[wheel]
        assert not w["stiffness_resolved"], wheel
        assert w["stiffness_lower_bound"] <= truth(wheel)[0], wheel
        assert any("not resolved" in m for m in w["warnings"]), w["warnings"]
    lo, hi = wheels[1]["peak_slip"]["within_1pct_of_peak"]
    assert lo <= truth(1)[2] <= hi


def test_fragment_merges_into_a_valid_profile(fitted):
    report, out, _ = fitted
    fragment = yaml.safe_load(out.read_text())
    base = yaml.safe_load(Path(load_profile().path).read_text())
    merged = {**base, "wheels": fragment["wheels"]}
    prof = Profile.model_validate(merged)
    for i, w in enumerate(prof.wheels):
        assert w.source.startswith("estimate: fitted by crawlerbench fit from ")
        assert f"R²={by_wheel(report)[i + 1]['r2']:.3f}" in w.source
        assert w.b == pytest.approx(by_wheel(report)[i + 1]["params"]["b"], rel=1e-5)


def test_r2_matches_a_hand_computation(accel_brake_run, fitted):
    """R² = 1 − Σw(μ − μ̂)² / Σw(μ − μ̄_w)², μ̂ from the model's own MagicFormula, w the fit's weights."""
    fits, _ = fit_runs([load_run(accel_brake_run)])
    report = by_wheel(fitted[0])
    for wheel, f in fits.items():
        b, c, d, e = (np.array([v]) for v in f.params)
        mu_hat = MagicFormula(b, c, d, e).mu(f.data.slip[:, None])[:, 0]
        w = f.weight
        mean_w = np.sum(w * f.data.mu) / np.sum(w)
        r2 = 1 - np.sum(w * (f.data.mu - mu_hat) ** 2) / np.sum(w * (f.data.mu - mean_w) ** 2)
        assert f.r2 == pytest.approx(r2, rel=1e-9)
        assert report[wheel]["r2"] == pytest.approx(r2, rel=1e-9)  # the CLI reports the same number
        assert 0.5 < r2 <= 1.0


def test_data_below_the_peak_is_warned_about(tmp_path):
    """The step-validation run (NOM, 50 Nm) never takes a wheel past its peak."""
    run = write_sim_run(tmp_path / "step", scenario="step-validation", seed=1)
    code, stdout, stderr = cli_invoke("fit", str(run), "--wheel", "2", "--json", "--plot", str(tmp_path / "f.png"))
    assert code == 0, stderr
    w = json.loads(stdout)["wheels"][0]
    assert not w["passes_peak"]
    assert "never passes the peak" in stderr or any("never passes the peak" in m for m in w["warnings"])
    assert (tmp_path / "f.png").stat().st_size > 10_000
