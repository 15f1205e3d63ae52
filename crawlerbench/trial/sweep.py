"""Surface limits (paper Table 6): the lowest surface scale ξ at which a setup + controller still
drives at the reference without slipping, found in one batched model run per combination.

Each batch row is the same trial (the scenario, default NOM, from rest at its start angle) with its
surface scale multiplied by one value of the ξ grid. A row *passes* when, in the evaluation window
t >= settle_s (after the start transient):

- **tracking**: the true crawler rate, averaged over a sliding window of ``average_samples`` (the
  paper's plots use 50), stays within reference ± tolerance (0.05 rad/s ± 20 %) at every sample;
- **without slipping**: no driven wheel's true slip (Eq. 12), averaged over the same sliding
  window, exceeds ``slip_limit`` = 0.15 at any sample. 0.15 is the largest peak slip of Table 3
  (wheel 2's): beyond it every wheel is past its traction maximum, on the branch where the paper
  says the crawler ends up freely slipping. The slip controller's set point (0.07) and supervisor
  thresholds (0.05 / 0.10) all lie below it.
  The average (one second at 50 Hz) makes a verdict about sustained slip, not about one sample of
  the sign law's chattering.

Each ξ is run ``repeats`` times in the same batch (each row draws its own sensor noise) and passes
when a strict majority of its repeats pass: the verdict is about the controller, not about one
rare noise realisation (near the limit a single unlucky IMU sequence can tip one run).
The surface limit is the lowest grid value from which every higher grid value passes too (the
passing range reaching the top of the grid); ``None`` when even the top fails.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..config import Profile, Scenario
from ..control.factory import make_controller, make_slip
from .simulate import SimResult, simulate
from .smoothing import moving_average

PAPER_LIMITS: dict[tuple[str, str], float] = {
    ("2wd", "pid"): 1.33,
    ("2wd", "slip"): 1.00,
    ("3wd", "pid"): 0.90,
    ("3wd", "slip"): 0.53,
}


@dataclass(frozen=True)
class SweepCriteria:
    """What "drives at the reference without slipping" means (module docstring)."""

    tolerance: float = 0.20
    settle_s: float = 5.0
    slip_limit: float = 0.15
    average_samples: int = 50


@dataclass
class SweepResult:
    """One setup + controller over the ξ grid: per-row verdicts and the surface limit."""

    setup: str
    controller: str
    xi: np.ndarray
    tracking_ok: np.ndarray
    slip_ok: np.ndarray
    max_slip: np.ndarray
    rate_min_rad_s: np.ndarray
    rate_max_rad_s: np.ndarray
    passed: np.ndarray
    limit_xi: float | None

    @property
    def paper_xi(self) -> float | None:
        return PAPER_LIMITS.get((self.setup, self.controller))


def lowest_passing(xi: np.ndarray, passed: np.ndarray) -> float | None:
    """Lowest ξ of the passing range that reaches the top of the (ascending) grid."""
    order = np.argsort(xi)
    xs, ok = xi[order], passed[order]
    if not ok[-1]:
        return None
    failing = np.flatnonzero(~ok)
    start = failing[-1] + 1 if failing.size else 0
    return float(xs[start])


def evaluate(result: SimResult, reference_rad_s: float, criteria: SweepCriteria) -> tuple[np.ndarray, ...]:
    """(tracking_ok, slip_ok, max_slip, rate_min, rate_max) per batch row of a simulation."""
    window = result.t_s >= criteria.settle_s - 1e-9
    if not window.any():
        raise ValueError(f"settle time {criteria.settle_s} s is not before the end of the run")
    rate = moving_average(result.crawler_rate_rad_s, criteria.average_samples)[window]
    band = criteria.tolerance * abs(reference_rad_s)
    tracking_ok = np.all(np.abs(rate - reference_rad_s) <= band, axis=0)
    slip = moving_average(np.abs(result.slip), criteria.average_samples)[window][:, :, result.driven]
    max_slip = slip.max(axis=(0, 2))
    slip_ok = max_slip <= criteria.slip_limit
    return tracking_ok, slip_ok, max_slip, rate.min(axis=0), rate.max(axis=0)


def surface_limit(
    profile: Profile,
    setup: str,
    controller: str,
    scenario: Scenario,
    xi_grid: np.ndarray,
    duration_s: float = 10.0,
    criteria: SweepCriteria | None = None,
    seed: int = 0,
    switching: str | None = None,
    repeats: int = 3,
) -> SweepResult:
    """Run the whole ξ grid as one batch and find the surface limit of setup + controller.

    ``switching`` overrides the profile's slip.switching for the slip controller.
    """
    crit = criteria or SweepCriteria()
    grid = np.asarray(xi_grid, dtype=float).reshape(-1)
    if grid.size == 0 or not np.all(grid > 0):
        raise ValueError("the xi grid must hold positive values")
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    rows = np.repeat(grid, repeats)
    if controller == "slip":
        ctrl = make_slip(profile, setup, scenario, switching=switching)
    else:
        ctrl = make_controller(controller, profile, setup, scenario)
    res = simulate(profile, setup, scenario, ctrl, duration_s=duration_s, seed=seed, batch=rows.size, xi_scale=rows)
    per_row = evaluate(res, scenario.reference_rad_s, crit)
    row_ok = (per_row[0] & per_row[1]).reshape(grid.size, repeats)
    passed = 2 * row_ok.sum(axis=1) > repeats
    tracking_ok, slip_ok = (2 * v.reshape(grid.size, repeats).sum(axis=1) > repeats for v in per_row[:2])
    max_slip, rmax = (v.reshape(grid.size, repeats).max(axis=1) for v in (per_row[2], per_row[4]))
    rmin = per_row[3].reshape(grid.size, repeats).min(axis=1)
    return SweepResult(
        setup=setup,
        controller=controller,
        xi=grid,
        tracking_ok=tracking_ok,
        slip_ok=slip_ok,
        max_slip=max_slip,
        rate_min_rad_s=rmin,
        rate_max_rad_s=rmax,
        passed=passed,
        limit_xi=lowest_passing(grid, passed),
    )


@dataclass(frozen=True)
class SweepTask:
    """One setup + controller of a sweep: the unit of work handed to a worker process or a cluster.

    The profile travels as its validated data (pydantic's generic field types do not pickle) and is
    validated again where the task runs: the same document, bit for bit.
    """

    profile_data: dict[str, object]
    setup: str
    controller: str
    scenario: Scenario
    xi_grid: tuple[float, ...]
    duration_s: float
    criteria: SweepCriteria
    seed: int
    switching: str | None
    repeats: int


def run_task(task: SweepTask) -> tuple[SweepResult, float]:
    """``surface_limit`` of one task and its wall time in s (a top-level function: picklable)."""
    t0 = time.perf_counter()
    profile = Profile.model_validate(task.profile_data)
    r = surface_limit(profile, task.setup, task.controller, task.scenario, np.array(task.xi_grid),
                      duration_s=task.duration_s, criteria=task.criteria, seed=task.seed,
                      switching=task.switching, repeats=task.repeats)
    return r, time.perf_counter() - t0


def default_grid(lo: float = 0.30, hi: float = 1.60, step: float = 0.01) -> np.ndarray:
    """ξ values from lo to hi inclusive."""
    n = round((hi - lo) / step) + 1
    return np.round(lo + step * np.arange(n), 6)
