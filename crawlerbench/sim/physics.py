"""The physics behind the simulated devices: the shared crawler model, surface schedule and sensor noise.

One code path with ``crawlerbench sim`` (trial/simulate.py): the same ``CrawlerPlant`` from
``plant_params(profile, setup, scenario)``, the scenario's ``SurfaceSchedule`` evaluated at the start
of each step (scenario time, crawler angle), the imposed traction schedule where the scenario has one,
and the Table 1 IMU noise from a seeded ``SensorModel``.
"""

from __future__ import annotations

import numpy as np

from ..config import Profile, Scenario
from ..config.scenario import held_value
from ..model.params import plant_params
from ..model.plant import CrawlerPlant, PlantOutput
from ..model.sensors import SensorModel, SensorSpec
from ..model.surface import SurfaceSchedule


class ModelPhysics:
    """A batch-of-one CrawlerPlant with the scenario's surface; wheel torques in Nm at the wheel shaft."""

    def __init__(self, profile: Profile, setup: str, scenario: Scenario, seed: int = 0, noise: bool = True):
        self.params = plant_params(profile, setup, scenario)
        self.plant = CrawlerPlant(self.params, batch=1, theta0_rad=scenario.start_angle_rad)
        self.schedule = SurfaceSchedule.from_surfaces([scenario.surface])
        spec = SensorSpec.from_profile(profile.sensors)
        self.sensors = SensorModel(spec if noise else spec.noiseless(), batch=1, seed=seed)
        self.traction_points = (
            [(p.at_s, p.force_n) for p in scenario.traction_schedule] if scenario.traction_schedule else None
        )
        self.last: PlantOutput | None = None
        self._torque_nm = np.zeros((1, 3))
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the model's kernels now, before the plant joins a bus:
        a first compile takes seconds, which inside the first SYNC would stall the bring-up."""
        spare = CrawlerPlant(self.params, batch=1, theta0_rad=self.plant.state.theta_rad)
        xi = self.schedule.evaluate(0.0, spare.state.theta_rad)
        spare.step(self._torque_nm, 1e-3, xi, traction_override_n=self._traction_override(0.0))

    @property
    def theta_rad(self) -> float:
        return float(self.plant.state.theta_rad[0])

    @property
    def theta_dot_rad_s(self) -> float:
        return float(self.plant.state.theta_dot_rad_s[0])

    @property
    def omega_rad_s(self) -> np.ndarray:
        return self.plant.state.omega_rad_s[0]

    @property
    def wheel_angle_rad(self) -> np.ndarray:
        return self.plant.state.wheel_angle_rad[0]

    def _traction_override(self, t_s: float) -> np.ndarray | None:
        if self.traction_points is None:
            return None
        return np.full((1, 3), held_value(self.traction_points, t_s))

    def step(self, torque_nm: np.ndarray, dt_s: float, scenario_t_s: float) -> None:
        """Hold ``torque_nm`` (3,) for ``dt_s``; ξ from the schedule at the step's start, as simulate.py does."""
        self._torque_nm = np.asarray(torque_nm, dtype=float).reshape(1, 3)
        xi = self.schedule.evaluate(scenario_t_s, self.plant.state.theta_rad)
        override = self._traction_override(scenario_t_s)
        self.last = self.plant.step(self._torque_nm, dt_s, xi, traction_override_n=override)

    def imu_rate(self, t_s: float) -> float:
        """One IMU sample of the crawler rate at ``t_s`` (IMU clock) with the profile's noise."""
        s = self.plant.state
        reading = self.sensors.measure(t_s, s.theta_rad, s.theta_dot_rad_s, s.omega_rad_s, s.wheel_angle_rad,
                                       self._torque_nm)
        return float(reading.crawler_rate_rad_s[0])
