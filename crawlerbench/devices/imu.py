"""The IMU on the bus: the profile's framing decoded on the notifier thread, with a staleness watchdog."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import canopen

from ..config.profile import ImuFraming
from .imu_codec import ImuDecoder


@dataclass(frozen=True)
class ImuReading:
    """Latest crawler rate; ``age_s`` since it arrived (inf = never), ``stale`` past the watchdog."""

    rate_rad_s: float
    age_s: float
    stale: bool
    samples: int


class Imu:
    """Subscribes to the framing's CAN ID; ``read(now_s)`` never blocks."""

    def __init__(self, network: canopen.Network, framing: ImuFraming, stale_s: float,
                 clock: Callable[[], float] = time.monotonic):
        self.network = network
        self.framing = framing
        self.stale_s = stale_s
        self.decoder = ImuDecoder(framing)
        self._clock = clock
        self._last: tuple[float, float] | None = None  # (rate, monotonic time), replaced atomically
        self.malformed = 0  # frames at the IMU's ID that did not decode (a stream's partial packets excepted)
        network.subscribe(framing.can_id, self._on_frame)

    def _on_frame(self, can_id: int, data: bytearray, timestamp: float) -> None:
        try:
            rate = self.decoder.feed(can_id, bytes(data), timestamp)
        except Exception:  # a frame the decoder cannot take is counted, never raised on the notifier
            self.malformed += 1
            return
        if rate is not None:
            self._last = (rate, self._clock())
        elif self.framing.kind != "easyprofile":
            self.malformed += 1

    def read(self, now_s: float) -> ImuReading:
        last = self._last
        if last is None:
            return ImuReading(float("nan"), float("inf"), True, 0)
        age = max(0.0, now_s - last[1])
        return ImuReading(last[0], age, age > self.stale_s, self.decoder.samples)

    def close(self) -> None:
        if self.framing.can_id in self.network.subscribers:
            self.network.unsubscribe(self.framing.can_id, self._on_frame)
