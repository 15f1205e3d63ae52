"""One error root: every crawlerbench exception carries its exit code, and the CLI maps them in one place."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest
import typer

import crawlerbench
from crawlerbench.bus.open import BusOpenError
from crawlerbench.bus.settings import BusSettingsError
from crawlerbench.campaign.plan import CampaignError
from crawlerbench.cli.common import UserError, guarded
from crawlerbench.config import ConfigError
from crawlerbench.devices.epos4 import DriveError
from crawlerbench.errors import CrawlerbenchError, ExitCode
from crawlerbench.report.data import ReportError
from crawlerbench.trial.runner import TrialError
from crawlerbench.trial.steps import StepsAborted


def _all_modules() -> list[str]:
    return [m.name for m in pkgutil.walk_packages(crawlerbench.__path__, "crawlerbench.")]


def test_every_exception_class_derives_from_the_one_root() -> None:
    strays = []  # Exception only: BaseException subclasses (KeyboardInterrupt-like stops) are signals, not errors
    for name in _all_modules():
        module = importlib.import_module(name)
        for cls_name, cls in vars(module).items():
            if (inspect.isclass(cls) and issubclass(cls, Exception) and cls.__module__ == name
                    and not cls_name.startswith("_")  # private: control flow inside one module, never raised out
                    and not issubclass(cls, CrawlerbenchError)):
                strays.append(f"{name}.{cls_name}")
    assert strays == [], ("derive these from crawlerbench.errors (InputError: bad input, exit 2; BusError: bus or "
                          "nodes, exit 3; FailedError: exit 1; Interrupted: exit 130), keeping a builtin base such "
                          "as ValueError alongside where callers catch it")


def test_exit_codes_match_the_documented_contract() -> None:
    assert [int(c) for c in ExitCode] == [0, 1, 2, 3, 130]
    assert ConfigError(["a.yaml: x: expected 1, found 2"]).exit_code == ExitCode.USAGE
    assert BusSettingsError("CAN_CONFIG: bad").exit_code == ExitCode.USAGE
    assert isinstance(BusSettingsError("x"), ValueError)  # older callers catch ValueError
    assert ReportError("x").exit_code == ExitCode.USAGE
    assert BusOpenError("x").exit_code == ExitCode.BUS
    assert DriveError("x").exit_code == ExitCode.BUS
    assert StepsAborted("s1", "aborted").exit_code == ExitCode.INTERRUPTED
    assert TrialError("x").exit_code == ExitCode.USAGE
    assert TrialError("x", exit_code=ExitCode.BUS).exit_code == 3
    assert CampaignError("x", exit_code=1).exit_code == 1


@pytest.mark.parametrize(("exc", "code", "lines"), [
    (ConfigError(["p.yaml: a: expected x, found y", "p.yaml: b: expected z, found w"]), 2,
     ["error: p.yaml: a: expected x, found y", "error: p.yaml: b: expected z, found w"]),
    (UserError("--rate: expected a number > 0, found -1"), 2, ["error: --rate: expected a number > 0, found -1"]),
    (BusOpenError("cannot open CAN bus -i socketcan -c can9"), 3, ["error: cannot open CAN bus -i socketcan -c can9"]),
    (TrialError("node(s) 7 do not answer", exit_code=3), 3, ["error: node(s) 7 do not answer"]),
    (StepsAborted("s1", "aborted at step s1"), 130, ["error: aborted at step s1"]),
    (KeyboardInterrupt(), 130, ["interrupted"]),
])
def test_guarded_prints_one_line_per_problem_and_exits_with_the_code(
        exc: BaseException, code: int, lines: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    @guarded
    def command() -> None:
        raise exc

    with pytest.raises(typer.Exit) as info:
        command()
    assert info.value.exit_code == code
    assert capsys.readouterr().err.splitlines() == lines
