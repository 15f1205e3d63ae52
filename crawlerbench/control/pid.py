"""The nominal controller: a parallel PID with filtered derivative on the crawler rate error (Table 4).

Continuous form (the paper's, MATLAB's parallel PID):

    u = Kp·e + Ki·∫e dt + Kd · N·s/(s + N) · e,      e = ω_ref − θ̇c

Discretisation is backward Euler for both the integrator and the derivative filter. The filter
N·s/(s + N) then has its discrete pole at 1/(1 + N·dt), inside the unit circle for every dt > 0
(forward Euler puts it at 1 − N·dt = −10.1 at 50 Hz with N = 552.8: unstable). The pole is real and
positive, so the filter never rings either (Tustin's pole (1 − N·dt/2)/(1 + N·dt/2) is −0.69 at 50 Hz).

Anti-windup is back-calculation against the torque limit: while the output saturates, the
integrator is pulled towards the value that makes the unsaturated output equal the limit, with
tracking time constant ``tracking_time_s``. After a long saturation the integrator therefore sits
at the edge of the limit, and the output leaves the limit as soon as the error reverses.

Batched: every state has a leading batch axis B (one row per simulated crawler).
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .base import ControlOutput, Measurement, TorqueLimiter

DISCRETISATIONS: tuple[str, ...] = ("backward", "forward", "tustin")


def derivative_filter_pole(n_rad_s: float, dt_s: float, method: str = "backward") -> float:
    """Discrete pole of the derivative filter N·s/(s + N) at sample time ``dt_s``.

    Stable iff |pole| < 1. ``backward`` is what :class:`Pid` uses; the others are there to show why.
    """
    x = n_rad_s * dt_s
    if method == "backward":
        return 1.0 / (1.0 + x)
    if method == "forward":
        return 1.0 - x
    if method == "tustin":
        return (1.0 - x / 2.0) / (1.0 + x / 2.0)
    raise ValueError(f"unknown discretisation {method!r}: expected one of {', '.join(DISCRETISATIONS)}")


class Pid:
    """Batched discrete parallel PID with derivative filter and back-calculation anti-windup.

    Gains are in wheel-shaft Nm per (rad/s) of crawler-rate error: the output is the torque every
    driven wheel gets. ``limit_nm`` is the setup's torque limit (the same as the limiter's).
    """

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        n_rad_s: float,
        limit_nm: float,
        tracking_time_s: float = 0.05,
    ):
        if not n_rad_s > 0:
            raise ValueError(f"derivative filter N must be > 0 rad/s, got {n_rad_s!r}")
        if not limit_nm > 0:
            raise ValueError(f"torque limit must be > 0 Nm, got {limit_nm!r}")
        if not tracking_time_s > 0:
            raise ValueError(f"anti-windup tracking time must be > 0 s, got {tracking_time_s!r}")
        self.kp = float(kp)
        self.ki = float(ki)
        self.kd = float(kd)
        self.n_rad_s = float(n_rad_s)
        self.limit_nm = float(limit_nm)
        self.tracking_time_s = float(tracking_time_s)
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        self.state = np.zeros((batch, 4))  # integral, derivative, previous error, started (control/kernels.py)

    @property
    def integral_nm(self) -> np.ndarray:
        return self.state[:, 0]

    @property
    def derivative_nm(self) -> np.ndarray:
        return self.state[:, 1]

    @property
    def prev_error(self) -> np.ndarray:
        return self.state[:, 2]

    @property
    def started(self) -> np.ndarray:
        return self.state[:, 3] > 0.5

    def vector(self) -> np.ndarray:
        """Gains, filter, limit and tracking time in control/kernels.py's order."""
        return np.array([self.kp, self.ki, self.kd, self.n_rad_s, self.limit_nm, self.tracking_time_s])

    def update(self, error_rad_s: np.ndarray, dt_s: float) -> np.ndarray:
        """One sample: error (B,) in rad/s -> unsaturated torque (B,) in Nm (kernels.pid_row).

        Rows whose error is not finite get a NaN output (the limiter turns it into zero torque and
        a fault) and keep their state untouched, so one bad sample does not poison the integrator.
        The first sample has no previous error: no derivative kick from the initial step.
        """
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        e = np.ascontiguousarray(np.asarray(error_rad_s, dtype=float).reshape(-1))
        out = np.empty_like(e)
        kernels.pid_batch(self.vector(), self.state, e, float(dt_s), out)
        return out


class PidController:
    """The nominal controller alone: the PID torque on every driven wheel, through the limiter."""

    name = "pid"

    def __init__(self, pid: Pid, limiter: TorqueLimiter, reference_rad_s: float):
        self.pid = pid
        self.limiter = limiter
        self.reference_rad_s = float(reference_rad_s)

    def reset(self, batch: int = 1) -> None:
        self.pid.reset(batch)

    def update(self, m: Measurement, dt_s: float) -> ControlOutput:
        rate = np.ascontiguousarray(m.crawler_rate_rad_s, dtype=float).reshape(-1)
        b = rate.shape[0]
        if self.pid.state.shape[0] != b:
            self.pid.reset(b)
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        raw, torque, fault = np.empty((b, 3)), np.empty((b, 3)), np.empty(b, dtype=bool)
        kernels.pid_controller_batch(self.pid.vector(), self.limiter.limit_nm, self.limiter.drive_vector,
                                     self.pid.state, rate, self.reference_rad_s, float(dt_s), raw, torque, fault)
        return ControlOutput(
            torque_nm=torque,
            slip=np.full((b, 3), np.nan),
            supervisor_on=np.zeros((b, 3), dtype=bool),
            fault=fault,
        )
