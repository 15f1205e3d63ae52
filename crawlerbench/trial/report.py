"""Reports of a trial or a campaign folder: report.html (self-contained), report.md and junit.xml.

The HTML embeds every plot as a base64 PNG and carries its own CSS: it opens offline, from a USB
stick, on the test station. Everything is computed from the records (and signals) on disk, so a
report of a resumed campaign is the same as that of one that never stopped. All three files are
built in memory first and written only when all of them could be built.
"""

from __future__ import annotations

import base64
import datetime as dt
import html
import io
import json
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from .campaign import CAMPAIGN_FILE, METRIC_COLUMNS, campaign_entries, summarize
from .record import read_record

COLUMN_LABELS = {"mean_abs_slip": "|λ̄|", "distance_rad": "dist [rad]", "iae": "IAE", "meaci": "MEACI [Nm]"}


class ReportError(Exception):
    """A folder that cannot be reported on (one line, exit code 2)."""


@dataclass
class TrialEntry:
    name: str
    plan: dict
    record: dict | None
    dir: Path
    set_aside: list[str] = field(default_factory=list)


@dataclass
class ReportData:
    kind: str  # "trial" | "campaign"
    root: Path
    entries: list[TrialEntry]
    summary: dict | None
    campaign: dict | None


def _read_json(path: Path) -> dict:
    try:
        return read_record(path)
    except json.JSONDecodeError as exc:
        raise ReportError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}): {exc.msg}") from None
    except OSError as exc:
        raise ReportError(f"{path}: cannot read: {exc.strerror}") from None


def _plan_of_record(name: str, rec: dict) -> dict:
    return {"name": name, "setup": rec.get("setup"), "ctrl": rec.get("controller"),
            "scenario_name": rec.get("scenario"), "surface_case": rec.get("surface_case", "other")}


def load(folder: Path) -> ReportData:
    """A campaign folder (campaign.json) or a trial folder (record.json)."""
    root = Path(folder)
    if not root.is_dir():
        raise ReportError(f"{root}: not a folder: expected a trial folder (record.json) or a campaign folder "
                          f"({CAMPAIGN_FILE})")
    if (root / CAMPAIGN_FILE).is_file():
        _read_json(root / CAMPAIGN_FILE)
        for t in _read_json(root / CAMPAIGN_FILE).get("trials", []):
            rp = root / t["dir"] / "record.json"
            if rp.is_file():
                _read_json(rp)
        doc, pairs = campaign_entries(root)
        entries = [TrialEntry(name=p["name"], plan=p, record=r, dir=root / p["dir"], set_aside=p.get("set_aside", []))
                   for p, r in pairs]
        return ReportData("campaign", root, entries, summarize(pairs), doc)
    if (root / "record.json").is_file():
        rec = _read_json(root / "record.json")
        return ReportData("trial", root, [TrialEntry(root.name, _plan_of_record(root.name, rec), rec, root)],
                          None, None)
    raise ReportError(f"{root}: expected a trial folder (record.json) or a campaign folder ({CAMPAIGN_FILE}), "
                      "found neither")


# ------------------------------------------------------------------------------------------ text


def fmt(v: object, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int | float):
        f = float(v)
        if not math.isfinite(f):
            return "–"
        return f"{f:.{digits}g}" if abs(f) < 1e5 else f"{f:.3e}"
    return str(v)


def _surface_label(cell: dict) -> str:
    return cell["surface_case"] if cell["surface_case"] != "other" else cell["scenario"]


def matrix_rows(summary: dict) -> tuple[list[str], list[list[str]]]:
    """Table 7 layout: one row per controller × surface, per setup the four metrics (measured / paper)."""
    header = ["ctrl", "surface"]
    for s in summary["setups"]:
        header += [f"{s} {COLUMN_LABELS[c]}" for c in METRIC_COLUMNS]
    by = {(c["ctrl"], c["scenario"], c["setup"]): c for c in summary["cells"]}
    rows = []
    for ctrl in summary["ctrls"]:
        for scn in summary["scenarios"]:
            row = [ctrl, scn["surface_case"] if scn["surface_case"] != "other" else scn["name"]]
            for s in summary["setups"]:
                cell = by.get((ctrl, scn["name"], s))
                for col in METRIC_COLUMNS:
                    if cell is None:
                        row.append("")
                        continue
                    paper = (cell.get("paper") or {}).get(col)
                    row.append(f"{fmt(cell.get(col))} ({fmt(paper)})")
            rows.append(row)
    return header, rows


def md(text: object) -> str:
    """A Markdown table cell: pipes escaped, no line breaks."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def summary_markdown(summary: dict, brief: bool = False) -> str:
    """The campaign summary in Markdown: Table 7 matrix (measured, paper in brackets), energy, orderings."""
    lines = ["## Table 7 layout: measured (paper)", ""]
    header, rows = matrix_rows(summary)
    lines.append("| " + " | ".join(md(h) for h in header) + " |")
    lines.append("|" + "---|" * len(header))
    lines += ["| " + " | ".join(md(c) for c in r) + " |" for r in rows]
    aborted = [f"{c['ctrl']} {_surface_label(c)} {c['setup']}" for c in summary["cells"] if c.get("aborted")]
    if aborted:
        lines += ["", "- aborted trials are kept out of the averages: " + ", ".join(aborted)]
    notes = sorted({c["paper_note"] for c in summary["cells"] if c.get("paper_note")})
    lines += [""] + [f"- {n}" for n in notes]
    e = summary.get("energy") or {}
    lines += ["", "## Energy per radian", "",
              f"- 2wd {fmt(e.get('mean_2wd_j_per_rad'), 4)} J/rad, 3wd {fmt(e.get('mean_3wd_j_per_rad'), 4)} J/rad "
              f"over {e.get('cells_compared', 0)} cell pair(s) on NOM and S1: 2wd vs 3wd "
              f"{fmt(e.get('difference_2wd_vs_3wd_pct'), 3)} % (paper {fmt(e.get('paper_pct'))} %)",
              f"- definition: {e.get('definition', '')}", ""]
    lines += ["## The paper's orderings in this run", "",
              "| ordering | this run | held | paper's Table 7 |", "|---|---|---|---|"]
    for o in summary.get("orderings", []):
        p = o.get("paper") or {}
        lines.append(f"| {o['claim']} | **{o['status']}** | {o['held']}/{o['total']} | "
                     f"{p.get('status', '–')} ({p.get('held', 0)}/{p.get('total', 0)}) |")
    if not brief:
        for o in summary.get("orderings", []):
            failed = [c for c in o["comparisons"] if not c["holds"]]
            if failed:
                lines.append("")
                lines.append(f"- {o['claim']}: not in " + "; ".join(f"{c['where']} ({c['text']})" for c in failed))
    return "\n".join(lines) + "\n"


def _limits_md(rec: dict) -> list[str]:
    d = rec.get("verdict_detail") or {}
    out = [f"- verdict: **{str(rec.get('verdict', '?')).upper()}**: {d.get('reason', '')}"]
    if d.get("limits"):
        out += ["", "| metric | limit | measured | margin | ok |", "|---|---|---|---|---|"]
        for lim in d["limits"]:
            out.append(f"| {lim['metric']} | {_bounds(lim)} | {fmt(lim['measured'], 4)} {lim['unit']} | "
                       f"{fmt(lim['margin'], 3)} {lim['unit']} | {'yes' if lim['passed'] else 'NO'} |")
    return out


def _bounds(lim: dict) -> str:
    from .verdict import describe_bounds

    return describe_bounds(lim)


def _answers(rec: dict) -> list[dict]:
    steps = rec.get("operator_steps") or {}
    return [*(steps.get("before") or []), *(steps.get("after") or [])]


def _answer_text(a: dict) -> str:
    v = a.get("answer")
    if a.get("kind") == "confirm":
        text = "confirmed" if v else "not confirmed"
    elif a.get("kind") == "value":
        text = f"{fmt(v, 6)} {a.get('unit') or ''}".strip() if v is not None else "–"
    elif a.get("kind") == "yes-no":
        text = "–" if v is None else ("yes" if v else "no")
    else:
        text = str(v) if v else "–"
    src = a.get("source")
    if src == "carried":
        return f"{text} (carried from {a.get('carried_from') or 'the previous trial'})"
    return f"{text} ({src})" if src else text


def trial_markdown(e: TrialEntry, rel: str) -> list[str]:
    rec = e.record
    lines = [f"### {e.name}", ""]
    if rec is None:
        lines.append("- not run (no record.json)")
        return [*lines, ""]
    m = rec.get("metrics") or {}
    loop = rec.get("loop") or {}
    lines += [f"- {rec.get('setup')} · {rec.get('controller')} · {rec.get('scenario')} on {rec.get('plant')} "
              f"(seed {rec.get('seed')}, {fmt(rec.get('duration_s'))} s, "
              f"{'lock-step' if rec.get('fast') else 'real time'})",
              f"- stop: {rec.get('stop_reason')} {rec.get('stop_detail') or ''}".rstrip()]
    lines += _limits_md(rec)
    lines += ["", "- metrics: " + ", ".join(f"{k} {fmt(m.get(k), 4)}" for k in (*METRIC_COLUMNS, "energy_per_rad")),
              f"- loop: lateness p50 {fmt(loop.get('lateness_p50_ms'))} / p99 {fmt(loop.get('lateness_p99_ms'))} / "
              f"max {fmt(loop.get('lateness_max_ms'))} ms, overruns {fmt(loop.get('overruns'))}, "
              f"{(loop.get('scheduler') or {}).get('policy', '?')}"]
    if e.set_aside:
        lines.append(f"- earlier interrupted attempts kept in: {', '.join(e.set_aside)}")
    answers = _answers(rec)
    if answers:
        lines += ["", "| step | when | instruction | answer |", "|---|---|---|---|"]
        lines += [f"| {md(a['id'])} | {a.get('when')} | {md(a.get('text'))} | {md(_answer_text(a))} |"
                  for a in answers]
    for p in (rec.get("files") or {}).get("plots") or []:
        lines.append(f"\n![{p}]({rel}/{p})")
    return [*lines, ""]


def _header_md(data: ReportData) -> list[str]:
    first = next((e.record for e in data.entries if e.record), {}) or {}
    sw = first.get("software") or {}
    prof = first.get("profile") or {}
    lines = [f"# crawlerbench {data.kind} report: {data.root.name}", "",
             f"- generated {dt.datetime.now(dt.UTC).isoformat(timespec='seconds')}",
             f"- profile {prof.get('name')} (sha256 {str(prof.get('sha256', ''))[:12]})",
             "- software: " + ", ".join(f"{k} {v}" for k, v in sw.items())]
    if data.campaign:
        c = data.campaign
        n_done = sum(1 for e in data.entries if e.record)
        lines.append(f"- campaign status: {c.get('status')} ({n_done}/{len(data.entries)} trials recorded)"
                     + (f": {c['message']}" if c.get("message") else ""))
    counts: dict[str, int] = {}
    for e in data.entries:
        v = (e.record or {}).get("verdict", "not run")
        counts[v] = counts.get(v, 0) + 1
    lines.append("- verdicts: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
    return [*lines, ""]


def report_markdown(data: ReportData) -> str:
    lines = _header_md(data)
    if data.summary:
        lines.append(summary_markdown(data.summary))
    lines += ["## Trials", "", "| trial | verdict | reason | stop |", "|---|---|---|---|"]
    for e in data.entries:
        r = e.record or {}
        lines.append(f"| {md(e.name)} | {str(r.get('verdict', 'not run')).upper()} | "
                     f"{md((r.get('verdict_detail') or {}).get('reason', ''))} | {r.get('stop_reason', '–')} |")
    lines.append("")
    for e in data.entries:
        lines += trial_markdown(e, os.path.relpath(e.dir, data.root))
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------ HTML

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
    from .plots import plot_trial
    from .signals import read_signals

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

    from .plots import moving_average
    from .signals import read_signals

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
        rows = [[lim["metric"], _bounds(lim), f"{fmt(lim['measured'], 4)} {lim['unit']}",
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
    answers = _answers(rec)
    if answers:
        parts.append(_table(["step", "when", "instruction", "answer"],
                            [[a["id"], a.get("when", ""), a.get("text", ""), _answer_text(a)] for a in answers],
                            "answers"))
    if e.set_aside:
        parts.append(f"<p class='small'>earlier interrupted attempts kept in: {_e(', '.join(e.set_aside))}</p>")
    for name, png in trial_plots(e):
        parts.append(_img(png, f"{e.name} {name}", "plot"))
    parts.append("</section>")
    return "".join(parts)


def report_html(data: ReportData) -> str:
    md_header = _header_md(data)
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
        parts.append("<p class='small'>A simulator is not expected to hit the lab's numbers (and the paper's IAE is "
                     "in other units); the orderings below are the check that model and controllers are plausible."
                     "</p>")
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


# ------------------------------------------------------------------------------------------ JUnit


def _wall_s(rec: dict) -> float:
    try:
        a = dt.datetime.fromisoformat(rec["started_at"])
        b = dt.datetime.fromisoformat(rec["finished_at"])
        return max(0.0, (b - a).total_seconds())
    except (KeyError, TypeError, ValueError):
        return 0.0


def _case_time_s(e: TrialEntry) -> float:
    """The campaign's measured wall time of the trial, else the record's (second-resolution) times."""
    wall = e.plan.get("wall_s")
    if isinstance(wall, int | float):
        return float(wall)
    return _wall_s(e.record) if e.record else 0.0


def junit_xml(data: ReportData) -> str:
    """One <testcase> per trial; <failure> for fail / aborted with the reason, <skipped> when not run."""
    cases = []
    failures = skipped = 0
    total_time = 0.0
    for e in data.entries:
        rec = e.record
        case = ET.Element("testcase", {
            "classname": f"crawlerbench.{e.plan.get('scenario_name')}.{e.plan.get('setup')}",
            "name": f"{e.name}", "time": f"{_case_time_s(e):.3f}"})
        if rec is None:
            ET.SubElement(case, "skipped", {"message": "not run (no record.json)"})
            skipped += 1
        else:
            total_time += _case_time_s(e)
            verdict = rec.get("verdict")
            reason = (rec.get("verdict_detail") or {}).get("reason", "")
            if verdict != "pass":
                failures += 1
                f = ET.SubElement(case, "failure", {"message": f"{verdict}: {reason}"[:500],
                                                    "type": "aborted" if verdict == "aborted" else "verdict"})
                f.text = "\n".join(
                    [f"stop_reason: {rec.get('stop_reason')} {rec.get('stop_detail') or ''}".rstrip()]
                    + [f"{lim['metric']}: measured {fmt(lim['measured'], 4)} {lim['unit']}, limit {_bounds(lim)}, "
                       f"margin {fmt(lim['margin'], 3)} {lim['unit']}"
                       for lim in (rec.get("verdict_detail") or {}).get("limits", []) if not lim["passed"]])
            out = ET.SubElement(case, "system-out")
            out.text = json.dumps({"metrics": rec.get("metrics"), "verdict_detail": rec.get("verdict_detail")},
                                  default=str)
        cases.append(case)
    first = next((e.record for e in data.entries if e.record), {}) or {}
    suite = ET.Element("testsuite", {
        "name": f"crawlerbench {data.kind} {data.root.name}", "tests": str(len(cases)), "failures": str(failures),
        "errors": "0", "skipped": str(skipped), "time": f"{total_time:.3f}",
        "timestamp": str(first.get("started_at", dt.datetime.now(dt.UTC).isoformat(timespec="seconds")))[:19],
        "hostname": str((first.get("software") or {}).get("host", "localhost")),
    })
    props = ET.SubElement(suite, "properties")
    for k, v in (first.get("software") or {}).items():
        ET.SubElement(props, "property", {"name": f"software.{k}", "value": str(v)})
    ET.SubElement(props, "property", {"name": "plant", "value": str(first.get("plant"))})
    suite.extend(cases)
    suites = ET.Element("testsuites", {"name": "crawlerbench", "tests": str(len(cases)), "failures": str(failures),
                                       "errors": "0", "time": f"{total_time:.3f}"})
    suites.append(suite)
    ET.indent(suites)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, encoding="unicode") + "\n"


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_report(folder: Path) -> list[Path]:
    """Build report.html, report.md and junit.xml in memory, then write them into ``folder``."""
    data = load(Path(folder))
    texts = {"report.html": report_html(data), "report.md": report_markdown(data), "junit.xml": junit_xml(data)}
    paths = []
    for name, text in texts.items():
        _write_atomic(data.root / name, text)
        paths.append(data.root / name)
    return paths
