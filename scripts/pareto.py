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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--targets", default="paper")
    ap.add_argument("--profile", default=None)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--params", default=None)
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args()
    prof = load_profile(a.profile).doc
    params = select_parameters(prof, a.params.split(",") if a.params else None)
    tf = load_targets(a.targets)
    problem = Problem(prof, params, ("targets", tf), a.workers)
    u0 = np.array([p.to_unit(p.value) for p in params])
    pts = [u0, *qmc.Sobol(len(params), scramble=True, seed=0).random(a.samples)]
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
                     "holds": [t.name for t in ev.results if t.holds]})
    for r in rows:
        r["pareto"] = not any(o["table6"] <= r["table6"] and o["rest"] <= r["rest"] and
                              (o["table6"] < r["table6"] or o["rest"] < r["rest"]) for o in rows)
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
