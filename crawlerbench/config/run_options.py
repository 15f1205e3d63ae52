"""Rules that span a profile, a scenario, a setup and the command line's options.

``check_run`` is what ``run``/``trial`` (trial/runner.py) and ``sim`` apply before anything starts, and
``crawlerbench check`` applies the same ``pair_problems`` to the files it is given, so check refuses
what run would. Options go through the schema itself: ``--rate`` is validated as the profile's
``controllers.rate_hz`` (so the heartbeat and 0x60C2 rules see it) and ``--duration`` as the scenario's
``duration_s``; a refusal names the option: ``--rate: expected ..., found ...``.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import BaseModel, ValidationError

from .common import Shown, Sourced
from .errors import ConfigError
from .loader import Loaded
from .messages import describe, format_validation_error
from .profile import Profile
from .scenario import Scenario

_MARK = "\x00"


def _revalidate(doc: BaseModel, model: type[BaseModel], path: tuple[str, ...], value: Any, option: str,
                file: str) -> list[str]:
    """``doc`` with the field at ``path`` set to the option's value, through the schema again."""
    data = doc.model_dump()
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    try:
        model.model_validate(data)
    except ValidationError as exc:
        field = ".".join(path)
        lines = []
        for line in format_validation_error(_MARK, exc):
            rest = line[len(_MARK) + 2:]
            if rest.startswith(field + ": "):
                lines.append(f"{option}: {rest[len(field) + 2:]}")
            else:
                lines.append(f"{file} (with {option} {describe(value)}): {rest}")
        return lines
    return []


def _torque_limit(profile: Profile, setup: str | None) -> tuple[float, str]:
    if setup is not None:
        return profile.setup(setup).torque_limit_nm.value, f"the {setup} torque limit of profile {profile.name}"
    name, s = max(profile.setups.items(), key=lambda kv: kv[1].torque_limit_nm.value)
    return s.torque_limit_nm.value, f"the largest setup torque limit of profile {profile.name} ({name})"


def pair_problems(profile: Profile, scenario: Scenario, scenario_file: str, setup: str | None = None) -> list[str]:
    """A scenario against the profile it runs with: torques the setup can give (none clamped without a
    word), and faults on nodes that exist."""
    problems: list[str] = []
    limit, what = _torque_limit(profile, setup)
    for i, p in enumerate(scenario.torque_schedule or []):
        if abs(p.torque_nm) > limit:
            problems.append(f"{scenario_file}: torque_schedule.{i}.torque_nm: expected a torque within ±{limit:g} Nm "
                            f"({what}), found {describe(p.torque_nm)}")
    drives = [d.node_id.value for d in profile.drivetrains]
    nodes = [*drives, profile.can.imu_node_id.value]
    for i, f in enumerate(scenario.faults):
        allowed = drives if f.kind == "drive-fault" else nodes
        if f.node is not None and f.node not in allowed:
            names = ", ".join(str(n) for n in allowed)
            problems.append(f"{scenario_file}: faults.{i}.node: expected a node of profile {profile.name} "
                            f"({names}), found {describe(f.node)}")
    return problems


def check_run(prof: Loaded[Profile], scen: Loaded[Scenario], setup: str, *, rate_hz: float | None = None,
              duration_s: float | None = None, torque_nm: float | None = None) -> None:
    """Everything ``run`` needs to hold before it opens a bus; ConfigError lists every problem."""
    profile, scenario = prof.doc, scen.doc
    problems: list[str] = []
    if setup not in profile.setups:
        problems.append(f"--setup: expected one of {', '.join(profile.setups)}, found {describe(setup)}")
        setup_or_none = None
    else:
        setup_or_none = setup
    if rate_hz is not None:
        problems += _revalidate(profile, Profile, ("controllers", "rate_hz", "value"), rate_hz, "--rate", prof.path)
    if duration_s is not None:
        problems += _revalidate(scenario, Scenario, ("duration_s",), duration_s, "--duration", scen.path)
    if torque_nm is not None and setup_or_none is not None:
        limit = profile.setup(setup).torque_limit_nm.value
        if not (type(torque_nm) in (int, float) and math.isfinite(torque_nm) and abs(torque_nm) <= limit):
            problems.append(f"--torque-nm: expected a torque within ±{limit:g} Nm (the {setup} torque limit), "
                            f"found {describe(Shown(f'{torque_nm:g}') if isinstance(torque_nm, float) else torque_nm)}")
    problems += pair_problems(profile, scenario, scen.path, setup_or_none)
    if problems:
        raise ConfigError(problems)


def with_torque_limit(prof: Loaded[Profile], setup: str, limit_nm: float | None) -> Loaded[Profile]:
    """The profile with the setup's wheel torque limit *lowered* to ``--torque-limit-nm`` (a first trial
    on a new robot, a cautious test); the open-loop torque is clamped to it. Raising the limit is refused:
    only the profile, with its source, may say what the drivetrain takes."""
    if limit_nm is None or setup not in prof.doc.setups:
        return prof
    current = prof.doc.setup(setup)
    old = current.torque_limit_nm.value
    if not (type(limit_nm) in (int, float) and math.isfinite(limit_nm) and 0 < limit_nm <= old):
        shown = describe(Shown(f"{limit_nm:g}") if isinstance(limit_nm, float) else limit_nm)
        raise ConfigError([f"--torque-limit-nm: expected a wheel torque in (0, {old:g}] Nm (it can only lower the "
                           f"{setup} limit of {prof.path}), found {shown}"])
    open_loop = current.open_loop_torque_nm.value
    clamped = math.copysign(min(abs(open_loop), limit_nm), open_loop)
    reduced = current.model_copy(update={
        "torque_limit_nm": Sourced[float](value=float(limit_nm), source=(
            f"convention: --torque-limit-nm {limit_nm:g} on the command line, below the profile's {old:g} Nm "
            f"({current.torque_limit_nm.source})")),
        "open_loop_torque_nm": current.open_loop_torque_nm if clamped == open_loop else Sourced[float](
            value=clamped, source=f"convention: clamped to --torque-limit-nm {limit_nm:g} (profile: {open_loop:g} Nm)"),
    })
    doc = prof.doc.model_copy(update={"setups": {**prof.doc.setups, setup: reduced}})
    return Loaded(doc=doc, path=prof.path, sha256=prof.sha256)
