"""Bus load of the bench's cyclic traffic, so a loop rate the bus cannot carry is refused up front.

A CAN 2.0A data frame is 47 + 8·DLC bits before bit stuffing; stuffing adds up to about 20 %. Per
cycle the bench sends one SYNC and one RPDO1 per drive, and receives TPDO1 + TPDO2 per drive; the
IMU adds its own frames at its own rate (counted at one 8-byte frame per sample).
"""

from __future__ import annotations

from .pdo import RPDO1, TPDO1, TPDO2, pdo_bytes

STUFFING_WORST = 1.2
MAX_LOAD = 0.8  # above this, arbitration delays make SYNC jitter and late TPDOs likely


def frame_bits(dlc: int) -> int:
    return 47 + 8 * dlc


def cycle_bits(drives: int = 3) -> int:
    """Bits one control cycle puts on the bus, without stuffing."""
    per_drive = frame_bits(pdo_bytes(RPDO1)) + frame_bits(pdo_bytes(TPDO1)) + frame_bits(pdo_bytes(TPDO2))
    return frame_bits(0) + drives * per_drive


def bus_load(rate_hz: float, bitrate: int, imu_rate_hz: float = 43.0, drives: int = 3) -> float:
    """Worst-case share of the bus the cyclic traffic takes (1.0 = saturated)."""
    bits_per_s = (rate_hz * cycle_bits(drives) + imu_rate_hz * frame_bits(8)) * STUFFING_WORST
    return bits_per_s / bitrate


def max_rate_hz(bitrate: int, imu_rate_hz: float = 43.0, drives: int = 3, max_load: float = MAX_LOAD) -> float:
    imu_bits = imu_rate_hz * frame_bits(8) * STUFFING_WORST
    return (max_load * bitrate - imu_bits) / (cycle_bits(drives) * STUFFING_WORST)
