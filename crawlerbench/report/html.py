"""report.html: self-contained (plots embedded as base64 PNG, its own CSS), opens offline."""

from __future__ import annotations

import base64
import html
import io
import tempfile
from pathlib import Path

from .data import ReportData, TrialEntry, bounds, fmt, matrix_rows, step_answers
from .markdown import answer_text, header_md

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:1.5em auto;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:0.6em 0;font-size:0.9em}
th,td{border:1px solid #bbb;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#eee} td.num{text-align:right;font-variant-numeric:tabular-nums}
.pass{color:#fff;background:#2a7d2a;padding:1px 6px;border-radius:3px}
.fail{color:#fff;background:#b22;padding:1px 6px;border-radius:3px}
.aborted,.notrun{color:#000;background:#fc3;padding:1px 6px;border-radius:3px}
.paper{color:#777} .trial{border-top:2px solid #ccc;margin-top:1.5em}
img{max-width:100%;height:auto;display:block;margin:0.4em 0} .small{font-size:0.85em;color:#555}
"""


def _e(v: object) -> str:
    return html.escape(str(v), quote=True)


def _badge(verdict: str | None) -> str:
    v = verdict or "not run"
    cls = {"pass": "pass", "fail": "fail", "aborted": "aborted"}.get(v, "notrun")
    return f'<span class="{cls}">{_e(v.upper())}</span>'


def _table(header: list[str], rows: list[list[str]], cls: str, raw: bool = False) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c if raw else _e(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _img(png: bytes, alt: str, cls: str) -> str:
    return f'<img class="{cls}" alt="{_e(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def trial_plots(e: TrialEntry) -> list[tuple[str, bytes]]:
    """The trial's plot PNGs: from its folder, or drawn now from signals.csv when the files are missing."""
    rec = e.record or {}
    names = list((rec.get("files") or {}).get("plots") or [])
    found = [(n, (e.dir / n).read_bytes()) for n in names if (e.dir / n).is_file()]
    if len(found) == len(names) and names:
        return found
    sig_path = e.dir / "signals.csv"
    if not sig_path.is_file():
        return found
    from ..runtime.signals import read_signals
    from ..trial.plots import plot_trial

    sig = read_signals(sig_path)
    if sig.get("t_s") is None or sig["t_s"].size < 2:
        return found
    per_wheel = ((rec.get("metrics") or {}).get("per_wheel") or {}).get("mean_abs_slip") or [0, 0, 0]
    driven = [i + 1 for i, v in enumerate(per_wheel) if v is not None]  # undriven wheels have no slip metric
    with tempfile.TemporaryDirectory() as tmp:
        paths = plot_trial(sig, Path(tmp), f"{rec.get('setup')} · {rec.get('controller')} · {rec.get('scenario')}",
                           driven)
        return [(p.name, p.read_bytes()) for p in paths]


def overview_plots(data: ReportData) -> list[tuple[str, bytes]]:
    """Per scenario, every trial's crawler velocity (50-sample average) against the reference (Figs. 16-18)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..runtime.signals import read_signals
    from ..trial.plots import moving_average

    groups: dict[str, list[TrialEntry]] = {}
    for e in data.entries:
        if e.record and (e.dir / "signals.csv").is_file():
            groups.setdefault(str(e.record.get("scenario")), []).append(e)
    out = []
    for scn, entries in groups.items():
        fig, ax = plt.subplots(figsize=(9, 3.8))
        ref_drawn = False
        for e in entries:
            sig = read_signals(e.dir / "signals.csv")
            if sig.get("t_s") is None or sig["t_s"].size < 2:
                continue
            if not ref_drawn:
                ax.plot(sig["t_s"], sig["reference_rad_s"], "k--", lw=1, label="reference")
                ref_drawn = True
            ax.plot(sig["t_s"], moving_average(sig["crawler_rate_rad_s"]), lw=1.2,
                    label=f"{e.record['setup']} {e.record['controller']}")  # type: ignore[index]
        ax.set_xlabel("time [s]")
        ax.set_ylabel("crawler velocity [rad/s]")
        ax.set_title(f"{scn}: crawler velocity, 50-sample average")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
        buf = io.BytesIO()
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=90)
        plt.close(fig)
        out.append((f"overview-{scn}.png", buf.getvalue()))
    return out


def _trial_html(e: TrialEntry) -> str:
    rec = e.record
    parts = [f'<section class="trial" id="{_e(e.name)}"><h3>{_e(e.name)} {_badge(rec.get("verdict") if rec else None)}'
             "</h3>"]
    if rec is None:
        parts.append("<p>not run (no record.json)</p></section>")
        return "".join(parts)
    d = rec.get("verdict_detail") or {}
    parts.append(f"<p>{_e(rec.get('setup'))} · {_e(rec.get('controller'))} · {_e(rec.get('scenario'))} on "
                 f"<b>{_e(rec.get('plant'))}</b>, seed {_e(rec.get('seed'))}, {_e(fmt(rec.get('duration_s')))} s, "
                 f"{'lock-step' if rec.get('fast') else 'real time'}; started {_e(rec.get('started_at'))}</p>")
    parts.append(f"<p>verdict: {_e(d.get('reason', ''))}<br>stop: <b>{_e(rec.get('stop_reason'))}</b> "
                 f"{_e(rec.get('stop_detail') or '')}; stop path: {_e(' → '.join(rec.get('stop_path') or []))}</p>")
    if d.get("limits"):
        rows = [[lim["metric"], bounds(lim), f"{fmt(lim['measured'], 4)} {lim['unit']}",
                 f"{fmt(lim['margin'], 3)} {lim['unit']}"
                 + (f" ({fmt(100 * lim['margin_rel'], 3)} %)" if lim.get("margin_rel") is not None else ""),
                 "pass" if lim["passed"] else "FAIL", lim.get("source", "")] for lim in d["limits"]]
        parts.append(_table(["metric", "limit", "measured", "margin", "result", "source"], rows, "limits"))
    m = rec.get("metrics") or {}
    parts.append(_table(["distance [rad]", "|λ̄|", "IAE [rad/s]", "MEACI [Nm]", "energy [J]", "energy/rad [J/rad]"],
                        [[fmt(m.get(k), 4) for k in ("distance_rad", "mean_abs_slip", "iae", "meaci", "energy_j",
                                                     "energy_per_rad")]], "metrics"))
    loop = rec.get("loop") or {}
    sched = loop.get("scheduler") or {}
    parts.append(_table(["lateness p50 [ms]", "p99 [ms]", "max [ms]", "overruns", "cycles", "scheduler",
                         "signals lost"],
                        [[fmt(loop.get("lateness_p50_ms")), fmt(loop.get("lateness_p99_ms")),
                          fmt(loop.get("lateness_max_ms")), fmt(loop.get("overruns")), fmt(rec.get("cycles")),
                          f"{sched.get('policy', '?')} {sched.get('priority', '')}".strip(),
                          fmt(rec.get("signals_lost"))]], "timing"))
    answers = step_answers(rec)
    if answers:
        parts.append(_table(["step", "when", "instruction", "answer"],
                            [[a["id"], a.get("when", ""), a.get("text", ""), answer_text(a)] for a in answers],
                            "answers"))
    if e.set_aside:
        parts.append(f"<p class='small'>earlier interrupted attempts kept in: {_e(', '.join(e.set_aside))}</p>")
    for name, png in trial_plots(e):
        parts.append(_img(png, f"{e.name} {name}", "plot"))
    parts.append("</section>")
    return "".join(parts)


def report_html(data: ReportData) -> str:
    md_header = header_md(data)
    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
             f"<title>{_e(md_header[0].lstrip('# '))}</title><style>{CSS}</style></head><body>",
             f"<h1>{_e(md_header[0].lstrip('# '))}</h1><ul>"]
    parts += [f"<li>{_e(line[2:])}</li>" for line in md_header[2:] if line.startswith("- ")]
    parts.append("</ul>")
    if data.summary:
        s = data.summary
        header, rows = matrix_rows(s)
        parts.append("<h2>Table 7 layout: measured <span class='paper'>(paper)</span></h2>")
        parts.append(_table(header, rows, "matrix"))
        notes = sorted({c["paper_note"] for c in s["cells"] if c.get("paper_note")})
        parts += [f"<p class='small'>{_e(n)}</p>" for n in notes]
        parts.append("<p class='small'>IAE and MEACI in the paper's units (Eq. 42 as printed, Eq. 41 in units of the "
                     "nominal torque: trial/metrics.py). A simulator is not expected to hit the lab's numbers; the "
                     "orderings below are the check that model and controllers are plausible.</p>")
        e = s.get("energy") or {}
        parts.append("<h2>Energy per radian</h2>")
        parts.append(_table(["2wd [J/rad]", "3wd [J/rad]", "cell pairs", "2wd vs 3wd [%]", "paper [%]"],
                            [[fmt(e.get("mean_2wd_j_per_rad"), 4), fmt(e.get("mean_3wd_j_per_rad"), 4),
                              fmt(e.get("cells_compared")), fmt(e.get("difference_2wd_vs_3wd_pct")),
                              fmt(e.get("paper_pct"))]], "energy"))
        parts.append(f"<p class='small'>{_e(e.get('definition', ''))}</p>")
        parts.append("<h2>The paper's orderings in this run</h2>")
        rows = []
        for o in s.get("orderings", []):
            p = o.get("paper") or {}
            rows.append([o["claim"], o["status"], f"{o['held']}/{o['total']}",
                         f"{p.get('status', '–')} ({p.get('held', 0)}/{p.get('total', 0)})",
                         "; ".join(f"{c['where']}: {'✓' if c['holds'] else '✗'} {c['text']}"
                                   for c in o["comparisons"])])
        parts.append(_table(["ordering", "this run", "held", "paper's Table 7", "comparisons"], rows, "orderings"))
        for name, png in overview_plots(data):
            parts.append(_img(png, name, "overview"))
    parts.append("<h2>Trials</h2>")
    parts.append(_table(["trial", "verdict", "reason", "stop"],
                        [[f"<a href='#{_e(t.name)}'>{_e(t.name)}</a>",
                          _badge((t.record or {}).get("verdict") if t.record else None),
                          _e(((t.record or {}).get("verdict_detail") or {}).get("reason", "")),
                          _e((t.record or {}).get("stop_reason", "not run"))] for t in data.entries],
                        "trials", raw=True))
    parts += [_trial_html(t) for t in data.entries]
    parts.append("</body></html>")
    return "\n".join(parts)
