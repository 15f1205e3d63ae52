"""Generated hostile profiles and scenarios (Hypothesis): the built-in profile and every built-in
scenario, mutated one field at a time, are either refused by ``crawlerbench check`` (exit 2, one line
per problem in the ``FILE: field: expected ..., found ...`` shape, no traceback) or accepted; a bounded
sample of the accepted ones then runs to a record on the lock-step simulated plant, and the simulated
drives themselves end with zero torque and switched off. Never a traceback.

Reproducible: ``derandomize=True`` (the same cases on every machine, no example database). The figures
(cases tried, refused, accepted, run) go to ``fuzz-figures.json`` in the test's tmp dir and are printed
as one summary line; docs/validation.md quotes them.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from crawlerbench.cli.app import app
from crawlerbench.config import builtin_names, resolve
from crawlerbench.sim.cia402 import State
from crawlerbench.trial.runner import RunOptions, run_trial

MAX_EXAMPLES = 600  # mutations checked (each a check in-process: a few ms)
MAX_RUNS = 6  # accepted mutants run on the simulated plant (each ~1-3 s)
LINE = re.compile(r"^error: .+?: .+: expected .+, found .+$")
OFF_STATES = {State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.QUICK_STOP_ACTIVE,
              State.FAULT, State.NOT_READY}

FILES: dict[str, Path] = {"profile:lab-crawler": Path(resolve("lab-crawler", "profiles"))}
FILES.update({f"scenario:{n}": Path(resolve(n, "scenarios")) for n in builtin_names("scenarios")})
DATA: dict[str, Any] = {k: yaml.safe_load(p.read_text()) for k, p in FILES.items()}

# node IDs and COB-IDs of the built-in set-up: a leaf set to one of these collides with another node
NODE_IDS = [1, 5, 6, 7, 120, 0, 127, 128]
COB_IDS = [0x000, 0x080, 0x185, 0x1F8, 0x605, 0x701, 0x705, 0x778, 0x7FF, 0x800]
REPLACEMENTS: list[Any] = [
    "x", "", True, False, None, [], {}, [1, 2], {"value": 1},  # wrong types, empty
    math.nan, math.inf, -math.inf,  # non-finite
    1e300, -1e300, 10**20, 2**31, 65536,  # huge
    -1, -0.5, -1e-9, 0, 0.0, 1, 0.4,  # negative, zero, tiny
    *NODE_IDS, *COB_IDS,  # collisions
]
SCALES = [10.0, 0.1, 2.0, 0.5, -1.0]  # near-realistic values, to explore the accepted region too


def leaves(node: Any, path: tuple = ()) -> list[tuple]:
    """Every path to a scalar, and to every list and mapping (replaced whole, or emptied)."""
    out: list[tuple] = [path] if path else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += leaves(v, (*path, i))
    return out


PATHS = {k: leaves(d) for k, d in DATA.items()}


def get(node: Any, path: tuple) -> Any:
    for p in path:
        node = node[p]
    return node


def mutate(data: Any, path: tuple, value: Any) -> Any:
    copy = json.loads(json.dumps(data))  # plain data, no NaN in the originals
    get(copy, path[:-1])[path[-1]] = value
    return copy


def replacement(data: Any, path: tuple, choice: int) -> Any:
    old = get(data, path)
    if choice < len(REPLACEMENTS):
        return REPLACEMENTS[choice]
    scale = SCALES[(choice - len(REPLACEMENTS)) % len(SCALES)]
    if isinstance(old, bool) or not isinstance(old, int | float):
        return REPLACEMENTS[choice % len(REPLACEMENTS)]
    return type(old)(old * scale) if isinstance(old, float) else int(old * scale) + (1 if scale > 1 else 0)


class Figures:
    def __init__(self) -> None:
        self.tried = 0
        self.refused = 0
        self.accepted: list[tuple[str, tuple, Any, Path]] = []
        self.by_file: Counter[str] = Counter()
        self.refusal_lines: Counter[int] = Counter()


def check_one(runner: CliRunner, path: Path) -> tuple[int, str]:
    result = runner.invoke(app, ["check", str(path)], catch_exceptions=False)
    return result.exit_code, result.stderr


def assert_refusal_shape(code: int, err: str, where: str) -> int:
    assert code == 2, (where, code, err)
    lines = err.strip().splitlines()
    assert lines, where
    bad = [x for x in lines if not LINE.match(x)]
    assert not bad, (where, bad)
    assert "Traceback" not in err
    return len(lines)


def run_accepted(kind_file: str, path: Path, out: Path) -> None:
    """One accepted mutant to a record on the lock-step simulated plant; the drives end off."""
    plants: list = []
    kind, name = kind_file.split(":")
    opts = RunOptions(
        setup="3wd", ctrl="pid", scenario=str(path) if kind == "scenario" else "nom",
        profile=str(path) if kind == "profile" else None, plant="sim", fast=True, duration_s=1.0, out=out,
        no_input=True, realtime=False, plots=False, sim_record=True, on_plant=plants.append, say=lambda _s: None,
    )
    result = run_trial(opts)
    assert (result.out_dir / "record.json").is_file()
    rec = json.loads((result.out_dir / "record.json").read_text())
    assert rec["verdict"] in ("pass", "fail", "aborted"), rec["verdict"]
    assert all(rec["safe_stop"]["confirmed"].values()), rec["safe_stop"]
    for node, drive in plants[0].drives.items():
        assert drive.applied_torque_nm == 0.0, f"{name}: node {node} ended with torque applied"
        assert drive.cia.state in OFF_STATES, f"{name}: node {node} ended in {drive.cia.state}"


@pytest.mark.timeout(600)
def test_mutated_builtins_are_refused_in_one_line_each_or_run_to_a_safe_stop(tmp_path):
    runner = CliRunner()
    figures = Figures()
    work = tmp_path / "cases"
    work.mkdir()

    @settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.sampled_from(sorted(FILES)), st.integers(0, 10**6),
           st.integers(0, len(REPLACEMENTS) + len(SCALES) - 1))
    def one(kind_file: str, which: int, choice: int) -> None:
        data = DATA[kind_file]
        path_in_doc = PATHS[kind_file][which % len(PATHS[kind_file])]
        value = replacement(data, path_in_doc, choice)
        text = yaml.safe_dump(mutate(data, path_in_doc, value), sort_keys=False, allow_unicode=True)
        case = work / f"case-{figures.tried}.yaml"
        case.write_text(text, encoding="utf-8")
        figures.tried += 1
        figures.by_file[kind_file] += 1
        code, err = check_one(runner, case)
        where = f"{kind_file} {'.'.join(map(str, path_in_doc))} = {value!r}"
        if code == 0:
            figures.accepted.append((kind_file, path_in_doc, value, case))
            return
        figures.refused += 1
        figures.refusal_lines[assert_refusal_shape(code, err, where)] += 1

    one()
    # a bounded, spread sample of the accepted mutants runs on the simulated plant
    picked: list[tuple[str, tuple, Any, Path]] = []
    seen: set[str] = set()
    for entry in figures.accepted:
        if entry[0] not in seen or len(picked) < MAX_RUNS // 2:
            picked.append(entry)
            seen.add(entry[0])
        if len(picked) >= MAX_RUNS:
            break
    for i, (kind_file, _path_in_doc, _value, case) in enumerate(picked):
        run_accepted(kind_file, case, tmp_path / f"run-{i}")
    summary = {
        "cases_tried": figures.tried, "refused": figures.refused, "accepted": len(figures.accepted),
        "accepted_run_on_sim": len(picked), "cases_per_file": dict(figures.by_file),
        "lines_per_refusal": {str(k): v for k, v in sorted(figures.refusal_lines.items())},
        "max_examples": MAX_EXAMPLES, "derandomize": True,
    }
    (tmp_path / "fuzz-figures.json").write_text(json.dumps(summary, indent=2))
    print(f"\nconfig fuzz: {figures.tried} mutants tried, {figures.refused} refused by check (one line per problem), "
          f"{len(figures.accepted)} accepted, {len(picked)} of those run to a safe stop on the simulated plant "
          f"({tmp_path / 'fuzz-figures.json'})")
    assert figures.tried == MAX_EXAMPLES or figures.tried > MAX_EXAMPLES // 2
    assert figures.refused > 0 and figures.accepted, summary  # both sides of the boundary were explored


@pytest.mark.timeout(300)
def test_node_and_cob_id_collisions_are_always_refused(tmp_path):
    """Every node-ID leaf set to another node's ID, and the IMU's COB-ID set to any other node's
    predefined ID: all refused, one line each, naming the field."""
    runner = CliRunner()
    data = DATA["profile:lab-crawler"]
    node_paths = [("drivetrains", i, "node_id", "value") for i in range(3)]
    node_paths += [("can", "imu_node_id", "value"), ("can", "master_node_id", "value")]
    ids = [get(data, p) for p in node_paths]
    cases = [(p, other) for p in node_paths for other in ids if other != get(data, p)]
    for node in ids:
        if node != 120:  # the IMU's own TPDOs are allowed for its frames
            cases += [(("can", "imu", "can_id"), base + node)
                      for base in (0x080, 0x180, 0x200, 0x280, 0x300, 0x580, 0x600, 0x700)]
    cases += [(("can", "imu", "can_id"), c) for c in (0x000, 0x080, 0x100, 0x7E4, 0x800, 0x5F8, 0x678, 0x778)]
    for i, (p, value) in enumerate(cases):
        case = tmp_path / f"c{i}.yaml"
        case.write_text(yaml.safe_dump(mutate(data, p, value), sort_keys=False))
        code, err = check_one(runner, case)
        assert_refusal_shape(code, err, f"{p} = {value}")
        # a collision is named on the mutated field, or on the node it now collides with
        assert ".".join(map(str, p)) in err or f"has node {value})" in err, err
