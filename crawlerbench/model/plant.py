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

from .clamping import normal_forces_n
from .params import PlantParams

NEWTON_MAX_ITER = 20  # at the cap the last iterate is kept: its error is tested to be negligible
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

    def _traction(self, omega, theta_dot, normal, xi, override):
        """F (B,3), dF/dω (B,3), dF/dθ̇ (B,3) and slip (B,3)."""
        p = self.params
        w = p.wheel_radius_m * omega
        v = (p.contact_radius_m * theta_dot)[:, None]
        aw, av = np.abs(w), np.abs(v)
        floor = p.slip_speed_floor_m_s
        den = np.maximum(np.maximum(aw, av), floor)
        raw = (w - v) / den
        free = np.abs(raw) < 1.0
        lam = np.where(free, raw, np.sign(raw))
        by_w = (aw >= av) & (aw > floor)
        by_v = (av > aw) & (av > floor)
        inv = np.where(free, 1.0 / den, 0.0)
        dl_dw = inv * (1.0 - raw * (by_w * np.sign(w)))
        dl_dv = -inv * (1.0 + raw * (by_v * np.sign(v)))
        mu, slope = p.magic.mu_and_slope(lam)
        scale = xi * normal
        force = scale * mu
        df_dl = scale * slope
        df_dw = df_dl * dl_dw * p.wheel_radius_m
        df_dv = df_dl * dl_dv * p.contact_radius_m
        if override is not None:
            fixed = np.isfinite(override)
            force = np.where(fixed, override, force)
            df_dw = np.where(fixed, 0.0, df_dw)
            df_dv = np.where(fixed, 0.0, df_dv)
        return force, df_dw, df_dv, lam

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
        """
        p, s, b = self.params, self.state, self.batch
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        tq = np.broadcast_to(np.asarray(torque_nm, dtype=float), (b, 3))
        xi_a = np.asarray(xi, dtype=float)
        xi_a = np.broadcast_to(xi_a[:, None] if xi_a.ndim == 1 else xi_a, (b, 3))
        ov = None if traction_override_n is None else np.broadcast_to(np.asarray(traction_override_n, float), (b, 3))
        n_sub = max(1, int(np.ceil(dt_s / p.internal_step_s - 1e-9)))
        h = dt_s / n_sub
        jc_h, jw_h = p.crawler_inertia_kgm2 / h, p.wheel_inertia_kgm2 / h
        l2, rw, bw = p.contact_radius_m, p.wheel_radius_m, p.wheel_viscous_nms_per_rad
        theta, td, om, wa = s.theta_rad.copy(), s.theta_dot_rad_s.copy(), s.omega_rad_s.copy(), s.wheel_angle_rad.copy()
        worst = 0
        normal = self.normal_forces(theta)  # the clamp changes slowly: once per control period
        roll_n = p.rolling_resistance_coeff * normal.sum(axis=1)
        w0, w1 = 1.0 / jc_h, 1.0 / jw_h  # residual scales for the line-search merit

        def residual(td_, om_, td0, om0, grav):
            """Backward-Euler residuals of Eq. 7 (r0) and Eq. 11 (ri), their merit, and the slopes."""
            force, df_dw, df_dv, lam_ = self._traction(om_, td_, normal, xi_a, ov)
            th = np.tanh(td_ / p.rolling_smoothing_rad_s)
            f_roll = roll_n * th + p.viscous_friction_ns_per_rad * td_
            r0 = jc_h * (td_ - td0) - l2 * (force.sum(axis=1) - f_roll) - grav
            ri = jw_h * (om_ - om0) - tq + rw * force + bw * om_
            merit = (w0 * r0) ** 2 + ((w1 * ri) ** 2).sum(axis=1)
            return r0, ri, merit, df_dw, df_dv, th, force, lam_

        for _ in range(n_sub):
            grav = self.gravity_torque_nm(theta)
            td0, om0 = td.copy(), om.copy()
            r0, ri, merit, df_dw, df_dv, th, force, lam = residual(td, om, td0, om0, grav)
            iters = 0
            for _it in range(NEWTON_MAX_ITER):
                iters += 1
                dfroll = roll_n * (1.0 - th * th) / p.rolling_smoothing_rad_s + p.viscous_friction_ns_per_rad
                d = jw_h + bw + rw * df_dw
                a = rw * df_dv
                e = -l2 * df_dw
                c0 = jc_h + l2 * dfroll - l2 * df_dv.sum(axis=1)
                ed = e / d
                dtd = ((ed * ri).sum(axis=1) - r0) / (c0 - (ed * a).sum(axis=1))
                dom = (-ri - a * dtd[:, None]) / d
                if max(np.abs(dtd).max(), np.abs(dom).max()) < NEWTON_TOL_RAD_S:
                    td, om = td + dtd, om + dom  # converged: the last step is quadratically small
                    break
                alpha = np.ones(b)
                for _ls in range(LINE_SEARCH_HALVINGS):
                    t_td, t_om = td + alpha * dtd, om + alpha[:, None] * dom
                    trial = residual(t_td, t_om, td0, om0, grav)
                    t_merit = trial[2]
                    bad = t_merit > merit * (1.0 - 1e-4 * alpha) + 1e-30
                    if not bad.any():
                        break
                    alpha = np.where(bad, 0.5 * alpha, alpha)
                td, om = t_td, t_om
                r0, ri, merit, df_dw, df_dv, th, force, lam = trial
            worst = max(worst, iters)
            theta = theta + h * td
            wa = wa + h * om
        # force and slip of the last evaluation: within the Newton tolerance of the final state
        self.state = PlantState(theta, td, om, wa)
        return PlantOutput(self.state.copy(), normal, force, lam, np.array(tq), worst)
