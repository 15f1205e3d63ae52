"""Surface-limit sweep (Table 6 orderings) and sign vs boundary-layer switching."""

from __future__ import annotations

import json

import numpy as np
import pytest

from crawlerbench.control.factory import make_slip
from crawlerbench.trial.chattering import supervised_torque_step_nm, torque_total_variation_nm_s
from crawlerbench.trial.metrics import metrics_of
from crawlerbench.trial.simulate import simulate
from crawlerbench.trial.sweep import default_grid, lowest_passing, moving_average, surface_limit

GRID = default_grid(0.60, 1.20, 0.02)


@pytest.fixture(scope="module")
def limits(profile, nom) -> dict[tuple[str, str], float | None]:
    out: dict[tuple[str, str], float | None] = {}
    for setup in ("2wd", "3wd"):
        out[(setup, "pid")] = surface_limit(profile, setup, "pid", nom, GRID).limit_xi
        for sw in ("sign", "boundary"):
            out[(setup, f"slip-{sw}")] = surface_limit(profile, setup, "slip", nom, GRID, switching=sw).limit_xi
    assert all(v is not None for v in out.values()), out  # the top of the grid passes for all
    return out


def test_lowest_passing_takes_the_range_that_reaches_the_top() -> None:
    xi = np.array([0.5, 0.6, 0.7, 0.8, 0.9])
    assert lowest_passing(xi, np.array([True, False, True, True, True])) == 0.7
    assert lowest_passing(xi, np.array([True, True, True, True, False])) is None
    assert lowest_passing(xi, np.ones(5, dtype=bool)) == 0.5


def test_moving_average_is_a_trailing_mean() -> None:
    x = np.array([[1.0], [2.0], [3.0], [4.0]])
    np.testing.assert_allclose(moving_average(x, 2)[:, 0], [1.0, 1.5, 2.5, 3.5])


def test_boundary_slip_control_gives_the_papers_ordering(limits) -> None:
    """Paper: 3wd+slip 0.53 < 3wd+pid 0.90 < 2wd+slip 1.00 < 2wd+pid 1.33."""
    assert limits[("3wd", "slip-boundary")] < limits[("3wd", "pid")] < limits[("2wd", "slip-boundary")]
    assert limits[("2wd", "slip-boundary")] < limits[("2wd", "pid")]


def test_sign_slip_control_gives_the_papers_ordering(limits) -> None:
    """With the paper's own sign() law: 3wd+slip strictly lowest, the full Table 6 ordering, and slip
    control widening 3wd's range by clearly more than one grid step (docs/results.md: 0.75 vs 0.89)."""
    three = limits[("3wd", "slip-sign")]
    assert three < limits[("3wd", "pid")] - 0.1
    assert limits[("3wd", "pid")] < limits[("2wd", "slip-sign")] < limits[("2wd", "pid")]


def test_boundary_layer_loses_no_surface_range(limits) -> None:
    for setup in ("2wd", "3wd"):
        assert limits[(setup, "slip-boundary")] <= limits[(setup, "slip-sign")]


def test_boundary_layer_at_least_halves_the_chattering(profile, nom) -> None:
    """Same scenario (NOM at ξ = 0.8, 3wd, 10 s, same seeds): the slip law's torque step per sample
    while it holds a wheel halves; the mean effort (MEACI) stays within 2 %."""
    steps, meaci = {}, {}
    for sw in ("sign", "boundary"):
        r = simulate(profile, "3wd", nom, make_slip(profile, "3wd", nom, switching=sw), duration_s=10.0,
                     batch=3, xi_scale=0.8, seed=0)
        steps[sw] = float(np.nanmean(supervised_torque_step_nm(r)))
        meaci[sw] = float(np.mean(metrics_of(r).meaci))
        assert np.all(torque_total_variation_nm_s(r) > 0)
    assert steps["boundary"] <= 0.5 * steps["sign"], steps
    assert abs(meaci["boundary"] - meaci["sign"]) <= 0.02 * meaci["sign"]


def test_total_variation_hand_computation(profile, nom) -> None:
    r = simulate(profile, "2wd", nom, make_slip(profile, "2wd", nom), duration_s=0.2, seed=0)
    tq = r.torque_cmd_nm[:, 0, :]
    by_hand = (np.abs(np.diff(tq[:, 0])).sum() + np.abs(np.diff(tq[:, 2])).sum()) / 0.2
    assert torque_total_variation_nm_s(r)[0] == pytest.approx(by_hand)


def test_cli_sweep_json(cli) -> None:
    code, out, _ = cli("sweep", "--setups", "3wd", "--ctrls", "pid", "--xi-min", "0.7", "--xi-max", "1.0",
                       "--xi-step", "0.05", "--duration", "6", "--settle", "3", "--repeats", "1", "--json")
    assert code == 0
    rec = json.loads(out)
    (row,) = rec["results"]
    assert row["setup"] == "3wd" and row["ctrl"] == "pid" and row["paper_xi"] == 0.90
    assert row["limit_xi"] in row["passed_xi"]


def test_cli_sweep_table_names_the_paper_values(cli) -> None:
    code, out, _ = cli("sweep", "--setups", "3wd", "--ctrls", "pid", "--xi-min", "0.9", "--xi-max", "1.0",
                       "--xi-step", "0.1", "--duration", "4", "--settle", "2", "--repeats", "1")
    assert code == 0 and "0.90" in out and "paper" in out


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--setups", "4wd"], "--setups"),
        (["--ctrls", "mpc"], "--ctrls"),
        (["--switching", "tanh"], "--switching"),
        (["--xi-min", "1.2", "--xi-max", "1.0"], "--xi-max"),
        (["--settle", "20"], "--settle"),
        (["--xi-step", "0"], "--xi-step"),
    ],
)
def test_cli_sweep_bad_options_one_line_exit_2(cli, args: list[str], needle: str) -> None:
    code, _out, err = cli("sweep", *args)
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
