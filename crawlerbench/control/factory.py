"""Build the controller named on the command line from the profile, setup and scenario."""

from __future__ import annotations

from ..config import Profile, Scenario
from .base import Controller, TorqueLimiter, driven_mask
from .open_loop import OpenLoop

CONTROLLER_NAMES: tuple[str, ...] = ("open-loop", "pid", "slip")


def make_limiter(profile: Profile, setup: str) -> TorqueLimiter:
    s = profile.setup(setup)
    return TorqueLimiter(s.torque_limit_nm.value, driven_mask(s.driven))


def make_controller(
    name: str,
    profile: Profile,
    setup: str,
    scenario: Scenario,
    torque_nm: float | None = None,
) -> Controller:
    """``torque_nm`` overrides the open-loop torque of the setup (``--torque-nm``)."""
    limiter = make_limiter(profile, setup)
    if name == "open-loop":
        schedule = (
            [(p.at_s, p.torque_nm) for p in scenario.torque_schedule] if scenario.torque_schedule else None
        )
        default = profile.setup(setup).open_loop_torque_nm.value
        return OpenLoop(default if torque_nm is None else torque_nm, limiter, schedule=schedule)
    raise ValueError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLER_NAMES)}")
