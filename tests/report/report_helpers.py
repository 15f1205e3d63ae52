"""Helpers of the report tests: campaign folders with complete records, written without running a plant."""

from __future__ import annotations

from pathlib import Path

from crawlerbench.config import load_scenario
from crawlerbench.trial.record import write_json_atomic
from crawlerbench.trial.runner import TrialResult
from crawlerbench.trial.verdict import evaluate

HOSTILE = '<script>alert("x")</script> & <b>'
DISTANCE = {("3wd", "pid"): 0.9, ("3wd", "slip"): 0.8, ("2wd", "pid"): 0.05, ("2wd", "slip"): 0.04}


class RecordedTrials:
    """Stands in for run_trial: writes a complete record (metrics, limits, loop) without moving anything."""

    def __call__(self, opts) -> TrialResult:
        scenario = load_scenario(opts.scenario).doc
        distance = DISTANCE[(opts.setup, opts.ctrl)]
        rec = {"setup": opts.setup, "controller": opts.ctrl, "scenario": scenario.name,
               "surface_case": scenario.surface_case, "plant": "sim", "seed": 0, "duration_s": scenario.duration_s,
               "fast": True, "stop_reason": "completed", "stop_detail": HOSTILE if opts.setup == "2wd" else "",
               "started_at": "2026-01-01T00:00:00+00:00", "finished_at": "2026-01-01T00:00:30+00:00",
               "software": {"crawlerbench": "0.1.0", "host": "bench-1"}, "profile": {"name": "lab", "sha256": "ab"},
               "cycles": 1500, "loop": {"lateness_p50_ms": 0.1, "lateness_p99_ms": 0.4, "lateness_max_ms": 0.9,
                                        "overruns": 0, "scheduler": {"policy": "SCHED_OTHER"}},
               "metrics": {"distance_rad": distance, "mean_abs_slip": 0.02 if distance > 0.5 else 0.9,
                           "iae": 0.004 if distance > 0.5 else 0.04, "meaci": 30.0, "energy_j": 40.0,
                           "energy_per_rad": 40.0 / distance}, "files": {}}
        rec["verdict"], rec["verdict_detail"] = evaluate(rec, scenario.limits, scenario.duration_s)
        Path(opts.out).mkdir(parents=True, exist_ok=True)
        write_json_atomic(Path(opts.out) / "record.json", rec)
        return TrialResult(record=rec, out_dir=Path(opts.out), exit_code=0 if rec["verdict"] == "pass" else 1)
