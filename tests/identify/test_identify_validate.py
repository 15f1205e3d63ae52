"""`crawlerbench validate`: near-zero error with the run's own profile, a visible error with a wrong J_c.

The step-validation scenario (Fig. 10: 0 -> 50 Nm at 3 s) is run through `crawlerbench run` on the
simulated plant; the log's crawler rate carries the Table 1 IMU noise, so "near zero" means: the RMS
rate error within 1.6x the log's own noise, the angle within 3 mrad and the final position within 1 %.
J_c is small next to the wheels' reflected inertia (3·J_w·(L2/R_w)² ≈ 4970 kg·m² with 60 mm wheels), so the wrong
profile multiplies it by 20 to make the difference plain.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from identify_helpers import cli_invoke, one_line_error, real_run

from crawlerbench.config import load_profile


@pytest.fixture(scope="module")
def step_run(tmp_path_factory):
    return real_run(tmp_path_factory.mktemp("step") / "run", "step-validation", seed=4)


@pytest.fixture(scope="module")
def wrong_inertia_profile(tmp_path_factory):
    data = yaml.safe_load(Path(load_profile().path).read_text())
    data["crawler"]["inertia_kgm2"]["value"] *= 20.0
    data["name"] = "lab-crawler-wrong-jc"
    path = tmp_path_factory.mktemp("prof") / "wrong-jc.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def validate_json(*args: str) -> dict:
    code, stdout, stderr = cli_invoke("validate", *args, "--json")
    assert code == 0, stderr
    return json.loads(stdout)


def test_same_profile_gives_near_zero_error(step_run):
    v = validate_json(str(step_run))
    assert v["samples"] == 500
    assert v["distance_log_rad"] > 0.3  # the crawler really moved
    assert abs(v["final_position_error_pct"]) < 1.0
    assert v["rms_rate_error_rad_s"] < 1.6 * v["rate_noise_floor_rad_s"]
    assert v["rms_angle_error_rad"] < 3e-3
    assert (step_run / "validate.png").stat().st_size > 10_000


def test_wrong_inertia_error_is_visible_and_reported(step_run, wrong_inertia_profile, tmp_path):
    good = validate_json(str(step_run), "--plot", str(tmp_path / "good.png"))
    bad = validate_json(str(step_run), "--profile", str(wrong_inertia_profile), "--plot", str(tmp_path / "bad.png"))
    assert bad["crawler_inertia_kgm2"] == pytest.approx(1200.0)
    assert bad["profile"] == "lab-crawler-wrong-jc"
    assert bad["rms_angle_error_rad"] > 3.0 * good["rms_angle_error_rad"]
    assert bad["rms_rate_error_smoothed_rad_s"] > 1.5 * good["rms_rate_error_smoothed_rad_s"]
    assert abs(bad["final_position_error_pct"]) > 2.0 * abs(good["final_position_error_pct"])
    code, stdout, _ = cli_invoke("validate", str(step_run), "--profile", str(wrong_inertia_profile),
                                 "--max-final-error", "0.3", "--plot", str(tmp_path / "bad2.png"))
    assert code == 1  # the verdict option turns the visible error into a failing exit code
    assert "J_c 1200" in stdout and "final position" in stdout


def test_commanded_torque_alignment_also_validates(step_run, tmp_path):
    v = validate_json(str(step_run), "--torque", "cmd", "--plot", str(tmp_path / "cmd.png"))
    assert abs(v["final_position_error_pct"]) < 1.0


def test_bad_inputs_are_one_line_errors(tmp_path, step_run):
    (tmp_path / "empty").mkdir()
    code, _, stderr = cli_invoke("validate", str(tmp_path / "empty"))
    assert code == 2
    assert "signals.csv" in one_line_error(stderr)
    code, _, stderr = cli_invoke("validate", str(step_run), "--torque", "both")
    assert code == 2
    assert "--torque" in one_line_error(stderr)
    code, _, stderr = cli_invoke("validate", str(step_run), "--profile", str(tmp_path / "missing.yaml"))
    assert code == 2
    assert "missing.yaml" in one_line_error(stderr)
