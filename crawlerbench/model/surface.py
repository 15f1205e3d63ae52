"""Surface schedules: the surface scale ξ per wheel, by time or by crawler angle, batched.

A schedule is piecewise constant (scenario.py): entry k holds from its ``at`` until the next one;
before the first entry the first value holds. Rows of a batch may carry different schedules (a
sweep over surfaces is one array computation), padded to a common length with ``at = +inf``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..config.scenario import Surface
from . import kernels


@dataclass(frozen=True)
class SurfaceSchedule:
    """at (B, K) breakpoints, xi (B, K, 3) values, by_angle (B,) whether ``at`` is an angle in rad."""

    at: np.ndarray
    xi: np.ndarray
    by_angle: np.ndarray

    @property
    def batch(self) -> int:
        return self.at.shape[0]

    @staticmethod
    def from_surfaces(surfaces: Sequence[Surface]) -> SurfaceSchedule:
        """One row per surface (scenario.surface)."""
        k = max(len(s.schedule) for s in surfaces)
        at = np.full((len(surfaces), k), np.inf)
        xi = np.ones((len(surfaces), k, 3))
        for r, s in enumerate(surfaces):
            for j, p in enumerate(s.schedule):
                at[r, j] = p.at
                xi[r, j] = p.xi if isinstance(p.xi, tuple) else (p.xi, p.xi, p.xi)
            xi[r, len(s.schedule):] = xi[r, len(s.schedule) - 1]
        by_angle = np.array([s.by == "angle" for s in surfaces])
        return SurfaceSchedule(at=at, xi=xi, by_angle=by_angle)

    @staticmethod
    def constant(xi: np.ndarray | float, batch: int = 1) -> SurfaceSchedule:
        """A constant ξ per row: scalar, (B,) or (B, 3)."""
        v = np.broadcast_to(np.asarray(xi, dtype=float).reshape(-1, 1) if np.ndim(xi) == 1 else xi, (batch, 3))
        return SurfaceSchedule(at=np.zeros((batch, 1)), xi=np.array(v, dtype=float)[:, None, :],
                               by_angle=np.zeros(batch, dtype=bool))

    def broadcast(self, batch: int) -> SurfaceSchedule:
        if self.batch == batch:
            return self
        if self.batch != 1:
            raise ValueError(f"a schedule of {self.batch} rows cannot serve a batch of {batch}")
        return SurfaceSchedule(np.repeat(self.at, batch, 0), np.repeat(self.xi, batch, 0),
                               np.repeat(self.by_angle, batch, 0))

    def evaluate(self, t_s: float, theta_rad: np.ndarray) -> np.ndarray:
        """ξ (B, 3) at time t_s and crawler angles theta_rad (B,) (kernels.surface_xi)."""
        out = np.empty((self.batch, 3))
        theta = np.ascontiguousarray(np.broadcast_to(np.asarray(theta_rad, dtype=float), (self.batch,)))
        kernels.surface_xi(self._at, self._xi, self._by_angle, float(t_s), theta, out)
        return out

    def __post_init__(self) -> None:
        # contiguous float / bool copies for the kernel (the dataclass is frozen: set once here)
        object.__setattr__(self, "_at", np.ascontiguousarray(self.at, dtype=float))
        object.__setattr__(self, "_xi", np.ascontiguousarray(self.xi, dtype=float))
        object.__setattr__(self, "_by_angle", np.ascontiguousarray(self.by_angle, dtype=np.bool_))
