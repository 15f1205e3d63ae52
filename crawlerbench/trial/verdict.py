"""A trial's verdict from the scenario's pass/fail limits: pass, fail or aborted, with per-limit detail.

The verdict is about the scenario as written: limits are evaluated only when the trial ran the
scenario's own duration (a distance limit means nothing for a trial cut to 2 s), and a trial that
did not complete (any stop reason but ``completed``) is ``aborted`` whatever its numbers say. Each
limit reports the measured value, the bound, and the margin: how far inside (positive) or outside
(negative) the bound the measurement lies, in the metric's unit and as a fraction of the bound.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..config.scenario import Limit

PASS, FAIL, ABORTED = "pass", "fail", "aborted"
DURATION_TOLERANCE_S = 1e-6


def measured_value(record: dict, metric: str) -> float | None:
    """The value of a limit's metric in a record: ``metrics.<name>``, ``loop.<name>`` or a top-level key."""
    if metric.startswith("loop."):
        value = (record.get("loop") or {}).get(metric.split(".", 1)[1])
    elif metric in (record.get("metrics") or {}):
        value = (record.get("metrics") or {}).get(metric)
    else:
        value = record.get(metric)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def applies(limit: Limit, setup: str, ctrl: str) -> bool:
    return (limit.setups is None or setup in limit.setups) and (limit.ctrls is None or ctrl in limit.ctrls)


def evaluate_limit(limit: Limit, record: dict) -> dict:
    """One limit against one record: measured, bound(s), margin, passed, and a one-line reason."""
    value = measured_value(record, limit.metric)
    row: dict = {"metric": limit.metric, "unit": limit.unit, "min": limit.min, "max": limit.max,
                 "measured": value, "margin": None, "margin_rel": None, "passed": False, "source": limit.source}
    if value is None:
        row["reason"] = f"{limit.metric}: not measured"
        return row
    margins: list[tuple[float, float]] = []  # (margin, bound)
    if limit.min is not None:
        margins.append((value - limit.min, limit.min))
    if limit.max is not None:
        margins.append((limit.max - value, limit.max))
    margin, bound = min(margins, key=lambda mb: mb[0])
    row["margin"] = margin
    row["margin_rel"] = margin / abs(bound) if bound != 0 else None
    row["passed"] = margin >= 0
    where = "within" if row["passed"] else "outside"
    row["reason"] = f"{limit.metric} {value:.4g}{_unit(limit.unit)} {where} {describe_bounds(limit)}"
    return row


def _unit(unit: str) -> str:
    """' rad' for a unit, '' for the dimensionless '-' (reads better in one-line reasons)."""
    return "" if unit in ("-", "") else f" {unit}"


def describe_bounds(limit: Limit | dict) -> str:
    lo = limit["min"] if isinstance(limit, dict) else limit.min
    hi = limit["max"] if isinstance(limit, dict) else limit.max
    unit = _unit(limit["unit"] if isinstance(limit, dict) else limit.unit)
    if lo is not None and hi is not None:
        return f"[{lo:g}, {hi:g}]{unit}"
    return f">= {lo:g}{unit}" if lo is not None else f"<= {hi:g}{unit}"


def evaluate(record: dict, limits: Sequence[Limit], scenario_duration_s: float) -> tuple[str, dict]:
    """(verdict, verdict_detail) of a finished trial's record (stop_reason, metrics, loop filled in)."""
    setup, ctrl = str(record.get("setup")), str(record.get("controller"))
    reason = record.get("stop_reason", "completed")
    used = [lim for lim in limits if applies(lim, setup, ctrl)]
    duration = float(record.get("duration_s") or 0.0)
    shortened = abs(duration - scenario_duration_s) > DURATION_TOLERANCE_S
    rows = [] if shortened else [evaluate_limit(lim, record) for lim in used]
    detail: dict = {"stop_reason": reason, "limits": rows, "limits_evaluated": not shortened,
                    "limits_skipped": len(used) if shortened else 0}
    failed = [r for r in rows if not r["passed"]]
    if reason != "completed":
        verdict = ABORTED
        stop_detail = record.get("stop_detail") or ""
        detail["reason"] = f"stopped early: {reason}" + (f" ({stop_detail})" if stop_detail else "")
    elif failed:
        verdict = FAIL
        detail["reason"] = "; ".join(r["reason"] for r in failed)
    else:
        verdict = PASS
        if shortened and used:
            detail["reason"] = (f"limits not evaluated: the trial ran {duration:g} s, the scenario's limits are "
                                f"for {scenario_duration_s:g} s")
        elif rows:
            detail["reason"] = f"all {len(rows)} limits met"
        else:
            detail["reason"] = "completed; the scenario sets no limits for this setup and controller"
    return verdict, detail
