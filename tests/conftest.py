"""Shared fixtures: the built-in profile and scenarios, and a CLI runner."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from crawlerbench.config import load_profile, load_scenario


@pytest.fixture(scope="session")
def profile():
    return load_profile().doc


@pytest.fixture(scope="session")
def nom():
    return load_scenario("nom").doc


@pytest.fixture()
def cli():
    """Invoke the crawlerbench CLI in-process; returns (exit_code, stdout, stderr)."""
    from crawlerbench.cli.app import app

    runner = CliRunner()

    def invoke(*args: str, input: str | None = None):
        result = runner.invoke(app, list(args), input=input, catch_exceptions=False)
        return result.exit_code, result.stdout, result.stderr

    return invoke
