"""Evaluate a profile against calibration targets: the model runs each fact needs, once each.

Every fact is turned into residuals in units of its own tolerance (targets.py). The runs behind the
facts are shared: one batched ξ sweep per setup + controller serves its surface-limit target and
every ordering that names it; one trial per setup + controller + scenario serves the stall, travel,
tracking, supervisor and distance-ordering targets.

The surface limit is made continuous in the parameters, so that a least-squares fit sees a slope:
each ξ row gets a *margin*, min((band − worst rate error)/band, (slip_limit − worst slip)/slip_limit)
over the evaluation window (>= 0 exactly when trial/sweep.py calls the row a pass), and the limit is
the ξ where the margin crosses zero between the last failing and the first passing grid value of the
passing range that reaches the top of the grid (linear interpolation). The grid limit (what
``crawlerbench sweep`` prints) is reported beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

from ..config import Profile, Scenario, load_scenario
from ..control.factory import make_controller, make_slip
from ..trial.simulate import SimResult, simulate
from ..trial.sweep import SweepCriteria, default_grid, lowest_passing, moving_average
from .targets import Ordering, Stalls, Supervisor, SurfaceLimit, TargetFile, Tracks, Travels, target_name

AVERAGE_SAMPLES = 50  # the paper's 50-sample moving average (1 s at 50 Hz), as trial/sweep.py


@dataclass
class TargetResult:
    """One fact: its value under the profile, the residuals it contributes, and whether it holds."""

    name: str
    kind: str
    value: float
    wanted: str
    residuals: list[float]
    holds: bool
    detail: dict[str, object] = field(default_factory=dict)


@dataclass
class Evaluation:
    results: list[TargetResult]

    @property
    def residuals(self) -> np.ndarray:
        return np.array([r for t in self.results for r in t.residuals], dtype=float)

    @property
    def cost(self) -> float:
        r = self.residuals
        return float(0.5 * r @ r)


def row_margins(res: SimResult, reference_rad_s: float, crit: SweepCriteria) -> np.ndarray:
    """Per batch row, the signed distance to failing the sweep's criteria (>= 0: passes), in [−1, 1]."""
    window = res.t_s >= crit.settle_s - 1e-9
    rate = moving_average(res.crawler_rate_rad_s, crit.average_samples)[window]
    band = crit.tolerance * abs(reference_rad_s)
    track = (band - np.abs(rate - reference_rad_s).max(axis=0)) / band
    slip = moving_average(np.abs(res.slip), crit.average_samples)[window][:, :, res.driven].max(axis=(0, 2))
    slip_m = (crit.slip_limit - slip) / crit.slip_limit
    return np.clip(np.minimum(track, slip_m), -1.0, 1.0)


def continuous_limit(xi: np.ndarray, margin: np.ndarray) -> float:
    """The ξ where the margin crosses zero at the bottom of the passing range reaching the top."""
    step = float(xi[1] - xi[0]) if xi.size > 1 else 0.05
    ok = margin >= 0
    if ok.all():
        return float(xi[0] - margin[0] * step)
    if not ok[-1]:
        return float(xi[-1] - margin[-1] * step)  # margin < 0: beyond the top, by how much it misses
    i = int(np.flatnonzero(~ok)[-1])
    m0, m1 = margin[i], margin[i + 1]
    return float(xi[i] + (xi[i + 1] - xi[i]) * (-m0) / (m1 - m0))


def stall_time_s(res: SimResult, fraction: float) -> tuple[float | None, float]:
    """(time of the stall or None, lowest 1 s average rate after it first moved) of a B = 1 run."""
    ref = float(abs(res.reference_rad_s[0]))
    avg = moving_average(res.crawler_rate_rad_s[:, 0], AVERAGE_SAMPLES)
    threshold = fraction * ref
    moved = avg >= threshold
    if not moved.any():
        return 0.0, float(avg.max())
    first = int(np.argmax(moved))
    below = avg[first:] < threshold
    lowest = float(avg[first:].min())
    return (float(res.t_s[first + int(np.argmax(below))]) if below.any() else None), lowest


class Evaluator:
    """``Evaluator(targets).evaluate(profile) -> Evaluation``; the runs are cached per call."""

    def __init__(self, targets: TargetFile):
        self.targets = targets
        self._scenarios: dict[str, Scenario] = {}
        self._runs: dict[tuple, SimResult] = {}
        self._limits: dict[tuple, tuple[float, float | None]] = {}
        self._profile: Profile | None = None

    def scenario(self, name: str) -> Scenario:
        if name not in self._scenarios:
            self._scenarios[name] = load_scenario(name).doc
        return self._scenarios[name]

    def _controller(self, ctrl: str, setup: str, scen: Scenario, switching: str | None):
        assert self._profile is not None
        if ctrl == "slip":
            return make_slip(self._profile, setup, scen, switching=switching)
        return make_controller(ctrl, self._profile, setup, scen)

    def run(self, setup: str, ctrl: str, scenario: str, duration_s: float | None = None,
            switching: str | None = None) -> SimResult:
        """One noisy trial (the file's seed) of setup + controller on a scenario, cached."""
        key = (setup, ctrl, scenario, duration_s, switching)
        if key not in self._runs:
            scen = self.scenario(scenario)
            c = self._controller(ctrl, setup, scen, switching)
            self._runs[key] = simulate(self._profile, setup, scen, c, duration_s=duration_s,  # type: ignore[arg-type]
                                       seed=self.targets.seed).row(0)
        return self._runs[key]

    def limit(self, setup: str, ctrl: str, scenario: str = "nom", switching: str | None = None
              ) -> tuple[float, float | None]:
        """(continuous limit, grid limit) of setup + controller: one batched run over the ξ grid."""
        key = (setup, ctrl, scenario, switching)
        if key not in self._limits:
            g = self.targets.sweep
            grid = default_grid(g.xi_min, g.xi_max, g.xi_step)
            scen = self.scenario(scenario)
            crit = SweepCriteria(settle_s=g.settle_s)
            c = self._controller(ctrl, setup, scen, switching)
            res = simulate(self._profile, setup, scen, c, duration_s=g.duration_s, seed=self.targets.seed,  # type: ignore[arg-type]
                           batch=grid.size, xi_scale=grid)
            margin = row_margins(res, scen.reference_rad_s, crit)
            self._limits[key] = (continuous_limit(grid, margin), lowest_passing(grid, margin >= 0))
        return self._limits[key]

    def evaluate(self, profile: Profile) -> Evaluation:
        self._profile, self._runs, self._limits = profile, {}, {}
        out = []
        for i, t in enumerate(self.targets.targets):
            out.append(_EVALUATORS[type(t)](self, t, target_name(t, i)))
        return Evaluation(out)


def _surface_limit(ev: Evaluator, t: SurfaceLimit, name: str) -> TargetResult:
    cont, grid = ev.limit(t.setup, t.controller, t.scenario, t.switching)
    r = (cont - t.xi) / t.tolerance
    return TargetResult(name, t.kind, cont, f"{t.xi:g} ± {t.tolerance:g}", [t.weight * r], abs(r) <= 1.0,
                        {"xi": cont, "xi_grid": grid, "paper_xi": t.xi})


def _stalls(ev: Evaluator, t: Stalls, name: str) -> TargetResult:
    res = ev.run(t.setup, t.controller, t.scenario, t.duration_s, t.switching)
    when, lowest = stall_time_s(res, t.stall_fraction)
    threshold = t.stall_fraction * abs(float(res.reference_rad_s[0]))
    end = float(res.t_s[-1])
    if when is None:
        r = (end - t.before_s) / t.tolerance_s + max(0.0, lowest - threshold) / threshold
        value = end
    else:
        r = max(0.0, when - t.before_s) / t.tolerance_s
        value = when
    return TargetResult(name, t.kind, value, f"stall before {t.before_s:g} s", [t.weight * r], r <= 1.0 and
                        when is not None, {"stall_s": when, "lowest_rate_rad_s": lowest})


def _travels(ev: Evaluator, t: Travels, name: str) -> TargetResult:
    res = ev.run(t.setup, t.controller, t.scenario, t.duration_s, t.switching)
    d = float(res.theta_end_rad[0] - res.crawler_angle_rad[0, 0])
    rs, wanted = [], []
    if t.at_least_rad is not None:
        rs.append(max(0.0, t.at_least_rad - d) / t.tolerance_rad)
        wanted.append(f">= {t.at_least_rad:g} rad")
    if t.at_most_rad is not None:
        rs.append(max(0.0, d - t.at_most_rad) / t.tolerance_rad)
        wanted.append(f"<= {t.at_most_rad:g} rad")
    return TargetResult(name, t.kind, d, ", ".join(wanted), [t.weight * r for r in rs], all(r <= 1.0 for r in rs),
                        {"distance_rad": d})


def _tracks(ev: Evaluator, t: Tracks, name: str) -> TargetResult:
    res = ev.run(t.setup, t.controller, t.scenario, t.duration_s, t.switching)
    ref = float(res.reference_rad_s[0])
    avg = moving_average(res.crawler_rate_rad_s[:, 0], AVERAGE_SAMPLES)[res.t_s >= t.settle_s - 1e-9]
    band = t.tolerance * abs(ref)
    worst = float(np.abs(avg - ref).max())
    r = max(0.0, worst - band) / band
    return TargetResult(name, t.kind, worst, f"|rate error| <= {band:g} rad/s from {t.settle_s:g} s",
                        [t.weight * r], r == 0, {"worst_rate_error_rad_s": worst})


def _ordering(ev: Evaluator, t: Ordering, name: str) -> TargetResult:
    vals = []
    for item in t.items:
        setup, _, ctrl = item.partition("+")
        if t.quantity == "surface_limit":
            vals.append(ev.limit(setup, ctrl, t.scenario)[0])
        else:
            res = ev.run(setup, ctrl, t.scenario, t.duration_s)
            vals.append(float(res.theta_end_rad[0] - res.crawler_angle_rad[0, 0]))
    rs = [max(0.0, a + t.margin - b) / t.tolerance for a, b in pairwise(vals)]
    holds = all(b > a + t.margin for a, b in pairwise(vals))
    worst = min(b - a for a, b in pairwise(vals))
    return TargetResult(name, t.kind, worst, f"each step > {t.margin:g}", [t.weight * r for r in rs], holds,
                        {"values": dict(zip(t.items, vals, strict=True))})


def _supervisor(ev: Evaluator, t: Supervisor, name: str) -> TargetResult:
    res = ev.run(t.setup, t.controller, t.scenario, t.duration_s, t.switching)
    held = res.supervisor_on[:, 0, res.driven] & (res.t_s >= t.ignore_before_s - 1e-9)[:, None]
    on, all_on = held.any(axis=1), held.all(axis=1)
    end = float(res.t_s[-1]) + res.dt_s
    if all_on.any():  # noise trips single wheels before (Fig. 15 shows such spikes too): on = all wheels held
        t_on = float(res.t_s[int(np.argmax(all_on))])
        t_off = float(res.t_s[int(np.flatnonzero(on)[-1])]) + res.dt_s
    else:
        t_on, t_off = end, 0.0
    rs = [(t_on - t.on_s) / t.tolerance_s, (t_off - t.off_s) / t.tolerance_s]
    return TargetResult(name, t.kind, t_on, f"on {t.on_s:g} s, off {t.off_s:g} s ± {t.tolerance_s:g}",
                        [t.weight * r for r in rs], all(abs(r) <= 1.0 for r in rs), {"on_s": t_on, "off_s": t_off})


_EVALUATORS = {SurfaceLimit: _surface_limit, Stalls: _stalls, Travels: _travels, Tracks: _tracks,
               Ordering: _ordering, Supervisor: _supervisor}
