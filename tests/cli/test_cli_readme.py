"""The README's commands are the user's entry: every `crawlerbench CMD --option` it shows must exist.

The commissioning procedure (README "On hardware") is followed with gloves on, from the page; an
option renamed in the code and not in the README would stop a first day at step one.
"""

from __future__ import annotations

import re
from pathlib import Path

import typer.main

README = Path(__file__).parents[2] / "README.md"
COMMAND = re.compile(r"crawlerbench ([a-z][a-z-]*)((?: +[^`\n]*)?)")


def shown_commands() -> dict[str, set[str]]:
    """Each command the README shows, with the long options shown with it (code spans and blocks)."""
    text = README.read_text(encoding="utf-8")
    spans = re.findall(r"```.*?```", text, flags=re.S) + re.findall(r"`([^`\n]+)`", text)
    found: dict[str, set[str]] = {}
    for span in spans:
        span = re.sub(r"\\\n|\n\s+(?=\[)", " ", span)  # continued lines: `\` and a synopsis's `[--...`
        for name, rest in COMMAND.findall(span):
            found.setdefault(name, set()).update(re.findall(r"(?<![\w-])(--[a-z][a-z-]*)", rest.split("#")[0]))
    return found


def test_every_command_and_option_the_readme_shows_exists():
    from crawlerbench.cli import app as app_module

    group = typer.main.get_group(app_module.app)
    ctx = typer.Context(group)
    shown = shown_commands()
    assert {"probe", "commission", "jog", "imu-sniff", "run", "check"} <= set(shown)  # the procedure's steps
    problems = []
    for name, options in sorted(shown.items()):
        command = group.get_command(ctx, name)
        if command is None:
            problems.append(f"README shows `crawlerbench {name}`, which does not exist")
            continue
        known = {opt for param in command.params for opt in (*param.opts, *param.secondary_opts)} | {"--help"}
        problems += [f"README shows `crawlerbench {name} {o}`, which it does not take" for o in sorted(options - known)]
    assert not problems, "\n".join(problems)
