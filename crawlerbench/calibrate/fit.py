"""Fit bounded profile estimates to targets with scipy, and say how well the targets determine them.

The optimiser works on each parameter's bound range mapped to [0, 1] (so one step size and one
trust region suit a coefficient of 0.1 and a force of 12 kN alike). Methods:

- ``lsq`` (default): ``scipy.optimize.least_squares`` (trust-region reflective, within the bounds)
  on the targets' residuals. Its Jacobian is a forward difference of ``JAC_STEP`` of the bound range
  per parameter, coarse on purpose: surface limits come from a ξ grid and a noisy trial, so a tiny
  step sees only noise. The n + 1 candidate parameter sets of one Jacobian are independent and are
  evaluated together (``workers`` processes).
- ``de``: ``scipy.optimize.differential_evolution`` on the summed squared residuals (global, for
  residuals with several minima), a generation at a time over the worker pool, then ``lsq`` from its
  best member.

Identifiability, from the Jacobian J at the result (residuals in tolerance units, parameters in
bound-range units): per parameter the sensitivity ‖J_j‖ and a standard error from (JᵀJ)⁻¹ (a
residual of 1 = one tolerance), the condition number of J, and pairs whose correlation exceeds
``CORRELATED``: targets that move two parameters the same way cannot tell them apart.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from ..config import Profile
from .evaluate import Evaluation
from .parameters import Parameter, with_values

JAC_STEP = 0.04
CORRELATED = 0.9
WELL_DETERMINED = 0.1  # standard error below 10 % of the bound range

_WORKER: dict[str, object] = {}


def _worker_init(spec: tuple) -> None:
    _WORKER["evaluator"] = build_evaluator(spec)


def _worker_eval(profile: Profile | dict) -> Evaluation:
    """Evaluate one candidate; a worker process gets the profile as plain data (generic pydantic
    models do not pickle) and validates it again."""
    doc = profile if isinstance(profile, Profile) else Profile.model_validate(profile)
    return _WORKER["evaluator"].evaluate(doc)  # type: ignore[attr-defined]


def build_evaluator(spec: tuple):
    """An evaluator from a picklable spec: ("targets", TargetFile) or ("runs", [run dirs])."""
    from .evaluate import Evaluator
    from .logged import RunEvaluator

    kind, arg = spec
    return Evaluator(arg) if kind == "targets" else RunEvaluator(arg)


@dataclass
class ParameterReport:
    path: str
    before: float
    after: float
    low: float
    high: float
    sensitivity: float
    std: float
    identifiable: str


@dataclass
class FitReport:
    method: str
    parameters: list[ParameterReport]
    before: Evaluation
    after: Evaluation
    condition: float
    correlated: list[tuple[str, str, float]]
    evaluations: int
    wall_time_s: float
    message: str
    values: dict[str, float] = field(default_factory=dict)


class _BudgetSpent(Exception):
    """The evaluation budget is used up: the fit ends with the best point evaluated so far (control flow
    inside fit(), never raised to a caller, hence private and outside the error root)."""


class Problem:
    """Residuals of the targets as a function of unit-scaled parameters, cached by point.

    ``budget`` caps the number of distinct points evaluated (_BudgetSpent once a new batch would
    exceed it); ``best`` is the point with the lowest cost seen.
    """

    def __init__(self, base: Profile, params: Sequence[Parameter], spec: tuple, workers: int = 1,
                 budget: int | None = None):
        self.base, self.params, self.spec, self.budget = base, list(params), spec, budget
        self.cache: dict[tuple, Evaluation] = {}
        self.pool = None
        if workers > 1:
            self.pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"),
                                            initializer=_worker_init, initargs=(spec,))
        else:
            _worker_init(spec)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)

    def values(self, u: np.ndarray) -> dict[str, float]:
        return {p.path: p.from_unit(float(x)) for p, x in zip(self.params, u, strict=True)}

    def evaluate_many(self, points: Sequence[np.ndarray]) -> list[Evaluation]:
        """Evaluate several parameter points, the new ones together (one process each)."""
        keys = [tuple(np.round(np.asarray(u, float), 12)) for u in points]
        todo = [k for k in dict.fromkeys(keys) if k not in self.cache]
        if todo and self.budget is not None and len(self.cache) + len(todo) > self.budget:
            raise _BudgetSpent
        profiles = [with_values(self.base, self.values(np.array(k))) for k in todo]
        mapper: Callable = map
        if self.pool is not None:
            mapper, profiles = self.pool.map, [p.model_dump(mode="python") for p in profiles]
        for k, ev in zip(todo, mapper(_worker_eval, profiles), strict=True):
            self.cache[k] = ev
        return [self.cache[k] for k in keys]

    def best(self) -> np.ndarray:
        key = min(self.cache, key=lambda k: self.cache[k].cost)
        return np.array(key)

    def residuals(self, u: np.ndarray) -> np.ndarray:
        return self.evaluate_many([u])[0].residuals

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        """Forward differences of JAC_STEP, stepping inwards at an upper bound; the points in one go."""
        u = np.asarray(u, float)
        steps = np.where(u + JAC_STEP <= 1.0, JAC_STEP, -JAC_STEP)
        points = [u] + [u + steps[j] * np.eye(u.size)[j] for j in range(u.size)]
        evs = self.evaluate_many(points)
        f0 = evs[0].residuals
        return np.stack([(evs[j + 1].residuals - f0) / steps[j] for j in range(u.size)], axis=1)


def identifiability(jac: np.ndarray, params: Sequence[Parameter]) -> tuple[list[tuple[float, float, str]], float,
                                                                          list[tuple[str, str, float]]]:
    """Per parameter (sensitivity, standard error, verdict); cond(J); strongly correlated pairs."""
    sens = np.linalg.norm(jac, axis=0)
    cov = np.linalg.pinv(jac.T @ jac)
    std_u = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    live = sens > 1e-9
    cond = float(np.linalg.cond(jac[:, live])) if live.any() else float("inf")
    if not live.all():
        cond = float("inf")
    d = np.where(std_u > 0, std_u, 1.0)
    corr = cov / np.outer(d, d)
    pairs = [(params[i].path, params[j].path, float(corr[i, j])) for i in range(len(params))
             for j in range(i + 1, len(params)) if live[i] and live[j] and abs(corr[i, j]) > CORRELATED]
    in_pair = {n for a, b, _ in pairs for n in (a, b)}
    out = []
    for p, s, e in zip(params, sens, std_u, strict=True):
        if s <= 1e-9:
            verdict = "not determined (the targets do not respond)"
        elif e <= WELL_DETERMINED and p.path not in in_pair:
            verdict = "well determined"
        elif p.path in in_pair:
            verdict = "correlated"
        else:
            verdict = "weakly determined"
        out.append((float(s), float(e * (p.high - p.low)), verdict))
    return out, cond, pairs


def _global_start(problem: Problem, u0: np.ndarray, budget: int, workers: int) -> np.ndarray:
    n = u0.size
    popsize = max(2, min(6, budget // (4 * n)))

    def mapper(fn, xs):
        return [0.5 * float(ev.residuals @ ev.residuals) for ev in problem.evaluate_many(list(xs))]

    de = differential_evolution(lambda x: 0.0, [(0.0, 1.0)] * n, x0=u0, popsize=popsize,
                                maxiter=max(1, budget // (2 * popsize * n)), polish=False, seed=0,
                                updating="deferred", workers=mapper, init="sobol")
    return np.asarray(de.x)


def fit(base: Profile, params: Sequence[Parameter], spec: tuple, method: str = "lsq", max_evals: int = 60,
        workers: int = 1, start: dict[str, float] | None = None) -> FitReport:
    """Fit ``params`` of ``base`` to the targets in ``spec``; ``max_evals`` caps the model evaluations."""
    started = time.perf_counter()
    n_jac = len(params) + 1
    # the budget is for the search; the Jacobian at the result (identifiability) comes on top
    problem = Problem(base, params, spec, workers, budget=max(max_evals, n_jac + 1))
    try:
        u_start = np.array([p.to_unit(p.value) for p in params])
        before = problem.evaluate_many([u_start])[0]
        message = "budget of model evaluations used up: best point kept"
        try:
            u0 = np.array([p.to_unit((start or {}).get(p.path, p.value)) for p in params])
            if method == "de":
                u0 = _global_start(problem, u0, max_evals // 2, workers)
            res = least_squares(problem.residuals, u0, jac=problem.jacobian, bounds=(0.0, 1.0), method="trf",
                                max_nfev=max_evals, x_scale=1.0)
            message = str(res.message)
        except _BudgetSpent:
            pass
        u = problem.best()  # never worse than the start, which was evaluated first
        after = problem.evaluate_many([u])[0]
        problem.budget = None
        jac = problem.jacobian(u)
        ident, cond, pairs = identifiability(jac, params)
        values = problem.values(u)
        reports = [ParameterReport(p.path, p.value, values[p.path], p.low, p.high, s, e, v)
                   for p, (s, e, v) in zip(params, ident, strict=True)]
        return FitReport(method, reports, before, after, cond, pairs, len(problem.cache),
                         time.perf_counter() - started, message, values)
    finally:
        problem.close()
