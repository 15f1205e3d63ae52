"""report.html: the report's sections through a Jinja2 template (templates/report.html.j2, autoescaped).

Self-contained so it opens offline, from a USB stick, on the test station: the CSS is inlined and
every plot is a base64 PNG. The plots are the only content made here (from the trial folders); every
word and number comes from sections.py, the same as report.md and junit.xml.
"""

from __future__ import annotations

import base64
import io
import tempfile
from functools import cache
from pathlib import Path

import jinja2

from .data import ReportData, TrialEntry
from .sections import Report, build


@cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.PackageLoader("crawlerbench.report", "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["b64"] = lambda data: base64.b64encode(data).decode("ascii")
    return env


def trial_plots(e: TrialEntry) -> list[tuple[str, bytes]]:
    """The trial's plot PNGs: from its folder, or drawn now from signals.csv when the files are missing."""
    rec = e.record
    if rec is None:
        return []
    names = list(rec.files.plots or [])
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
    per_wheel = ((rec.metrics or {}).get("per_wheel") or {}).get("mean_abs_slip") or [0, 0, 0]
    driven = [i + 1 for i, v in enumerate(per_wheel) if v is not None]  # undriven wheels have no slip metric
    with tempfile.TemporaryDirectory() as tmp:
        paths = plot_trial(sig, Path(tmp), f"{rec.setup} · {rec.controller} · {rec.scenario}", driven)
        return [(p.name, p.read_bytes()) for p in paths]


def overview_plots(data: ReportData) -> list[tuple[str, bytes]]:
    """Per scenario, every trial's crawler velocity (50-sample average) against the reference (Figs. 16-18)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..runtime.signals import read_signals
    from ..trial.smoothing import moving_average

    groups: dict[str, list[TrialEntry]] = {}
    for e in data.entries:
        if e.record and (e.dir / "signals.csv").is_file():
            groups.setdefault(e.record.scenario, []).append(e)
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
                    label=f"{e.record.setup} {e.record.controller}")  # type: ignore[union-attr]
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


def render_html(r: Report, data: ReportData) -> str:
    """The report's sections with the plots of ``data``'s trials (and a campaign's overview) embedded."""
    plots = {t.name: trial_plots(t.entry) if t.ran else [] for t in r.trials}
    overview = overview_plots(data) if r.summary else []
    return _environment().get_template("report.html.j2").render(r=r, plots=plots, overview=overview)


def report_html(data: ReportData) -> str:
    return render_html(build(data), data)
