"""Wheel-shaft SI units ↔ EPOS4 wire units through the gears G1·G2 (Eq. 1) and the drive's scaling.

Torque goes out as per mille of the motor rated torque (0x6076, µNm), clamped first to the setup's
wheel-torque limit and then to the drive's ±2000 ‰; speed comes back in rpm (0x60A9 = rpm) and
position in encoder increments per motor revolution (0x3000:05). ``direction`` (the profile's
per-drivetrain ±1) flips every quantity, so above this layer +torque always turns a wheel the
crawler's positive way, whichever way the drivetrain is mounted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..config.profile import Profile
from ..protocol.objects import TORQUE_LIMIT_PERMILLE


@dataclass(frozen=True)
class DriveScaling:
    """The conversion for one drive; ``limit_nm`` is the wheel-shaft torque limit of the setup."""

    gear_ratio: float
    rated_torque_unm: float
    increments_per_rev: float
    limit_nm: float
    direction: int = 1

    def __post_init__(self) -> None:
        if self.direction not in (-1, 1):
            raise ValueError(f"DriveScaling.direction: expected -1 or 1, found {self.direction!r}")
        for name in ("gear_ratio", "rated_torque_unm", "increments_per_rev", "limit_nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"DriveScaling.{name}: expected a positive finite number, found {value!r}")

    @property
    def nm_per_permille(self) -> float:
        """Wheel-shaft Nm per ‰ of rated motor torque."""
        return self.rated_torque_unm * 1e-6 / 1000.0 * self.gear_ratio

    def torque_nm_to_permille(self, torque_nm: float) -> int:
        """Wheel Nm → target torque ‰ (0x6071); NaN/inf become 0, never a command."""
        if not math.isfinite(torque_nm):
            return 0
        clamped_nm = max(-self.limit_nm, min(self.limit_nm, torque_nm))
        permille = round(clamped_nm / self.nm_per_permille)
        limit_permille = math.floor(self.limit_nm / self.nm_per_permille + 1e-6)  # never round past the limit
        permille = max(-limit_permille, min(limit_permille, permille))
        return self.direction * max(-TORQUE_LIMIT_PERMILLE, min(TORQUE_LIMIT_PERMILLE, permille))

    def permille_to_torque_nm(self, permille: int) -> float:
        """Torque actual ‰ (0x6077) → wheel Nm."""
        return self.direction * permille * self.nm_per_permille

    def rpm_to_wheel_rad_s(self, motor_rpm: float) -> float:
        return self.direction * motor_rpm * (2.0 * math.pi / 60.0) / self.gear_ratio

    def increments_to_wheel_rad(self, increments: int) -> float:
        return self.direction * increments / self.increments_per_rev * (2.0 * math.pi) / self.gear_ratio

    @classmethod
    def from_profile(
        cls, profile: Profile, setup: str, rated_torque_unm: float | None = None,
        increments_per_rev: float | None = None, node_id: int | None = None,
    ) -> DriveScaling:
        """The profile's expected scaling, or the values read from the drive when given."""
        ident = profile.can.drive
        return cls(
            gear_ratio=profile.drive.gear_internal.value * profile.drive.gear_shaft.value,
            rated_torque_unm=rated_torque_unm if rated_torque_unm is not None else ident.motor_rated_torque_unm.value,
            increments_per_rev=(
                increments_per_rev if increments_per_rev is not None else ident.encoder_increments_per_rev.value
            ),
            limit_nm=profile.setup(setup).torque_limit_nm.value,
            direction=1 if node_id is None else profile.drivetrain_of(node_id).direction.value,
        )
