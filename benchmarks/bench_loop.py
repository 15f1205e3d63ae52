"""Loop benchmark: lateness p50/p99/max and overruns of `crawlerbench run` at 50, 250 and 500 Hz on
the in-process simulated plant (real time, >= 60 s each), and the fastest lock-step rate of a 3wd
slip trial (simulated seconds per wall second).

    python benchmarks/bench_loop.py [--duration 60] [--rates 50,250,500] [--out benchmarks/results]

Run it on a quiet machine: it measures the machine as much as the code. The README quotes its output.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from crawlerbench.trial.runner import RunOptions, run_trial


def one(rate_hz: float, duration_s: float, fast: bool, ctrl: str, realtime: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_trial(RunOptions(
            setup="3wd", ctrl=ctrl, scenario="nom", plant="sim", fast=fast, rate_hz=rate_hz,
            duration_s=duration_s, out=Path(tmp) / "run", no_input=True, realtime=realtime, plots=False,
            say=lambda _s: None,
        ))
        wall = time.perf_counter() - t0
    rec = result.record
    loop = rec["loop"]
    return {
        "rate_hz": rate_hz, "duration_s": duration_s, "mode": "lock-step" if fast else "real time", "ctrl": ctrl,
        "stop_reason": rec["stop_reason"], "cycles": rec["cycles"],
        "lateness_p50_ms": loop.get("lateness_p50_ms"), "lateness_p99_ms": loop.get("lateness_p99_ms"),
        "lateness_max_ms": loop.get("lateness_max_ms"), "overruns": loop.get("overruns"),
        "scheduler": loop.get("scheduler", {}).get("policy"), "loop_wall_s": loop.get("wall_s"),
        "speed_vs_real_time": loop.get("speed_vs_real_time"), "total_wall_s": round(wall, 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of real time per rate")
    ap.add_argument("--rates", default="50,250,500")
    ap.add_argument("--lockstep-duration", type=float, default=20.0)
    ap.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args()
    rows = [one(float(r), args.duration, False, "pid", not args.no_realtime) for r in args.rates.split(",")]
    rows.append(one(50.0, args.lockstep_duration, True, "slip", not args.no_realtime))
    meta = {"host": platform.node(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "date": time.strftime("%Y-%m-%d %H:%M")}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "loop.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print("| mode | rate [Hz] | duration [s] | lateness p50 / p99 / max [ms] | overruns | speed vs real time |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['mode']} ({r['ctrl']}) | {r['rate_hz']:g} | {r['duration_s']:g} | "
              f"{r['lateness_p50_ms']} / {r['lateness_p99_ms']} / {r['lateness_max_ms']} | {r['overruns']} | "
              f"{r['speed_vs_real_time']}x |")
    print(f"\n{meta}")


if __name__ == "__main__":
    main()
