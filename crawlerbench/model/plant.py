"""The crawler's rotational dynamics (Eqs. 7-11) with an implicit integrator, batched over B crawlers.

States per crawler: θc, θ̇c, ω_i and wheel angles. Wheel torques are held over the control period
``dt_s`` (a zero-order hold, as the EPOS4 torque loop does between SYNCs), which is split into
internal steps of at most ``params.internal_step_s``.

Why implicit: at 2.7 cm/s the slip dynamics of a wheel with a steep curve (wheel 3, B ≈ 968) have
time constants of tens of microseconds (model.md §6). Each internal step is backward Euler in the
velocities (θ̇c, ω1..3), solved by Newton's method on the 4x4 "arrow" Jacobian per crawler (each
wheel couples only to θ̇c, so the solve is a closed-form elimination, fully vectorised), with the
angle update θ ← θ + h·θ̇_new (symplectic Euler for the slow gravity pendulum, which therefore does
not drift in energy). Backward Euler is L-stable: the stiff slip modes relax to their quasi-static
value in one step instead of ringing, while the slow modes (crawler rate, PID loop, gravity)
converge at first order in h. tests/model check the step-halving error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .clamping import clamp_vector, normal_forces_n
from .params import PlantParams

NEWTON_MAX_ITER = 1000  # at the cap the last iterate is kept: its error is tested to be negligible
NEWTON_TOL_RAD_S = 1e-7
LINE_SEARCH_HALVINGS = 12


@dataclass
class PlantState:
    """theta_rad (B,), theta_dot_rad_s (B,), omega_rad_s (B, 3), wheel_angle_rad (B, 3)."""

    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray
    omega_rad_s: np.ndarray
    wheel_angle_rad: np.ndarray

    def copy(self) -> PlantState:
        return PlantState(self.theta_rad.copy(), self.theta_dot_rad_s.copy(), self.omega_rad_s.copy(),
                          self.wheel_angle_rad.copy())


@dataclass
class PlantOutput:
    """The state after a step plus what acted during its last internal step, all (B, 3) or (B,).

    slip is the true slip (Eq. 12, guarded); traction_n the force each wheel puts on the crawler;
    normal_force_n from the clamp model; newton_iterations the worst count of any internal step.
    """

    state: PlantState
    normal_force_n: np.ndarray
    traction_n: np.ndarray
    slip: np.ndarray
    torque_nm: np.ndarray
    newton_iterations: int


class CrawlerPlant:
    """``CrawlerPlant(params, batch=B)``; ``reset(theta_rad)``; ``step(torque_nm, dt_s, xi) -> PlantOutput``."""

    def __init__(self, params: PlantParams, batch: int = 1, theta0_rad: float | np.ndarray | None = None):
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.params = params
        self.batch = int(batch)
        self._packed_for: PlantParams | None = None
        self._packed_cache: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.empty(0), np.empty(0), np.empty(0))
        self._no_override = np.full((self.batch, 3), np.nan)
        self.reset(params.rest_angle_rad if theta0_rad is None else theta0_rad)

    def reset(self, theta0_rad: float | np.ndarray) -> None:
        """At rest at the given angle(s)."""
        b = self.batch
        self.state = PlantState(
            theta_rad=np.broadcast_to(np.asarray(theta0_rad, dtype=float), (b,)).copy(),
            theta_dot_rad_s=np.zeros(b),
            omega_rad_s=np.zeros((b, 3)),
            wheel_angle_rad=np.zeros((b, 3)),
        )

    # --- physics pieces, also used by tests and the controllers' nominal model -------------------

    def normal_forces(self, theta_rad: np.ndarray) -> np.ndarray:
        p = self.params
        return normal_forces_n(p.clamp, theta_rad, p.weight_in_plane_n, p.piston_scale)

    def gravity_torque_nm(self, theta_rad: np.ndarray) -> np.ndarray:
        """−L1·F_g about the member axis (Eq. 7, 10) with the centre-of-mass angle offset."""
        p = self.params
        return -p.com_distance_m * p.weight_in_plane_n * np.cos(np.asarray(theta_rad) + p.com_angle_offset_rad)

    def energy_j(self, state: PlantState | None = None) -> np.ndarray:
        """Kinetic + gravitational energy (B,), for the conservation test."""
        p, s = self.params, state or self.state
        kin = 0.5 * p.crawler_inertia_kgm2 * s.theta_dot_rad_s**2 + 0.5 * p.wheel_inertia_kgm2 * np.sum(
            s.omega_rad_s**2, axis=1
        )
        pot = p.com_distance_m * p.weight_in_plane_n * np.sin(s.theta_rad + p.com_angle_offset_rad)
        return kin + pot

    def step(
        self,
        torque_nm: np.ndarray,
        dt_s: float,
        xi: np.ndarray | float = 1.0,
        traction_override_n: np.ndarray | None = None,
    ) -> PlantOutput:
        """Advance every crawler by dt_s with the wheel-shaft torques (B, 3) held constant.

        xi: surface scale (B, 3), (B,) or scalar. traction_override_n: (B, 3) forces that replace
        the magic formula where finite (the observer test, Fig. 14); NaN keeps the formula.
        The work is ``kernels.plant_step`` (compiled), one row at a time.
        """
        p, s, b = self.params, self.state, self.batch
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        tq = _rows(torque_nm, b)
        xi_a = np.asarray(xi, dtype=float)
        xi_a = _rows(xi_a[:, None] if xi_a.ndim == 1 else xi_a, b)
        ov = self._no_override if traction_override_n is None else _rows(traction_override_n, b)
        n_sub = max(1, int(np.ceil(dt_s / p.internal_step_s - 1e-9)))
        pv, mf, cv = self._packed()
        theta, td = s.theta_rad.copy(), s.theta_dot_rad_s.copy()
        om, wa = s.omega_rad_s.copy(), s.wheel_angle_rad.copy()
        normal, force, lam = np.empty((b, 3)), np.empty((b, 3)), np.empty((b, 3))
        limits = np.array([NEWTON_MAX_ITER, NEWTON_TOL_RAD_S, LINE_SEARCH_HALVINGS], dtype=float)
        worst = kernels.plant_step(pv, mf, cv, n_sub, dt_s / n_sub, limits, theta, td, om, wa, tq, xi_a, ov,
                                   normal, force, lam)
        # force and slip of the last evaluation: within the Newton tolerance of the final state
        self.state = PlantState(theta, td, om, wa)
        return PlantOutput(self.state.copy(), normal, force, lam, tq.copy(), int(worst))

    def _packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The kernels' flat parameter vectors, rebuilt when ``params`` is replaced."""
        if self._packed_for is not self.params:
            self._packed_cache = pack_params(self.params)
            self._packed_for = self.params
        return self._packed_cache


def _rows(x: object, b: int) -> np.ndarray:
    """A C-contiguous float (B, 3) view or copy of a scalar, (3,) or (B, 3) input (the kernel only reads it)."""
    a = np.asarray(x, dtype=float)
    if a.shape == (b, 3) and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(np.broadcast_to(a, (b, 3)))


def pack_params(p: PlantParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(plant vector, magic-formula rows B, C, D, E (4, 3), clamp vector) in kernels.py's order."""
    pv = np.array([
        p.crawler_inertia_kgm2, p.wheel_inertia_kgm2, p.contact_radius_m, p.wheel_radius_m,
        p.wheel_viscous_nms_per_rad, p.rolling_resistance_coeff, p.viscous_friction_ns_per_rad,
        p.rolling_smoothing_rad_s, p.slip_speed_floor_m_s, p.com_distance_m, p.weight_in_plane_n,
        p.com_angle_offset_rad, p.internal_step_s,
    ], dtype=float)
    mf = np.ascontiguousarray(np.stack([p.magic.b, p.magic.c, p.magic.d, p.magic.e]).astype(float))
    return pv, mf, clamp_vector(p.clamp, p.weight_in_plane_n, p.piston_scale)
