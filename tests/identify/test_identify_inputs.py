"""Bad inputs to `crawlerbench fit` are one-line errors with exit code 2; the run reader checks its files."""

from __future__ import annotations

import json

import pytest
from identify_helpers import cli_invoke, one_line_error, write_sim_run

from crawlerbench.identify import RunDataError, load_run


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    return write_sim_run(tmp_path_factory.mktemp("short") / "run", scenario="step-validation", duration_s=4.0)


def test_folder_without_signals_csv(tmp_path):
    (tmp_path / "run").mkdir()
    code, _, stderr = cli_invoke("fit", str(tmp_path / "run"))
    assert code == 2
    line = one_line_error(stderr)
    assert "signals.csv" in line and str(tmp_path / "run") in line


def test_missing_directory_and_bad_wheel(tmp_path, short_run):
    code, _, stderr = cli_invoke("fit", str(tmp_path / "nope"))
    assert code == 2
    assert "no such directory" in one_line_error(stderr)
    code, _, stderr = cli_invoke("fit", str(short_run), "--wheel", "4")
    assert code == 2
    assert "--wheel" in one_line_error(stderr)


def test_broken_signals_and_record(tmp_path, short_run):
    run = tmp_path / "broken"
    run.mkdir()
    (run / "record.json").write_text((short_run / "record.json").read_text())
    (run / "signals.csv").write_text("cycle,t_s\n0,0\n")
    code, _, stderr = cli_invoke("fit", str(run))
    assert code == 2
    assert "signals.csv" in one_line_error(stderr) and "columns" in stderr
    (run / "signals.csv").write_text((short_run / "signals.csv").read_text())
    (run / "record.json").write_text("{not json")
    code, _, stderr = cli_invoke("fit", str(run))
    assert code == 2
    assert "record.json" in one_line_error(stderr)
    rec = json.loads((short_run / "record.json").read_text())
    rec["setup"] = "4wd"
    (run / "record.json").write_text(json.dumps(rec))
    with pytest.raises(RunDataError, match="setup"):
        load_run(run)


def test_undriven_wheel_is_refused(tmp_path):
    run = write_sim_run(tmp_path / "run2wd", scenario="step-validation", setup="2wd", duration_s=4.0)
    code, _, stderr = cli_invoke("fit", str(run), "--wheel", "2")
    assert code == 2
    assert "undriven" in one_line_error(stderr)


def test_imposed_traction_run_cannot_be_fitted(tmp_path):
    run = write_sim_run(tmp_path / "obs", scenario="observer-step")
    code, _, stderr = cli_invoke("fit", str(run))
    assert code == 2
    assert "imposes the traction" in one_line_error(stderr)
