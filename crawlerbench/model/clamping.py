"""Clamping model (Eqs. 2-6 + Table 2): the normal force on each wheel pair as a linear solve.

Unknowns z = (N1, N2, N3, F_L, F_R); one 5x5 system per crawler angle, batched. Free-body reading
(docs/model.md): wheel i touches the member at angle φ_i (φ2 = θc, φ1,3 = θc ± β) and the member
pushes it outward along (cos φ_i, sin φ_i); gravity is −m·g·ŷ scaled by the in-plane share.

    M_C:  L_2C·N2 + L_RC·F_R − L_LC·F_L = L_PC·F_P
    M_A:  L_1A·N1 − L_LA·F_L = 0
    M_B:  L_3B·N3 − L_RB·F_R = 0
    F_y:  Σ N_i·sin φ_i = m·g·share
    F_x:  Σ N_i·cos φ_i = 0

Table 2 then scales N_i by (1 − reduction_i). A wheel the solve would pull off the member
(N < 0) carries no force: clipped at 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels


@dataclass(frozen=True)
class ClampGeometry:
    """Lengths in metres, forces in newtons, angles in radians."""

    drivetrain_angle_rad: float
    piston_force_n: float
    l_1a_m: float
    l_la_m: float
    l_3b_m: float
    l_rb_m: float
    l_2c_m: float
    l_rc_m: float
    l_pc_m: float
    l_lc_m: float
    reduction: tuple[float, float, float]


def wheel_angles_rad(theta_rad: np.ndarray, beta_rad: float) -> np.ndarray:
    """Contact angles (B, 3) of wheels 1, 2, 3: θc + β, θc, θc − β."""
    th = np.asarray(theta_rad, dtype=float)[..., None]
    return th + np.array([beta_rad, 0.0, -beta_rad])


def clamp_system(
    geom: ClampGeometry, theta_rad: np.ndarray, weight_n: float, piston_scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """The batched linear system (A (B,5,5), rhs (B,5)) of Eqs. 2-6; exposed so tests can check it."""
    th = np.atleast_1d(np.asarray(theta_rad, dtype=float))
    b = th.shape[0]
    phi = wheel_angles_rad(th, geom.drivetrain_angle_rad)
    a = np.zeros((b, 5, 5))
    rhs = np.zeros((b, 5))
    a[:, 0, 1], a[:, 0, 4], a[:, 0, 3] = geom.l_2c_m, geom.l_rc_m, -geom.l_lc_m
    rhs[:, 0] = geom.l_pc_m * geom.piston_force_n * piston_scale
    a[:, 1, 0], a[:, 1, 3] = geom.l_1a_m, -geom.l_la_m
    a[:, 2, 2], a[:, 2, 4] = geom.l_3b_m, -geom.l_rb_m
    a[:, 3, :3] = np.sin(phi)
    rhs[:, 3] = weight_n
    a[:, 4, :3] = np.cos(phi)
    return a, rhs


def clamp_vector(geom: ClampGeometry, weight_n: float, piston_scale: float = 1.0) -> np.ndarray:
    """The clamp parameters as the flat vector kernels.clamp_normals reads."""
    return np.array([
        geom.drivetrain_angle_rad, geom.l_pc_m * geom.piston_force_n * piston_scale, geom.l_1a_m, geom.l_la_m,
        geom.l_3b_m, geom.l_rb_m, geom.l_2c_m, geom.l_rc_m, geom.l_pc_m, geom.l_lc_m, *geom.reduction, weight_n,
    ], dtype=float)


def normal_forces_n(
    geom: ClampGeometry, theta_rad: np.ndarray, weight_n: float, piston_scale: float = 1.0
) -> np.ndarray:
    """Corrected normal forces (B, 3) of wheels 1, 2, 3 at crawler angles theta_rad (B,).

    weight_n is m·g times the in-plane share of gravity (1 on a horizontal member);
    piston_scale scales the piston force (S2: 0.6). The solve is the plant's own kernel
    (F_L, F_R eliminated, then Cramer's rule on N1..N3); tests check it against ``clamp_system``.
    """
    th = np.ascontiguousarray(np.atleast_1d(np.asarray(theta_rad, dtype=float)))
    out = np.empty((th.shape[0], 3))
    kernels.clamp_normals_batch(clamp_vector(geom, weight_n, piston_scale), th, out)
    return out
