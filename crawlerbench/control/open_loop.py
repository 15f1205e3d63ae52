"""Open loop / constant torque (CT): the paper's baseline, a fixed torque on every driven wheel."""

from __future__ import annotations

import numpy as np

from ..config.scenario import held_value
from .base import ControlOutput, Measurement, TorqueLimiter


class OpenLoop:
    """Constant torque per driven wheel, optionally following a torque schedule over time.

    ``schedule`` is a list of (at_s, torque_nm) pairs, piecewise constant (the step-validation
    scenario uses it); without one the torque is ``torque_nm`` throughout.
    """

    name = "open-loop"

    def __init__(
        self,
        torque_nm: float,
        limiter: TorqueLimiter,
        schedule: list[tuple[float, float]] | None = None,
    ):
        self.torque_nm = float(torque_nm)
        self.limiter = limiter
        self.schedule = sorted(schedule) if schedule else None
        self.batch = 1

    def reset(self, batch: int = 1) -> None:
        self.batch = batch

    def torque_at(self, t_s: float) -> float:
        return held_value(self.schedule, t_s) if self.schedule else self.torque_nm

    def update(self, m: Measurement, dt_s: float) -> ControlOutput:
        b = np.shape(m.crawler_rate_rad_s)[0]
        raw = np.full((b, 3), self.torque_at(m.t_s))
        torque, fault = self.limiter.apply(raw)
        return ControlOutput(
            torque_nm=torque,
            slip=np.full((b, 3), np.nan),
            supervisor_on=np.zeros((b, 3), dtype=bool),
            fault=fault,
        )
