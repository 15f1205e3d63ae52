"""`crawlerbench --help` loads no heavy module, and its command list says what the commands say."""

from __future__ import annotations

import subprocess
import sys

import click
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


def test_short_help_table_matches_the_commands():
    from crawlerbench.cli import app as app_module

    group = typer.main.get_group(app_module.app)
    ctx = click.Context(group)
    for name in group.list_commands(ctx):
        real = group.get_command(ctx, name).get_short_help_str(limit=1000)
        assert name in app_module.SHORT_HELP, f"add {name!r} to cli/app.py SHORT_HELP (else --help imports it)"
        assert app_module.SHORT_HELP[name] == real, name
