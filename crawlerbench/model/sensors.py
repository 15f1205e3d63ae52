"""Sensor model (Table 1): sample-and-hold at each sensor's rate, seeded Gaussian noise.

Each channel samples the true signal when a new sample instant k/rate has passed since its last
sample and holds it until the next: the IMU at 43 Hz is therefore stale by up to 23 ms in a 50 Hz
loop, as on the robot. Noise is drawn from one ``numpy.random.Generator`` per SensorModel, so the
same seed gives the same measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config.profile import Sensors


@dataclass(frozen=True)
class SensorSpec:
    """Rates in Hz, noise as variances in the channel's unit squared (Table 1)."""

    imu_rate_hz: float
    imu_noise_var_rad2_s2: float
    encoder_rate_hz: float
    encoder_noise_var_rad2: float
    torque_rate_hz: float
    torque_noise_var_nm2: float

    @staticmethod
    def from_profile(s: Sensors) -> SensorSpec:
        return SensorSpec(s.imu_rate_hz.value, s.imu_noise_var_rad2_s2.value, s.encoder_rate_hz.value,
                          s.encoder_noise_var_rad2.value, s.torque_rate_hz.value, s.torque_noise_var_nm2.value)

    def noiseless(self) -> SensorSpec:
        return SensorSpec(self.imu_rate_hz, 0.0, self.encoder_rate_hz, 0.0, self.torque_rate_hz, 0.0)


@dataclass
class SensorReading:
    """Held measurements: crawler_rate_rad_s / crawler_angle_rad (B,) from the IMU, wheel_speed_rad_s /
    wheel_angle_rad (B, 3) from the encoders, torque_nm (B, 3) from the drives' torque sensing."""

    crawler_rate_rad_s: np.ndarray
    crawler_angle_rad: np.ndarray
    wheel_speed_rad_s: np.ndarray
    wheel_angle_rad: np.ndarray
    torque_nm: np.ndarray


class SensorModel:
    """``SensorModel(spec, batch=B, seed=N)``; ``measure(t_s, theta, theta_dot, omega, wheel_angle, torque)``.

    The IMU angle carries no noise of its own (the IMU's orientation estimate is smooth); the encoder
    speed is the true wheel speed (Table 1: ~0 noise) plus optional noise.
    """

    def __init__(self, spec: SensorSpec, batch: int = 1, seed: int = 0):
        self.spec = spec
        self.batch = int(batch)
        self.seed = seed
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(self.seed if seed is None else seed)
        self._next = {"imu": 0.0, "enc": 0.0, "tq": 0.0}
        b = self.batch
        self.reading = SensorReading(np.zeros(b), np.zeros(b), np.zeros((b, 3)), np.zeros((b, 3)), np.zeros((b, 3)))

    def _due(self, channel: str, t_s: float, rate_hz: float) -> bool:
        if t_s + 1e-9 < self._next[channel]:
            return False
        period = 1.0 / rate_hz
        self._next[channel] = (math.floor((t_s + 1e-9) / period) + 1.0) * period
        return True

    def _noise(self, var: float, shape: tuple[int, ...]) -> np.ndarray | float:
        return self.rng.normal(0.0, np.sqrt(var), shape) if var > 0 else 0.0

    def measure(
        self,
        t_s: float,
        theta_rad: np.ndarray,
        theta_dot_rad_s: np.ndarray,
        omega_rad_s: np.ndarray,
        wheel_angle_rad: np.ndarray,
        torque_nm: np.ndarray,
    ) -> SensorReading:
        """Update the channels whose sample is due at t_s and return the held reading.

        A due channel gets new arrays (never written into), so the returned reading stays valid as
        the held value of the next cycles; callers must not write into it.
        """
        s, r, b = self.spec, self.reading, self.batch
        if self._due("imu", t_s, s.imu_rate_hz):
            r.crawler_rate_rad_s = np.asarray(theta_dot_rad_s, float) + self._noise(s.imu_noise_var_rad2_s2, (b,))
            r.crawler_angle_rad = np.array(theta_rad, dtype=float)
        if self._due("enc", t_s, s.encoder_rate_hz):
            n = self._noise(s.encoder_noise_var_rad2, (b, 3))
            r.wheel_angle_rad = np.asarray(wheel_angle_rad, float) + n
            r.wheel_speed_rad_s = np.asarray(omega_rad_s, float) + (n * s.encoder_rate_hz if np.ndim(n) else 0.0)
        if self._due("tq", t_s, s.torque_rate_hz):
            r.torque_nm = np.asarray(torque_nm, float) + self._noise(s.torque_noise_var_nm2, (b, 3))
        return SensorReading(r.crawler_rate_rad_s, r.crawler_angle_rad, r.wheel_speed_rad_s, r.wheel_angle_rad,
                             r.torque_nm)
