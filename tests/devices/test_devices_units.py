"""Wheel Nm ↔ per mille of rated motor torque, rpm / increments → wheel rad/s and rad."""

from __future__ import annotations

import math

import pytest

from crawlerbench.config import load_profile
from crawlerbench.devices.units import DriveScaling


@pytest.fixture
def scaling_2wd() -> DriveScaling:
    return DriveScaling.from_profile(load_profile().doc, "2wd")


def test_profile_gear_and_rated_torque(scaling_2wd: DriveScaling) -> None:
    assert scaling_2wd.gear_ratio == pytest.approx(353 * 1.4)
    # 1 ‰ of 85 mNm at the motor, through 494.2
    assert scaling_2wd.nm_per_permille == pytest.approx(0.085e-3 * 494.2)


def test_torque_to_permille_and_back(scaling_2wd: DriveScaling) -> None:
    assert scaling_2wd.torque_nm_to_permille(0.0) == 0
    p = scaling_2wd.torque_nm_to_permille(10.0)
    assert p == round(10.0 / (0.085e-3 * 494.2)) == 238
    assert scaling_2wd.permille_to_torque_nm(p) == pytest.approx(10.0, abs=scaling_2wd.nm_per_permille / 2)
    assert scaling_2wd.torque_nm_to_permille(-10.0) == -238


def test_setup_limit_holds() -> None:
    s3 = DriveScaling.from_profile(load_profile().doc, "3wd")  # 54 Nm
    # rounding never takes the command past the limit: 54 Nm is 1285.7 per mille, sent as 1285
    assert s3.torque_nm_to_permille(1000.0) == s3.torque_nm_to_permille(54.0) == int(54.0 / s3.nm_per_permille)
    assert s3.permille_to_torque_nm(s3.torque_nm_to_permille(1000.0)) <= 54.0
    assert s3.permille_to_torque_nm(s3.torque_nm_to_permille(-1e6)) == pytest.approx(-54.0, abs=0.05)


def test_drive_limit_2000_permille_holds_even_with_a_large_setup_limit() -> None:
    s = DriveScaling(gear_ratio=494.2, rated_torque_unm=85000, increments_per_rev=4096, limit_nm=1e6)
    assert s.torque_nm_to_permille(500.0) == 2000 and s.torque_nm_to_permille(-500.0) == -2000


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_torque_is_zero(scaling_2wd: DriveScaling, bad: float) -> None:
    assert scaling_2wd.torque_nm_to_permille(bad) == 0


def test_speed_and_position_through_the_gears(scaling_2wd: DriveScaling) -> None:
    # 494.2 motor rpm = 1 wheel rpm = 2π/60 rad/s
    assert scaling_2wd.rpm_to_wheel_rad_s(494.2) == pytest.approx(2 * math.pi / 60)
    # 4096 * 494.2 increments = one wheel revolution
    assert scaling_2wd.increments_to_wheel_rad(round(4096 * 494.2)) == pytest.approx(2 * math.pi, rel=1e-5)
    assert scaling_2wd.rpm_to_wheel_rad_s(-494.2) == pytest.approx(-2 * math.pi / 60)


def test_invalid_scaling_rejected() -> None:
    with pytest.raises(ValueError, match="rated_torque_unm"):
        DriveScaling(gear_ratio=1, rated_torque_unm=0, increments_per_rev=1, limit_nm=1)
