"""A fit report as JSON-ready data (``calibrate --json``) and as the lines of the text report."""

from __future__ import annotations

import math

from .evaluate import TargetResult
from .fit import FitReport


def _num(x: object) -> object:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _num(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_num(v) for v in x]
    return x


def _residual(t: TargetResult) -> float:
    return float(max((abs(r) for r in t.residuals), default=0.0))


def as_dict(rep: FitReport) -> dict[str, object]:
    targets = []
    for b, a in zip(rep.before.results, rep.after.results, strict=True):
        targets.append({
            "name": a.name, "kind": a.kind, "wanted": a.wanted,
            "before": b.value, "after": a.value,
            "residual_before": _residual(b), "residual_after": _residual(a),
            "holds_before": b.holds, "holds_after": a.holds,
            "detail_before": b.detail, "detail_after": a.detail,
        })
    params = [{
        "path": p.path, "before": p.before, "after": p.after, "bounds": [p.low, p.high],
        "sensitivity": p.sensitivity, "std": p.std, "identifiable": p.identifiable,
    } for p in rep.parameters]
    return _num({
        "method": rep.method, "message": rep.message, "evaluations": rep.evaluations,
        "wall_time_s": round(rep.wall_time_s, 2), "cost_before": rep.before.cost, "cost_after": rep.after.cost,
        "targets": targets, "parameters": params,
        "identifiability": {"condition": rep.condition,
                            "correlated": [{"a": a, "b": b, "correlation": c} for a, b, c in rep.correlated]},
    })  # type: ignore[return-value]


def target_rows(rep: FitReport) -> list[tuple[str, ...]]:
    """(target, wanted, before, after, residual after, holds) per target, formatted."""
    rows = []
    for b, a in zip(rep.before.results, rep.after.results, strict=True):
        rows.append((a.name, a.wanted, f"{b.value:.3f}", f"{a.value:.3f}", f"{_residual(a):.2f}",
                     "yes" if a.holds else "no"))
    return rows


def parameter_rows(rep: FitReport) -> list[tuple[str, ...]]:
    return [(p.path, f"{p.before:.4g}", f"{p.after:.4g}", f"[{p.low:g}, {p.high:g}]", f"{p.sensitivity:.3g}",
             f"{p.std:.3g}", p.identifiable) for p in rep.parameters]
