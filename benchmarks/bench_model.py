"""Wall time of model-only runs: 20 s at 50 Hz, a single crawler and a batch (a surface sweep).

Run: .venv/bin/python benchmarks/bench_model.py [--batch 256] [--repeat 3]
Prints the best of ``repeat`` runs for each case; docs/model.md quotes the figures.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from crawlerbench.config import load_profile, load_scenario
from crawlerbench.control.factory import make_controller
from crawlerbench.trial.simulate import simulate


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args()
    profile = load_profile().doc
    nom = load_scenario("nom").doc
    xis = np.linspace(0.5, 1.4, args.batch)
    print(f"model-only, {args.duration:g} s at 50 Hz (best of {args.repeat})")
    for setup, ctrl in (("3wd", "open-loop"), ("3wd", "pid"), ("2wd", "pid")):
        def run(setup: str = setup, ctrl: str = ctrl, xi_scale: np.ndarray | None = None) -> None:
            simulate(profile, setup, nom, make_controller(ctrl, profile, setup, nom), duration_s=args.duration,
                     xi_scale=xi_scale)

        single = best_of(args.repeat, run)
        batch = best_of(args.repeat, lambda run=run: run(xi_scale=xis))
        print(f"  {setup} {ctrl:9s}  single: {single:6.3f} s   batch {args.batch}: {batch:6.3f} s "
              f"({batch / args.batch * 1e3:.2f} ms per crawler)")


if __name__ == "__main__":
    main()
