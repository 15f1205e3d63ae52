"""Builds report.html, report.md and junit.xml in memory and writes them only when all three could be built."""

from __future__ import annotations

from pathlib import Path

from ..trial.record import write_atomic
from .data import load
from .html import render_html
from .junit import render_junit
from .markdown import render_markdown
from .sections import build


def write_report(folder: Path) -> list[Path]:
    """Build report.html, report.md and junit.xml in memory, then write them into ``folder``."""
    data = load(Path(folder))
    report = build(data)  # one set of sections, rendered three ways
    texts = {"report.html": render_html(report, data), "report.md": render_markdown(report),
             "junit.xml": render_junit(report)}
    paths = []
    for name, text in texts.items():
        write_atomic(data.root / name, text)
        paths.append(data.root / name)
    return paths
