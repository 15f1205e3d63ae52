"""Plain-number plant parameters built from a profile + setup + scenario.

The plant never reads YAML: ``plant_params`` flattens the validated documents into one frozen
dataclass of floats and small arrays, so the simulated devices, ``crawlerbench sim`` and the
controllers' nominal model all use the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..config import Profile, Scenario
from .clamping import ClampGeometry
from .traction import MagicFormula

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class PlantParams:
    """Everything Eqs. 2-13 need, in SI units (names carry the unit)."""

    mass_kg: float
    crawler_inertia_kgm2: float
    com_distance_m: float
    rest_angle_rad: float
    contact_radius_m: float  # L2: member axis to wheel contact (the member radius)
    wheel_radius_m: float
    wheel_inertia_kgm2: float
    wheel_viscous_nms_per_rad: float
    rolling_resistance_coeff: float
    viscous_friction_ns_per_rad: float
    rolling_smoothing_rad_s: float
    slip_speed_floor_m_s: float
    gravity_share: float  # in-plane share of gravity: cos(member elevation), 1 on a horizontal member
    piston_scale: float  # clamping-force scale of the scenario (S2: 0.6)
    clamp: ClampGeometry
    magic: MagicFormula
    driven: tuple[bool, bool, bool]
    torque_limit_nm: float
    internal_step_s: float = 0.01
    gravity_m_s2: float = GRAVITY_M_S2

    @property
    def com_angle_offset_rad(self) -> float:
        """ψ_off with F_g = m·g·cos(θc + ψ_off): the centre of mass hangs straight down at rest_angle.

        Eq. 10 as printed puts the equilibrium at −π/2; the stable zero of −L1·m·g·cos(ψ) is at
        ψ = −π/2, so ψ_off = −π/2 − rest_angle (model.md §3).
        """
        return -math.pi / 2 - self.rest_angle_rad

    @property
    def weight_in_plane_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2 * self.gravity_share

    def with_changes(self, **changes: object) -> PlantParams:
        """A copy with some fields replaced (tests and sweeps)."""
        return replace(self, **changes)  # type: ignore[arg-type]


def plant_params(profile: Profile, setup: str, scenario: Scenario | None = None) -> PlantParams:
    """Flatten a validated profile, setup name and (optional) scenario into PlantParams."""
    c, k = profile.crawler, profile.clamp
    s = profile.setup(setup)
    driven = tuple(d in s.driven for d in (1, 2, 3))
    wheels = profile.wheels
    magic = MagicFormula(
        b=np.array([w.b for w in wheels]),
        c=np.array([w.c for w in wheels]),
        d=np.array([w.d for w in wheels]),
        e=np.array([w.e for w in wheels]),
    )
    clamp = ClampGeometry(
        drivetrain_angle_rad=math.radians(k.drivetrain_angle_deg.value),
        piston_force_n=k.piston_force_n.value,
        l_1a_m=k.l_1a_m.value,
        l_la_m=k.l_la_m.value,
        l_3b_m=k.l_3b_m.value,
        l_rb_m=k.l_rb_m.value,
        l_2c_m=k.l_2c_m.value,
        l_rc_m=k.l_rc_m.value,
        l_pc_m=k.l_pc_m.value,
        l_lc_m=k.l_lc_m.value,
        reduction=tuple(float(x) for x in k.normal_force_reduction.value),  # type: ignore[arg-type]
    )
    elevation = scenario.member_elevation_rad if scenario is not None else 0.0
    return PlantParams(
        mass_kg=c.mass_kg.value,
        crawler_inertia_kgm2=c.inertia_kgm2.value,
        com_distance_m=c.com_distance_m.value,
        rest_angle_rad=c.rest_angle_rad.value,
        contact_radius_m=c.member_diameter_m.value / 2.0,
        wheel_radius_m=c.wheel_radius_m.value,
        wheel_inertia_kgm2=c.wheel_inertia_kgm2.value,
        wheel_viscous_nms_per_rad=c.wheel_viscous_nms_per_rad.value,
        rolling_resistance_coeff=c.rolling_resistance_coeff.value,
        viscous_friction_ns_per_rad=c.viscous_friction_ns_per_rad.value,
        rolling_smoothing_rad_s=c.rolling_smoothing_rad_s.value,
        slip_speed_floor_m_s=c.slip_speed_floor_m_s.value,
        gravity_share=math.cos(elevation),
        piston_scale=scenario.clamping_force_scale if scenario is not None else 1.0,
        clamp=clamp,
        magic=magic,
        driven=driven,  # type: ignore[arg-type]
        torque_limit_nm=s.torque_limit_nm.value,
    )
