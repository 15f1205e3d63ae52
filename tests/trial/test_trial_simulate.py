"""The model-only loop and the calibration facts other layers rely on (docs/model.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from crawlerbench.config import load_scenario
from crawlerbench.control.factory import make_controller
from crawlerbench.trial.metrics import metrics_of
from crawlerbench.trial.simulate import simulate


def run(profile, setup, ctrl, scenario, **kw):
    sc = load_scenario(scenario).doc
    return simulate(profile, setup, sc, make_controller(ctrl, profile, setup, sc), **kw)


def moving_average(x: np.ndarray, n: int = 50) -> np.ndarray:
    return np.convolve(x, np.ones(n) / n, mode="valid")


def test_signals_have_the_documented_shapes_and_are_seeded(profile):
    a = run(profile, "3wd", "pid", "nom", duration_s=2.0, seed=5)
    b = run(profile, "3wd", "pid", "nom", duration_s=2.0, seed=5)
    c = run(profile, "3wd", "pid", "nom", duration_s=2.0, seed=6)
    assert a.t_s.shape == (100,) and a.crawler_rate_rad_s.shape == (100, 1) and a.slip.shape == (100, 1, 3)
    assert np.array_equal(a.crawler_rate_meas_rad_s, b.crawler_rate_meas_rad_s)
    assert np.array_equal(a.torque_cmd_nm, b.torque_cmd_nm)
    assert not np.array_equal(a.crawler_rate_meas_rad_s, c.crawler_rate_meas_rad_s)


def test_3wd_pid_tracks_the_reference_within_20_percent_on_nom(profile):
    r = run(profile, "3wd", "pid", "nom")
    avg = moving_average(r.crawler_rate_rad_s[:, 0])  # the paper's 50-sample moving average
    settled = avg[250:]  # after 5 s
    assert np.all((settled > 0.04) & (settled < 0.06))
    assert np.all(r.torque_cmd_nm <= 54.0 + 1e-9)


def test_surfaces_s1_and_s2_slip_more_than_nom(profile):
    slip = {s: metrics_of(run(profile, "3wd", "pid", s, duration_s=10.0)).mean_abs_slip[0] for s in ("nom", "s1", "s2")}
    assert slip["nom"] < slip["s1"] < slip["s2"]


def test_2wd_cannot_start_on_s2(profile):
    r = run(profile, "2wd", "pid", "s2", duration_s=10.0)
    m = metrics_of(r)
    assert m.distance_rad[0] < 0.1
    assert m.mean_abs_slip[0] > 0.8


def test_table6_drives_3wd_pid_into_full_slip_only_in_the_053_window(profile):
    r = run(profile, "3wd", "pid", "table6")
    t, slip = r.t_s, r.slip[:, 0, :]
    before = (t >= 0.1) & (t < 0.6)
    window = (t >= 0.66) & (t < 0.8)
    after = t >= 0.9
    assert np.all(np.abs(slip[before]) < 0.15)  # xi 1.33 .. 0.9: no slipping
    assert np.all(slip[window].min(axis=1) > 0.8)  # xi 0.53: every wheel near full slip
    assert np.all(np.abs(slip[after][:, [0, 2]]) < 0.1)  # xi back to 1: wheels 1 and 3 regain grip


def test_lowest_drivable_xi_orders_2wd_above_3wd_with_pid(profile):
    """A sweep of constant xi in one batch: the lowest xi where the PID drives without slipping."""
    nom = load_scenario("nom").doc
    xis = np.round(np.arange(0.5, 1.31, 0.05), 2)
    lowest = {}
    for setup in ("2wd", "3wd"):
        r = simulate(profile, setup, nom, make_controller("pid", profile, setup, nom), duration_s=3.0,
                     xi_scale=xis)
        driven = r.driven
        max_slip = np.abs(r.slip[50:, :, :][..., driven]).max(axis=(0, 2))
        ok = xis[max_slip < 0.5]
        lowest[setup] = ok.min()
    assert 0.53 < lowest["3wd"] <= 0.9
    assert lowest["2wd"] > lowest["3wd"]


def test_observer_step_traction_override_is_applied(profile):
    r = run(profile, "3wd", "open-loop", "observer-step", noise=False)
    f = r.traction_n[:, 0, 0]
    t = r.t_s
    assert np.allclose(f[(t > 0.05) & (t < 0.4)], 1000.0)
    assert np.allclose(f[(t > 0.45) & (t < 0.8)], 500.0)


def test_cli_sim_json_record(cli):
    code, out, _ = cli("sim", "--setup", "3wd", "--ctrl", "open-loop", "--scenario", "nom", "--duration", "2",
                       "--json", "--seed", "4")
    assert code == 0
    rec = json.loads(out)
    for key in ("distance_rad", "mean_abs_slip", "iae", "meaci", "energy_per_rad"):
        assert isinstance(rec["metrics"][key], float)
    assert rec["setup"] == "3wd" and rec["ctrl"] == "open-loop" and rec["scenario"] == "nom"
    assert rec["seed"] == 4 and rec["rate_hz"] == 50.0 and rec["duration_s"] == 2.0 and rec["version"]
    assert rec["metrics"]["meaci"] == pytest.approx(3 * 54.0)


def test_cli_sim_torque_option_and_summary(cli):
    code, out, _ = cli("sim", "--setup", "3wd", "--torque-nm", "20", "--duration", "1", "--json")
    assert code == 0 and json.loads(out)["metrics"]["meaci"] == pytest.approx(60.0)
    code, out, _ = cli("sim", "--setup", "2wd", "--duration", "1")
    assert code == 0 and "MEACI" in out and "distance" in out


@pytest.mark.parametrize(
    "args,message",
    [
        (["--ctrl", "bogus"], "--ctrl: expected one of open-loop, pid, slip, found 'bogus'"),
        (["--setup", "4wd"], "--setup: expected one of 1wd, 2wd, 3wd"),
        (["--duration", "0"], "--duration: expected a number > 0"),
        (["--rate", "-5"], "--rate: expected a number > 0"),
        (["--ctrl", "pid", "--torque-nm", "5"], "--torque-nm: only applies to --ctrl open-loop"),
        (["--scenario", "nope"], "no such scenario"),
        (["--profile", "/nonexistent/p.yaml"], "file not found"),
    ],
)
def test_cli_sim_user_errors_are_one_line(cli, args, message):
    code, _out, err = cli("sim", *args)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
