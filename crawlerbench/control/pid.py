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
        self.integral_nm = np.zeros(batch)
        self.derivative_nm = np.zeros(batch)
        self.prev_error = np.zeros(batch)
        self.started = np.zeros(batch, dtype=bool)

    def update(self, error_rad_s: np.ndarray, dt_s: float) -> np.ndarray:
        """One sample: error (B,) in rad/s -> unsaturated torque (B,) in Nm.

        Rows whose error is not finite get a NaN output (the limiter turns it into zero torque and
        a fault) and keep their state untouched, so one bad sample does not poison the integrator.
        """
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        e = np.asarray(error_rad_s, dtype=float)
        ok = np.isfinite(e)
        e0 = np.where(ok, e, 0.0)
        # The first sample has no previous error: no derivative kick from the initial step.
        prev = np.where(self.started, self.prev_error, e0)
        derivative = (self.derivative_nm + self.kd * self.n_rad_s * (e0 - prev)) / (1.0 + self.n_rad_s * dt_s)
        integral = self.integral_nm + self.ki * dt_s * e0
        u = self.kp * e0 + integral + derivative
        u_sat = np.clip(u, -self.limit_nm, self.limit_nm)
        # Back-calculation (backward Euler in the tracking loop, so stable for any dt).
        beta = dt_s / (self.tracking_time_s + dt_s)
        integral = integral + beta * (u_sat - u)
        u = self.kp * e0 + integral + derivative
        self.integral_nm = np.where(ok, integral, self.integral_nm)
        self.derivative_nm = np.where(ok, derivative, self.derivative_nm)
        self.prev_error = np.where(ok, e0, self.prev_error)
        self.started = self.started | ok
        return np.where(ok, u, np.nan)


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
        rate = np.asarray(m.crawler_rate_rad_s, dtype=float)
        b = rate.shape[0]
        if self.pid.integral_nm.shape[0] != b:
            self.pid.reset(b)
        u = self.pid.update(self.reference_rad_s - rate, dt_s)
        torque, fault = self.limiter.apply(np.repeat(u[:, None], 3, axis=1))
        return ControlOutput(
            torque_nm=torque,
            slip=np.full((b, 3), np.nan),
            supervisor_on=np.zeros((b, 3), dtype=bool),
            fault=fault,
        )
