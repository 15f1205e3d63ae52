"""Lock-step campaigns side by side: the same records for any --workers, on Dask too; never on hardware."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from campaign_helpers import SIM, run_cli, short_scenario

from crawlerbench.campaign.run import CampaignHooks, CampaignOptions, run_campaign
from crawlerbench.trial.steps import StepRunner

MATRIX = ["--setups", "2wd,3wd", "--ctrls", "pid,slip"]


def _campaign(tmp: Path, scen: Path, name: str, *extra: str):
    out = tmp / name
    res = run_cli(["campaign", *MATRIX, "--scenarios", str(scen), "--out", str(out), "--no-input", "--no-plots",
                   *SIM, *extra], cwd=tmp, close_stdin=True)
    assert res.returncode in (0, 1) and "Traceback" not in res.stdout + res.stderr, res.stdout + res.stderr
    return out, res


def _results(out: Path) -> tuple[dict, dict]:
    """(summary, per trial: metrics, verdict, operator step answers and sources, signals.csv)."""
    doc = json.loads((out / "campaign.json").read_text())
    trials = {}
    for t in doc["trials"]:
        assert t["status"] == "finished", t
        rec = json.loads((out / t["dir"] / "record.json").read_text())
        steps = [(e["id"], e["answer"], e["source"], e.get("carried_from"))
                 for e in rec["operator_steps"]["before"] + rec["operator_steps"]["after"]]
        trials[t["name"]] = (rec["metrics"], rec["verdict"], rec["seed"], steps,
                             (out / t["dir"] / "signals.csv").read_text())
    return doc["summary"], trials


@pytest.fixture(scope="module")
def serial_and_two(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("par")
    scen = short_scenario(tmp, duration=1.0)
    one, _ = _campaign(tmp, scen, "one", "--workers", "1")
    two, res = _campaign(tmp, scen, "two", "--workers", "2")
    assert "4 trial(s) run" in res.stdout
    return tmp, scen, one, two


def test_two_workers_give_the_serial_records(serial_and_two):
    _tmp, _scen, one, two = serial_and_two
    s1, t1 = _results(one)
    s2, t2 = _results(two)
    assert s1 == s2
    assert t1 == t2
    # the serial run's step carrying is kept: the second trial on a setup finds its motors unchanged
    assert any(src == "carried" for _m, _v, _s, steps, _sig in t2.values() for _i, _a, src, _c in steps)


def test_resume_after_an_interrupted_parallel_campaign_reruns_only_that_trial(serial_and_two):
    tmp, _scen, one, two = serial_and_two
    victim = two / "trials" / "03-short-3wd-pid"
    (victim / "record.json").unlink()  # as if its worker was killed mid-trial
    res = run_cli(["campaign", "--resume", "--out", str(two), "--no-input", "--workers", "2", *SIM], cwd=tmp,
                  close_stdin=True)
    assert res.returncode in (0, 1), res.stdout + res.stderr
    assert "1 trial(s) run, 3 already finished" in res.stdout, res.stdout
    assert (two / "trials" / "03-short-3wd-pid.interrupted-1").is_dir()
    assert _results(two)[1]["03-short-3wd-pid"][:3] == _results(one)[1]["03-short-3wd-pid"][:3]


def test_dask_local_cluster_gives_the_serial_records(serial_and_two, tmp_path):
    distributed = pytest.importorskip("dask.distributed", reason="Dask is the optional extra crawlerbench[cluster]")
    _tmp, scen, one, _two = serial_and_two
    out = tmp_path / "dask"
    opts = CampaignOptions(setups=["2wd", "3wd"], ctrls=["pid", "slip"], scenarios=[str(scen)], out=out,
                           no_input=True, fast=True, plant="sim", realtime=False, plots=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        opts.dask = cluster.scheduler_address
        result = run_campaign(opts, CampaignHooks(steps=StepRunner(no_input=True), say=lambda _t: None))
    assert result.status == "complete" and len(result.ran) == 4
    assert _results(out) == _results(one)


@pytest.mark.parametrize("extra", [["--plant", "sim", "--no-input", "--workers", "2"],
                                   ["--plant", "hw", "--no-input", "--yes", "--workers", "2"],
                                   ["--plant", "sim", "--fast", "--workers", "2"],
                                   ["--plant", "hw", "--no-input", "--yes", "--dask", "tcp://127.0.0.1:1"]])
def test_side_by_side_is_refused_on_hardware_without_fast_or_with_an_operator(tmp_path, extra):
    scen = short_scenario(tmp_path, duration=1.0)
    out = tmp_path / "refused"
    res = run_cli(["campaign", *MATRIX, "--scenarios", str(scen), "--out", str(out), "--no-realtime", *extra],
                  cwd=tmp_path, close_stdin=True)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and ("--workers" in lines[0] or "--dask" in lines[0] or "pip install" in lines[0]), lines
    assert not out.exists()  # nothing written


def test_dask_missing_says_how_to_install_it(tmp_path):
    import subprocess
    import sys

    scen = short_scenario(tmp_path, duration=1.0)
    code = ("import sys; sys.modules['dask'] = None; sys.modules['dask.distributed'] = None; "
            "from crawlerbench.cli.app import main; main()")
    res = subprocess.run([sys.executable, "-c", code, "campaign", *MATRIX, "--scenarios", str(scen), "--out",
                          str(tmp_path / "c"), "--no-input", *SIM, "--dask", "tcp://127.0.0.1:1"],
                         cwd=tmp_path, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=120)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install" in lines[0] and "crawlerbench[cluster]" in lines[0], res.stderr
    assert not (tmp_path / "c").exists()
