"""Sweeps on several processes or a Dask cluster give the serial run's results, for the same seeds."""

from __future__ import annotations

import json
import sys

import pytest

SWEEP = ("sweep", "--setups", "2wd,3wd", "--ctrls", "pid", "--xi-min", "0.8", "--xi-max", "1.1", "--xi-step", "0.1",
         "--duration", "4", "--settle", "2", "--repeats", "1", "--seed", "5", "--json")


def _results(out: str) -> list[dict]:
    rows = json.loads(out)["results"]
    for r in rows:
        r.pop("wall_time_s")
    return rows


def test_sweep_results_do_not_depend_on_the_number_of_workers(cli):
    code1, out1, _ = cli(*SWEEP, "--workers", "1")
    code2, out2, _ = cli(*SWEEP, "--workers", "2")
    assert code1 == code2 == 0
    assert _results(out1) == _results(out2)
    assert [r["setup"] for r in _results(out2)] == ["2wd", "3wd"]  # in the order asked for


def test_sweep_on_a_dask_cluster_equals_the_serial_run(cli):
    distributed = pytest.importorskip("dask.distributed", reason="dask is the optional 'cluster' extra")
    code1, out1, _ = cli(*SWEEP, "--workers", "1")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as lc:
        code2, out2, _ = cli(*SWEEP, "--dask", lc.scheduler_address)
    assert code1 == code2 == 0
    assert _results(out1) == _results(out2)


def test_dask_option_without_dask_says_how_to_install(cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    code, out, err = cli(*SWEEP, "--dask", "tcp://127.0.0.1:8786")
    assert code == 2
    assert "pip install 'crawlerbench[cluster]'" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err + out


def test_negative_workers_is_bad_input(cli):
    code, _out, err = cli(*SWEEP, "--workers", "-1")
    assert code == 2 and "--workers" in err
