"""Builds report.html, report.md and junit.xml in memory and writes them only when all three could be built."""

from __future__ import annotations

from pathlib import Path

from ..trial.record import write_atomic
from .data import load
from .html import report_html
from .junit import junit_xml
from .markdown import report_markdown


def write_report(folder: Path) -> list[Path]:
    """Build report.html, report.md and junit.xml in memory, then write them into ``folder``."""
    data = load(Path(folder))
    texts = {"report.html": report_html(data), "report.md": report_markdown(data), "junit.xml": junit_xml(data)}
    paths = []
    for name, text in texts.items():
        write_atomic(data.root / name, text)
        paths.append(data.root / name)
    return paths
