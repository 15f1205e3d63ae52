"""Model-only closed loop: plant + sensors + controller in-process, no CAN, no clock.

One cycle at t_k = k/rate: sample the sensors, run the controller, record, then hold its torques
over 1/rate on the plant. Batched: B crawlers run as one array computation, each row with its own
ξ multiplier and (optionally) its own surface schedule, which is how sweeps are done.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..config import Profile, Scenario
from ..config.scenario import Surface, held_value
from ..control.base import Controller, Measurement, driven_mask
from ..model.params import PlantParams, plant_params
from ..model.plant import CrawlerPlant
from ..model.sensors import SensorModel, SensorSpec
from ..model.surface import SurfaceSchedule
from ..model.traction import smooth_slip


@dataclass
class SimResult:
    """Per-cycle signals, time first: scalars (n, B), per wheel (n, B, 3); ``t_s`` and reference (n,).

    *_true are the plant's states; *_meas what the controller saw. slip is Eq. 12 (true), smooth_slip
    Eqs. 15-16 from the true speeds. theta_end_rad (B,) is the angle after the last cycle.
    """

    t_s: np.ndarray
    reference_rad_s: np.ndarray
    crawler_angle_rad: np.ndarray
    crawler_rate_rad_s: np.ndarray
    crawler_angle_meas_rad: np.ndarray
    crawler_rate_meas_rad_s: np.ndarray
    wheel_speed_rad_s: np.ndarray
    wheel_speed_meas_rad_s: np.ndarray
    slip: np.ndarray
    smooth_slip: np.ndarray
    torque_cmd_nm: np.ndarray
    torque_meas_nm: np.ndarray
    supervisor_on: np.ndarray
    fault: np.ndarray
    normal_force_n: np.ndarray
    traction_n: np.ndarray
    xi: np.ndarray
    theta_end_rad: np.ndarray
    driven: np.ndarray
    dt_s: float
    meta: dict[str, object] = field(default_factory=dict)

    @property
    def batch(self) -> int:
        return int(self.crawler_angle_rad.shape[1])

    def row(self, i: int) -> SimResult:
        """One crawler of the batch as a B = 1 result."""
        def pick(a: np.ndarray) -> np.ndarray:
            return a[:, i : i + 1]
        return SimResult(
            self.t_s, self.reference_rad_s, *(pick(getattr(self, n)) for n in _BATCHED),
            theta_end_rad=self.theta_end_rad[i : i + 1], driven=self.driven, dt_s=self.dt_s, meta=dict(self.meta),
        )


_BATCHED = (
    "crawler_angle_rad", "crawler_rate_rad_s", "crawler_angle_meas_rad", "crawler_rate_meas_rad_s",
    "wheel_speed_rad_s", "wheel_speed_meas_rad_s", "slip", "smooth_slip", "torque_cmd_nm", "torque_meas_nm",
    "supervisor_on", "fault", "normal_force_n", "traction_n", "xi",
)


def simulate(
    profile: Profile,
    setup: str,
    scenario: Scenario,
    controller: Controller,
    rate_hz: float | None = None,
    duration_s: float | None = None,
    seed: int = 0,
    batch: int = 1,
    xi_scale: float | Sequence[float] | np.ndarray | None = None,
    surfaces: Sequence[Surface] | None = None,
    noise: bool = True,
    params: PlantParams | None = None,
) -> SimResult:
    """Run ``controller`` on the model for ``duration_s`` (default: the scenario's) at ``rate_hz``
    (default: the profile's controller rate).

    xi_scale: a multiplier on ξ, scalar or one per row (B,). surfaces: one Surface per row replacing
    the scenario's schedule. noise=False turns the Table 1 noise off. params: override the plant
    parameters (default ``plant_params(profile, setup, scenario)``).
    """
    rate, duration = _rate_and_duration(profile, scenario, rate_hz, duration_s)
    p = params or plant_params(profile, setup, scenario)
    if surfaces is not None:
        batch = max(batch, len(surfaces))
    batch, scale = _xi_scales(xi_scale, batch)
    schedule = SurfaceSchedule.from_surfaces(list(surfaces) if surfaces is not None else [scenario.surface])
    spec = SensorSpec.from_profile(profile.sensors)
    sensors = SensorModel(spec if noise else spec.noiseless(), batch=batch, seed=seed)
    plant = CrawlerPlant(p, batch=batch, theta0_rad=scenario.start_angle_rad)
    controller.reset(batch)
    traction_pts = [(q.at_s, q.force_n) for q in scenario.traction_schedule] if scenario.traction_schedule else None
    dt = 1.0 / rate
    n = round(duration * rate)
    t = np.arange(n) * dt
    out, sup, fault = _closed_loop(plant, sensors, controller, schedule.broadcast(batch), scale, traction_pts, t, dt)
    # slip of cycle k comes from the step that ended at t_k (0 at rest); the smooth slip, vectorised
    out["smooth_slip"] = smooth_slip(p.wheel_radius_m * out["wheel_speed_rad_s"],
                                     p.contact_radius_m * out["crawler_rate_rad_s"][..., None],
                                     profile.controllers.slip.a.value, p.slip_speed_floor_m_s)
    return SimResult(
        t_s=t,
        reference_rad_s=np.full(n, scenario.reference_rad_s),
        supervisor_on=sup,
        fault=fault,
        theta_end_rad=plant.state.theta_rad.copy(),
        driven=driven_mask(profile.setup(setup).driven),
        dt_s=dt,
        meta={"setup": setup, "scenario": scenario.name, "seed": seed, "rate_hz": rate, "duration_s": duration,
              "controller": getattr(controller, "name", type(controller).__name__)},
        **out,
    )


def _rate_and_duration(profile: Profile, scenario: Scenario, rate_hz: float | None,
                       duration_s: float | None) -> tuple[float, float]:
    """The loop rate (default the profile's) and the length (default the scenario's), both finite and > 0."""
    rate = float(rate_hz if rate_hz is not None else profile.controllers.rate_hz.value)
    duration = float(duration_s if duration_s is not None else scenario.duration_s)
    if not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    if not (duration > 0 and np.isfinite(duration)):
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    return rate, duration


def _xi_scales(xi_scale: float | Sequence[float] | np.ndarray | None, batch: int) -> tuple[int, np.ndarray]:
    """The batch size and one ξ multiplier per row (a scalar applies to every row)."""
    scale = np.ones(batch) if xi_scale is None else np.asarray(xi_scale, dtype=float).reshape(-1)
    if scale.size not in (1, batch) and batch != 1:
        raise ValueError(f"xi_scale has {scale.size} values for a batch of {batch}")
    batch = max(batch, scale.size)
    return batch, np.broadcast_to(scale, (batch,))


def _closed_loop(
    plant: CrawlerPlant, sensors: SensorModel, controller: Controller, schedule: SurfaceSchedule, scale: np.ndarray,
    traction_pts: list[tuple[float, float]] | None, t: np.ndarray, dt: float,
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """The cycles of ``simulate``: sample, control, record, hold the torques over dt on the plant."""
    n, batch = t.shape[0], plant.batch
    out = {k: np.zeros((n, batch)) for k in _SCALARS}
    out.update({k: np.zeros((n, batch, 3)) for k in _PER_WHEEL})
    sup, fault = np.zeros((n, batch, 3), dtype=bool), np.zeros((n, batch), dtype=bool)
    rec_angle, rec_rate, rec_angle_m, rec_rate_m = (out[k] for k in _SCALARS)
    rec_w, rec_w_m, rec_slip, _, rec_cmd, rec_tq_m, rec_normal, rec_traction, rec_xi = (out[k] for k in _PER_WHEEL)
    applied = np.zeros((batch, 3))
    s = plant.state
    normal, traction = plant.normal_forces(s.theta_rad), np.zeros((batch, 3))
    scale_col = scale[:, None]
    for k in range(n):
        tk = float(t[k])
        s = plant.state
        m = sensors.measure(tk, s.theta_rad, s.theta_dot_rad_s, s.omega_rad_s, s.wheel_angle_rad, applied)
        ctrl = controller.update(
            Measurement(tk, m.crawler_rate_rad_s, m.crawler_angle_rad, m.wheel_speed_rad_s, m.torque_nm), dt
        )
        xi = schedule.evaluate(tk, s.theta_rad) * scale_col
        rec_angle[k], rec_rate[k], rec_w[k] = s.theta_rad, s.theta_dot_rad_s, s.omega_rad_s
        rec_angle_m[k], rec_rate_m[k], rec_w_m[k] = m.crawler_angle_rad, m.crawler_rate_rad_s, m.wheel_speed_rad_s
        rec_cmd[k], rec_tq_m[k], rec_normal[k], rec_traction[k], rec_xi[k] = (
            ctrl.torque_nm, m.torque_nm, normal, traction, xi)
        sup[k], fault[k] = ctrl.supervisor_on, ctrl.fault
        override = None if traction_pts is None else np.full((batch, 3), held_value(traction_pts, tk))
        res = plant.step(ctrl.torque_nm, dt, xi, traction_override_n=override)
        applied = res.torque_nm
        normal, traction = res.normal_force_n, res.traction_n
        if k + 1 < n:
            rec_slip[k + 1] = res.slip  # slip of cycle k comes from the step that ended at t_k (0 at rest)
    return out, sup, fault


_SCALARS = ("crawler_angle_rad", "crawler_rate_rad_s", "crawler_angle_meas_rad", "crawler_rate_meas_rad_s")
_PER_WHEEL = ("wheel_speed_rad_s", "wheel_speed_meas_rad_s", "slip", "smooth_slip", "torque_cmd_nm", "torque_meas_nm",
              "normal_force_n", "traction_n", "xi")
