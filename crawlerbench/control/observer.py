"""Disturbance observer of one wheel's traction (paper Eqs. 17, 22-23; Fig. 13).

The wheel obeys J_w·ω̇ = τ − R_w·F_t − b·ω with the true traction F_t = F_n + φ (Eq. 17), F_n the
nominal magic-formula force at the estimated normal force. The torque mismatch of the wheel equation,

    τ_d = τ − b·ω − R_w·F_n − J_w·ω̇  (= R_w·φ),

is low-pass filtered by Q(s) = 1/(T·s + 1). To avoid differentiating the encoder speed, J_w·s·Q(s)·ω
is written as J_w·(ω − Q·ω)/T, so only filtered signals appear:

    τ̂_d = Q[τ − b·ω − R_w·F_n + (J_w/T)·ω] − (J_w/T)·ω,      F̂_t = Q[F_n] + τ̂_d / R_w

The paper's Eq. 23 adds the *unfiltered* F_n back (F̂_t = F_n + τ̂_d/R_w). That is the same for a
constant disturbance, but F_n is the magic formula at the *measured* slip, and at 2.7 cm/s the 43 Hz
IMU's noise and lag make that slip jump by several hundredths each sample: on wheel 3 (B = 968)
F_n then jumps by kilonewtons, and so would F̂_t. Filtering F_n with the same Q makes F̂_t =
Q[(τ − b·ω − J_w·ω̇)/R_w], the filtered wheel equation, which does not depend on the slip reading.

Q is discretised by backward Euler (α = dt/(T + dt)): its steady lag behind a ramp is exactly T, so
(ω − Q·ω)/T is exact for a wheel accelerating at a constant rate and the estimate has no bias while
the wheel spins up (the ZOH-exact α = 1 − exp(−dt/T) under-estimates J_w·ω̇ by 30 % at 50 Hz). The
estimate is a first-order lag of the true traction with no overshoot; at 50 Hz with T = 0.03 s it is
within 5 % of a step after 6 samples (0.12 s).

Forces are in the crawler's frame (positive pushes the crawler forward), arrays are (B, 3).
"""

from __future__ import annotations

import numpy as np

from . import kernels


class DisturbanceObserver:
    """Batched per-wheel traction estimate from torque, wheel speed and the nominal traction."""

    def __init__(
        self,
        time_constant_s: float,
        wheel_inertia_kgm2: float,
        wheel_radius_m: float,
        wheel_viscous_nms_per_rad: float = 0.0,
    ):
        if not time_constant_s > 0:
            raise ValueError(f"observer time constant must be > 0 s, got {time_constant_s!r}")
        if not (wheel_inertia_kgm2 > 0 and wheel_radius_m > 0):
            raise ValueError("wheel inertia and radius must be > 0")
        self.time_constant_s = float(time_constant_s)
        self.wheel_inertia_kgm2 = float(wheel_inertia_kgm2)
        self.wheel_radius_m = float(wheel_radius_m)
        self.wheel_viscous_nms_per_rad = float(wheel_viscous_nms_per_rad)
        self.reset(1)

    def reset(self, batch: int = 1) -> None:
        # filtered torque, filtered nominal force, disturbance, traction estimate (control/kernels.py)
        self.state = np.zeros((4, batch, 3))
        self.started = np.zeros((batch, 3), dtype=bool)

    @property
    def filtered_nm(self) -> np.ndarray:
        return self.state[0]

    @property
    def nominal_filtered_n(self) -> np.ndarray:
        return self.state[1]

    @property
    def disturbance_nm(self) -> np.ndarray:
        return self.state[2]

    @property
    def traction_n(self) -> np.ndarray:
        return self.state[3]

    def vector(self) -> np.ndarray:
        return np.array([self.time_constant_s, self.wheel_inertia_kgm2, self.wheel_radius_m,
                         self.wheel_viscous_nms_per_rad])

    def update(
        self,
        torque_nm: np.ndarray,
        wheel_speed_rad_s: np.ndarray,
        nominal_force_n: np.ndarray,
        dt_s: float,
    ) -> np.ndarray:
        """One sample -> estimated traction F̂_t (B, 3) in N (kernels.observer_elem).

        The estimate starts from "no disturbance" (F̂_t = F_n at the first sample): the nominal model
        is trusted until the wheel's motion says otherwise. Non-finite inputs leave that wheel's
        state (and estimate) unchanged.
        """
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        b = self.state.shape[1]
        tau, w, fn = (np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (b, 3)))
                      for x in (torque_nm, wheel_speed_rad_s, nominal_force_n))
        out = np.empty((b, 3))
        kernels.observer_batch(self.vector(), self.state, self.started, tau, w, fn, float(dt_s), out)
        return out
