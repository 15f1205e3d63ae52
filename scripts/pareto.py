"""Pareto front of calibration residuals: which facts of a targets file pull against which.

    .venv/bin/python scripts/pareto.py [--targets paper] [--samples 32] [--params a,b,...] [--workers 2]

Samples the parameters' bound box (scrambled Sobol, seed 0, plus the profile's own point), evaluates
every target at each sample with crawlerbench.calibrate, and prints, for the two groups of facts
"Table 6 values" (the surface_limit targets) and "the rest" (orderings, stalls, tracking, travel,
timing), the sum of squared residuals and whether the sample is on the Pareto front of the two
(no other sample is at least as good in both and better in one). docs/results.md quotes its output.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.stats import qmc

from crawlerbench.calibrate.fit import Problem
from crawlerbench.calibrate.parameters import select_parameters
from crawlerbench.calibrate.targets import load_targets
from crawlerbench.config import load_profile


def _front(r: dict, rows: list[dict], key) -> bool:
    """No other row is at least as good in both objectives and better in one."""
    a = key(r)
    return not any(all(o <= m for o, m in zip(key(x), a, strict=True)) and key(x) != a for x in rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--targets", default="paper")
    ap.add_argument("--profile", default=None)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--params", default=None)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--line", default=None, help="PARAM:LO:HI:N: also N points along one parameter")
    a = ap.parse_args()
    prof = load_profile(a.profile).doc
    params = select_parameters(prof, a.params.split(",") if a.params else None)
    tf = load_targets(a.targets)
    problem = Problem(prof, params, ("targets", tf), a.workers)
    u0 = np.array([p.to_unit(p.value) for p in params])
    pts = [u0, *qmc.Sobol(len(params), scramble=True, seed=0).random(a.samples)] if a.samples else [u0]
    if a.line:
        name, lo, hi, n = a.line.split(":")
        j = next(i for i, p in enumerate(params) if p.path.endswith(name))
        for v in np.linspace(float(lo), float(hi), int(n)):
            q = u0.copy()
            q[j] = params[j].to_unit(v)
            pts.append(q)
    try:
        evs = problem.evaluate_many(pts)
    finally:
        problem.close()
    rows = []
    for u, ev in zip(pts, evs, strict=True):
        t6 = sum(r * r for t in ev.results if t.kind == "surface_limit" for r in t.residuals)
        rest = sum(r * r for t in ev.results if t.kind != "surface_limit" for r in t.residuals)
        rows.append({"values": problem.values(u), "table6": t6, "rest": rest,
                     "limits": [round(t.value, 3) for t in ev.results if t.kind == "surface_limit"],
                     "residuals": {t.name: round(max(abs(r) for r in t.residuals), 3) for t in ev.results},
                     "holds": [t.name for t in ev.results if t.holds]})
    pair = ("surface_limit 2wd+pid on nom", "surface_limit 3wd+slip on nom")
    for r in rows:
        r["pareto"] = _front(r, rows, lambda x: (x["table6"], x["rest"]))
        r["pareto_2wdpid_3wdslip"] = _front(r, rows, lambda x: tuple(x["residuals"][n] for n in pair))
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
