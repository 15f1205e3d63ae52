"""The built-in profile against the paper's facts (issue 15 acceptance; docs/results.md has the numbers).

- `crawlerbench sweep --setups 2wd,3wd --ctrls pid,slip --json` (default grid, 3 noise realisations,
  the profile's sign law) gives Table 6's ordering 3wd+slip < 3wd+pid < 2wd+slip < 2wd+pid, strictly,
  with 3wd+pid and 2wd+slip within ±0.05 of the paper's 0.90 and 1.00.
- a campaign on NOM (lock-step simulated plant) has 3wd travel further than 2wd for every controller,
  and the campaign summary computes that ordering as held 3 of 3.
- the facts of targets/paper.yaml that the recalibration keeps: 2wd stalls on NOM open loop and with
  PID while 3wd drives and tracks, 1wd cannot climb, the supervisor's on/off times of Fig. 15. (2wd
  with slip control creeps instead of stalling: docs/results.md.)
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from crawlerbench.calibrate import Evaluator, load_targets
from crawlerbench.cli.app import app
from crawlerbench.config import load_profile

PAPER = {("2wd", "pid"): 1.33, ("2wd", "slip"): 1.00, ("3wd", "pid"): 0.90, ("3wd", "slip"): 0.53}


def invoke(*args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(app, list(args), catch_exceptions=False)
    return r.exit_code, r.stdout, r.stderr


def test_sweep_gives_table6_ordering_with_3wd_slip_lowest():
    code, out, err = invoke("sweep", "--setups", "2wd,3wd", "--ctrls", "pid,slip", "--json")
    assert code == 0, err
    rec = json.loads(out)
    lim = {(r["setup"], r["ctrl"]): r["limit_xi"] for r in rec["results"]}
    assert all(r["switching"] == "sign" for r in rec["results"] if r["ctrl"] == "slip")
    assert lim[("3wd", "slip")] < lim[("3wd", "pid")] < lim[("2wd", "slip")] < lim[("2wd", "pid")], lim
    for key in (("3wd", "pid"), ("2wd", "slip")):
        assert lim[key] == pytest.approx(PAPER[key], abs=0.05), (key, lim[key])
    assert {(r["setup"], r["ctrl"]): r["paper_xi"] for r in rec["results"]} == PAPER


def test_campaign_on_nom_3wd_travels_further_than_2wd_for_every_controller(tmp_path):
    out = tmp_path / "camp"
    code, stdout, err = invoke("campaign", "--scenarios", "nom", "--out", str(out), "--no-input", "--plant", "sim",
                               "--fast", "--no-realtime")
    assert code in (0, 1), err + stdout  # 1: a limit verdict failed (2wd stalls below NOM's 0.5 rad), not an error
    summary = json.loads((out / "campaign.json").read_text())["summary"]
    dist = {(c["setup"], c["ctrl"]): c["distance_rad"] for c in summary["cells"]}
    for ctrl in ("open-loop", "pid", "slip"):
        assert dist[("3wd", ctrl)] > dist[("2wd", ctrl)], (ctrl, dist)
        assert dist[("3wd", ctrl)] > 0.8  # 3wd drives: Table 7's 3wd covered 0.80-1.30 rad on NOM
    further = next(o for o in summary["orderings"] if o["id"] == "3wd-further")
    assert (further["held"], further["total"]) == (3, 3)


def test_the_paper_facts_the_recalibration_keeps():
    ev = Evaluator(load_targets("paper")).evaluate(load_profile().doc)
    holds = {r.name: r for r in ev.results}
    for name in ("stalls 2wd+open-loop on nom", "stalls 2wd+pid on nom", "tracks 3wd+pid on nom",
                 "travels 3wd+slip on nom", "travels 1wd+open-loop on nom", "supervisor 3wd+slip on table6",
                 "surface_limit order 3wd+slip < 3wd+pid < 2wd+slip < 2wd+pid",
                 "surface_limit 3wd+pid on nom", "surface_limit 2wd+slip on nom"):
        assert holds[name].holds, (name, holds[name].value, holds[name].detail)
