"""The slip controller's nominal model, built from the same PlantParams the plant uses.

The controller must not see the plant's state or its surface scale ξ: it gets the ξ = 1 magic formula
at the clamping model's normal forces (at the measured angle, the scenario's clamping force and
member angle). Pure functions, batched.
"""

from __future__ import annotations

import numpy as np

from ..model.clamping import clamp_vector, normal_forces_n
from ..model.params import PlantParams
from .slip import NominalModel


def nominal_model(p: PlantParams) -> NominalModel:
    """A NominalModel closure over ``p`` (profile + setup + scenario's clamping and member angle)."""

    def normal_force(theta_rad: np.ndarray) -> np.ndarray:
        th = np.where(np.isfinite(theta_rad), theta_rad, p.rest_angle_rad)
        return normal_forces_n(p.clamp, th, p.weight_in_plane_n, p.piston_scale)

    def traction(slip: np.ndarray, normal_n: np.ndarray) -> np.ndarray:
        return normal_n * p.magic.mu(slip)

    # ``compiled`` is the same model (clamp solve, ξ = 1 magic formula) for the controller's one-kernel
    # path; tests/control check the two agree

    return NominalModel(
        wheel_radius_m=p.wheel_radius_m,
        wheel_inertia_kgm2=p.wheel_inertia_kgm2,
        wheel_viscous_nms_per_rad=p.wheel_viscous_nms_per_rad,
        contact_radius_m=p.contact_radius_m,
        normal_force_n=normal_force,
        traction_n=traction,
        compiled=(clamp_vector(p.clamp, p.weight_in_plane_n, p.piston_scale),
                  np.ascontiguousarray(np.stack([p.magic.b, p.magic.c, p.magic.d, p.magic.e]), dtype=float),
                  p.rest_angle_rad),
    )
