"""`crawlerbench --help` loads no heavy module, and its command list says what the commands say."""

from __future__ import annotations

import subprocess
import sys

import typer.core
import typer.main

HEAVY = ("numpy", "numba", "pydantic", "canopen", "can", "scipy", "matplotlib", "yaml")

SCRIPT = f"""
import sys
from crawlerbench.cli.app import main
sys.argv = ["crawlerbench", "--help"]
try:
    main()
except SystemExit:
    pass
print("LOADED", " ".join(sorted(m for m in sys.modules if m.split(".")[0] in {HEAVY!r})))
"""


def test_help_imports_no_heavy_module():
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "sweep" in p.stdout and "campaign" in p.stdout
    loaded = p.stdout.rsplit("LOADED", 1)[1].split()
    assert loaded == [], f"--help imported {loaded}"


def test_listing_read_from_source_matches_the_commands():
    from crawlerbench.cli import app as app_module

    docs = app_module._command_docs()
    assert docs is not None, "a cli module's register() is not app.command('name')(function)"
    group = typer.main.get_group(app_module.app)
    ctx = typer.Context(group)
    assert list(docs) == group.list_commands(ctx)
    for name, (_module, doc) in docs.items():
        real = group.get_command(ctx, name)
        assert typer.core.TyperCommand(name, help=doc).get_short_help_str(limit=200) == \
            real.get_short_help_str(limit=200), name
