"""Build the controller named on the command line from the profile, setup and scenario."""

from __future__ import annotations

import numpy as np

from ..config import Profile, Scenario
from .base import Controller, Measurement, TorqueLimiter, driven_mask
from .open_loop import OpenLoop
from .pid import Pid, PidController
from .slip import SlipController, SlipLawParams

CONTROLLER_NAMES: tuple[str, ...] = ("open-loop", "pid", "slip")
# Below this share of the reference contact speed the slip is not estimated: the 43 Hz IMU's
# sample-and-hold lag alone reads as >10 % slip while the crawler accelerates from rest.
SPEED_FLOOR_SHARE = 0.1


def make_limiter(profile: Profile, setup: str) -> TorqueLimiter:
    s = profile.setup(setup)
    return TorqueLimiter(s.torque_limit_nm.value, driven_mask(s.driven))


def make_pid(profile: Profile, setup: str) -> Pid:
    """Table 4 gains; anti-windup against the setup's torque limit."""
    g = profile.controllers.pid
    limit = profile.setup(setup).torque_limit_nm.value
    return Pid(g.kp.value, g.ki.value, g.kd.value, g.n.value, limit_nm=limit)


def slip_law_params(profile: Profile, switching: str | None = None) -> SlipLawParams:
    """Table 5 / Eq. 14 values from the profile; ``switching`` overrides ``slip.switching``."""
    s = profile.controllers.slip
    return SlipLawParams(
        k_per_s=s.k.value,
        a=s.a.value,
        rho_nm=s.rho_r.value,
        desired_slip=s.desired_slip.value,
        observer_time_constant_s=s.observer_time_constant_s.value,
        supervisor_on=s.supervisor_on.value,
        supervisor_off=s.supervisor_off.value,
        switching=switching or s.switching,
        boundary_layer=s.boundary_layer.value,
        transfer_time_s=s.transfer_time_constant_s.value,
        rate_filter_time_s=s.rate_filter_time_s.value,
    )


def make_slip(profile: Profile, setup: str, scenario: Scenario, switching: str | None = None) -> SlipController:
    """PID + supervised sliding-mode law; the nominal model is the plant's, at the scenario's
    clamping force and member angle but at xi = 1 (the controller does not know the surface)."""
    from ..model.params import plant_params  # the model layer imports config only
    from .nominal import nominal_model

    params = plant_params(profile, setup, scenario)
    floor_m_s = SPEED_FLOOR_SHARE * abs(scenario.reference_rad_s) * params.contact_radius_m
    floor_m_s = max(floor_m_s, params.slip_speed_floor_m_s)
    return SlipController(
        make_pid(profile, setup),
        make_limiter(profile, setup),
        nominal_model(params),
        slip_law_params(profile, switching),
        scenario.reference_rad_s,
        speed_floor_m_s=floor_m_s,
    )


def make_controller(
    name: str,
    profile: Profile,
    setup: str,
    scenario: Scenario,
    torque_nm: float | None = None,
) -> Controller:
    """``torque_nm`` overrides the open-loop torque of the setup (``--torque-nm``); the controller comes
    back with its kernels compiled (see ``warm_up``) and in its reset state."""
    return warm_up(_make_controller(name, profile, setup, scenario, torque_nm))


def warm_up(ctrl: Controller) -> Controller:
    """One throwaway update, then reset: numba compiles the kernels (or loads them from its cache) now,
    before a control loop's clock or a bus runs, not in the first cycle."""
    m = Measurement(0.0, np.zeros(1), np.full(1, -1.1), np.zeros((1, 3)), np.zeros((1, 3)))
    ctrl.update(m, 0.02)
    ctrl.reset(1)
    return ctrl


def _make_controller(
    name: str, profile: Profile, setup: str, scenario: Scenario, torque_nm: float | None
) -> Controller:
    limiter = make_limiter(profile, setup)
    if name == "open-loop":
        schedule = (
            [(p.at_s, p.torque_nm) for p in scenario.torque_schedule] if scenario.torque_schedule else None
        )
        default = profile.setup(setup).open_loop_torque_nm.value
        return OpenLoop(default if torque_nm is None else torque_nm, limiter, schedule=schedule)
    if name == "pid":
        return PidController(make_pid(profile, setup), limiter, scenario.reference_rad_s)
    if name == "slip":
        return make_slip(profile, setup, scenario)
    raise ValueError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLER_NAMES)}")
