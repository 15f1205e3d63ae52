"""Issue 14's performance table: every figure, optionally before/after in one run.

    python benchmarks/bench_perf.py [--baseline REV] [--rt-duration 60] [--skip-rt] [--out benchmarks/results]

Figures: lock-step 3wd slip at 50 Hz (``speed_vs_real_time`` of the record); model-only single 3wd
slip crawler, 20 s; a batch of 1,000 crawlers x 20 s (pid, open loop); real time at 500 Hz, 3wd pid,
in-process plant (overruns, p99 lateness); ``crawlerbench --help``; the Table 6 sweep per
combination. ``--baseline REV`` runs the same measurements on the code of git revision REV (exported
to a temporary folder, in a subprocess) so old and new are measured side by side on the same load.
Writes benchmarks/results/perf.json. It measures the machine as much as the code: say what ran.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def best(repeat: int, fn) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def model_figures(repeat: int, batch: int) -> dict:
    """Model-only: a single 3wd slip crawler and a batch of ``batch`` crawlers, 20 s at 50 Hz each."""
    from crawlerbench.config import load_profile, load_scenario
    from crawlerbench.control.factory import make_controller
    from crawlerbench.trial.simulate import simulate

    profile, nom = load_profile().doc, load_scenario("nom").doc

    def run(ctrl: str, xi: np.ndarray | None = None) -> None:
        simulate(profile, "3wd", nom, make_controller(ctrl, profile, "3wd", nom), duration_s=20.0, xi_scale=xi)

    run("slip")  # kernels loaded / compiled before timing
    out = {"single_3wd_slip_20s_s": best(repeat, lambda: run("slip"))}
    out["single_3wd_slip_x_real_time"] = 20.0 / out["single_3wd_slip_20s_s"]
    xis = np.linspace(0.5, 1.4, batch)
    for ctrl in ("pid", "open-loop"):
        out[f"batch{batch}_3wd_{ctrl}_20s_s"] = best(1, lambda c=ctrl: run(c, xis))
    return out


def run_figure(rate_hz: float, duration_s: float, fast: bool, ctrl: str) -> dict:
    """One `crawlerbench run --plant sim` trial on the in-process plant; the loop's own timing figures."""
    from crawlerbench.trial.runner import RunOptions, run_trial

    with tempfile.TemporaryDirectory() as tmp:
        result = run_trial(RunOptions(
            setup="3wd", ctrl=ctrl, scenario="nom", plant="sim", fast=fast, rate_hz=rate_hz, duration_s=duration_s,
            out=Path(tmp) / "run", no_input=True, realtime=not fast, plots=False, say=lambda _s: None,
        ))
    loop = result.record.get("loop", {})
    return {k: loop.get(k) for k in ("speed_vs_real_time", "overruns", "lateness_p50_ms", "lateness_p99_ms",
                                     "lateness_max_ms")} | {"stop_reason": result.record.get("stop_reason")}


def help_figure(repeat: int) -> float:
    """Wall time of `crawlerbench --help` in a fresh interpreter (best of ``repeat``)."""
    code = "import sys; from crawlerbench.cli.app import main; sys.argv=['crawlerbench','--help']; main()"
    env = dict(os.environ)
    return best(repeat, lambda: subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                               check=False))


def sweep_figures() -> dict:
    """Table 6 (2wd + 3wd x pid + slip, the default grid and repeats), wall time per combination, serial."""
    from crawlerbench.config import load_profile, load_scenario
    from crawlerbench.trial.sweep import default_grid, surface_limit

    profile, nom = load_profile().doc, load_scenario("nom").doc
    out = {}
    for setup in ("2wd", "3wd"):
        for ctrl in ("pid", "slip"):
            t0 = time.perf_counter()
            r = surface_limit(profile, setup, ctrl, nom, default_grid(0.30, 1.60, 0.02))
            out[f"table6_{setup}_{ctrl}_s"] = time.perf_counter() - t0
            out[f"table6_{setup}_{ctrl}_limit_xi"] = r.limit_xi
    return out


def measure(args: argparse.Namespace) -> dict:
    runs = [run_figure(50.0, 20.0, True, "slip") for _ in range(args.repeat)]  # the fastest of repeat runs
    fig: dict = {"lockstep_3wd_slip_50hz": max(runs, key=lambda r: r["speed_vs_real_time"] or 0.0)}
    fig |= model_figures(args.repeat, args.batch)
    fig["help_s"] = help_figure(5)
    fig |= sweep_figures()
    if not args.skip_rt:
        fig["realtime_500hz_3wd_pid"] = run_figure(500.0, args.rt_duration, False, "pid")
    return fig


def baseline(rev: str, args: argparse.Namespace) -> dict:
    """The same figures on revision ``rev``'s code, exported with git archive, in a subprocess."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "crawlerbench"], capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        cmd = [sys.executable, __file__, "--emit-json", "--repeat", str(args.repeat), "--batch", str(args.batch),
               "--rt-duration", str(args.rt_duration)] + (["--skip-rt"] if args.skip_rt else [])
        env = dict(os.environ, PYTHONPATH=tmp)
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False, cwd=tmp)
        if p.returncode != 0:
            raise SystemExit(f"baseline {rev} failed:\n{p.stderr[-2000:]}")
        return json.loads(p.stdout.splitlines()[-1])


def table(now: dict, before: dict | None) -> list[str]:
    """Markdown rows: figure | before | now | target."""
    def get(d: dict | None, *path: str) -> object:
        for k in path:
            d = None if d is None else d.get(k)
        return d

    def fmt(v: object, unit: str) -> str:
        return "-" if v is None else (f"{v:.3g}{unit}" if isinstance(v, float) else f"{v}{unit}")

    rows = [
        ("lock-step, 3wd slip, 50 Hz (speed_vs_real_time)", ("lockstep_3wd_slip_50hz", "speed_vs_real_time"), "x",
         ">= 100x"),
        ("model only, single 3wd slip, 20 s [s]", ("single_3wd_slip_20s_s",), " s", "< 0.05 s"),
        ("model only, single 3wd slip (x real time)", ("single_3wd_slip_x_real_time",), "x", ">= 400x"),
    ]
    rows += [(f"model batch {k.split('_')[0][5:]} x 20 s, {k.split('_')[2]} [s]", (k,), " s", "< 1 s")
             for k in now if k.startswith("batch")]
    rows += [("realtime 500 Hz 3wd pid: overruns", ("realtime_500hz_3wd_pid", "overruns"), "", "<= 5"),
             ("realtime 500 Hz 3wd pid: p99 lateness [ms]", ("realtime_500hz_3wd_pid", "lateness_p99_ms"), " ms",
              "< 0.5 ms"),
             ("crawlerbench --help [s]", ("help_s",), " s", "< 0.3 s")]
    rows += [(f"Table 6 sweep {k[7:-2].replace('_', ' ')} [s]", (k,), " s", "< 2 s")
             for k in now if k.startswith("table6_") and k.endswith("_s")]
    out = ["| figure | before | now | target |", "|---|---|---|---|"]
    out += [f"| {name} | {fmt(get(before, *p), u)} | {fmt(get(now, *p), u)} | {t} |" for name, p, u, t in rows]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="REV", help="also measure git revision REV (before/after in one run)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--rt-duration", type=float, default=60.0)
    ap.add_argument("--skip-rt", action="store_true", help="leave out the 500 Hz real-time run")
    ap.add_argument("--emit-json", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args()
    if args.emit_json:
        print(json.dumps(measure(args)))
        return
    before = baseline(args.baseline, args) if args.baseline else None
    now = measure(args)
    meta = {"host": platform.node(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "date": time.strftime("%Y-%m-%d %H:%M"), "load_avg": os.getloadavg(), "baseline": args.baseline}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "perf.json").write_text(json.dumps({"meta": meta, "now": now, "before": before}, indent=2) + "\n")
    print("\n".join(table(now, before)))
    print(f"(load average at the end: {meta['load_avg']})")


if __name__ == "__main__":
    main()
