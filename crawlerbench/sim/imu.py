"""The simulated IMU at node 120: the crawler rate at the profile's own rate, in the profile's framing.

Frames come from ``devices.imu_codec.encode_rate``, the exact inverse of the master's decoder. The
sample clock is the IMU's own (43 Hz in Table 1), not SYNC: in real time it runs on wall-clock time,
in lock-step on plant time. With the CANopen-style framing the IMU behaves as a CANopen node (boot-up,
PDOs only while OPERATIONAL, as the bench NMT-starts it; heartbeat at the drives' period, a guess);
raw and EasyProfile framings stream always and send nothing else.
Faults: ``imu-silence`` suppresses frames, ``imu-stuck`` repeats the last value sent.

So that ``crawlerbench imu-sniff`` has to discover the framing rather than know it, the bytes of an
integer/float frame that do not carry the rate carry the other gyro axes (seeded noise), and
``ImuDecoys`` adds periodic frames that are not the rate: a counter, a temperature and noise.
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config.profile import ImuFraming
from ..devices.imu_codec import encode_rate
from ..protocol import cobid
from ..protocol.cobid import COB_NMT
from ..protocol.nmt import (
    NMT_COMMAND_STATE,
    NMT_OPERATIONAL,
    NMT_PRE_OPERATIONAL,
    NMT_RESET_COMMUNICATION,
    NMT_RESET_NODE,
    nmt_command_for,
)
from .wire import SimNetwork


class SimulatedImu:
    """Emits one sample every ``1 / rate_hz`` of its clock; ``measure(t_s)`` supplies the rate in rad/s."""

    def __init__(
        self,
        network: SimNetwork,
        framing: ImuFraming,
        node_id: int,
        rate_hz: float,
        measure: Callable[[float], float],
        lock: threading.RLock,
        heartbeat_s: float = 0.0,
    ):
        self.network = network
        self.framing = framing
        self.node_id = node_id
        self.period_s = 1.0 / rate_hz
        self.measure = measure
        self.lock = lock
        self.canopen_node = framing.kind == "canopen-tpdo"
        self.nmt_state = NMT_PRE_OPERATIONAL if self.canopen_node else NMT_OPERATIONAL
        self.samples_sent = 0
        self.last_rate_rad_s: float | None = None
        self._next_s: float | None = None
        self.heartbeat_s = heartbeat_s if self.canopen_node else 0.0
        self._hb_next = 0.0
        self._rng = np.random.default_rng(node_id)
        self._last_frames: list[tuple[int, bytes]] | None = None
        network.subscribe(COB_NMT, self._on_nmt)

    def tick(self, now: float) -> None:
        """Wall-clock duty of a CANopen-style IMU: its heartbeat (so probes and watchers see it)."""
        if self.heartbeat_s > 0 and now >= self._hb_next:
            self._hb_next = max(self._hb_next + self.heartbeat_s, now - self.heartbeat_s)
            self.network.send_from(cobid.heartbeat(self.node_id), bytes([self.nmt_state]), self.node_id)

    def boot(self) -> None:
        if self.canopen_node:
            self.nmt_state = NMT_PRE_OPERATIONAL
            self.network.send_from(cobid.heartbeat(self.node_id), b"\x00", self.node_id)

    def _on_nmt(self, can_id: int, data: bytes, timestamp: float) -> None:
        cmd = nmt_command_for(self.node_id, data)
        if not self.canopen_node or cmd is None or self.network.gate.node_silent(self.node_id):
            return
        if cmd in NMT_COMMAND_STATE:
            self.nmt_state = NMT_COMMAND_STATE[cmd]
        elif cmd in (NMT_RESET_NODE, NMT_RESET_COMMUNICATION):
            self.boot()

    def poll(self, clock_s: float) -> None:
        """Emit every sample due up to ``clock_s`` (seconds on the IMU's clock: wall or plant time)."""
        if self._next_s is None:
            self._next_s = clock_s
        while clock_s + 1e-12 >= self._next_s:
            t_s = self._next_s
            self._next_s += self.period_s
            self._emit(t_s)

    def _emit(self, t_s: float) -> None:
        gate = self.network.gate
        if self.nmt_state != NMT_OPERATIONAL or gate.imu_silent:
            return
        with self.lock:
            stuck = gate.imu_stuck and self._last_frames is not None
            if not stuck:
                rate = float(self.measure(t_s))
                self.last_rate_rad_s = rate
                frames = [(i, self._other_axes(d)) for i, d in encode_rate(self.framing, rate, t_s,
                                                                            from_id=self.node_id)]
                self._last_frames = frames
        for can_id, data in self._last_frames or []:  # a stuck sensor repeats its whole frame
            self.network.send_from(can_id, data, self.node_id)
        self.samples_sent += 1

    def _other_axes(self, data: bytes) -> bytes:
        """Fill the bytes that do not carry the rate with the other axes' readings (small noise)."""
        f = self.framing
        if f.kind == "easyprofile":
            return data
        size = 2 if f.dtype == "int16" else 4
        out = bytearray(data)
        for start in range(0, len(out) - 1, 2):
            if f.byte_offset <= start < f.byte_offset + size or f.byte_offset <= start + 1 < f.byte_offset + size:
                continue
            out[start : start + 2] = struct.pack("<h", int(self._rng.normal(0.0, 30.0)))
        return bytes(out)


@dataclass(frozen=True)
class Decoy:
    """One periodic frame that is not the rate: ``kind`` counter, temperature or noise."""

    kind: str
    can_id: int
    rate_hz: float


DEFAULT_DECOYS = (Decoy("counter", 0x3A0, 10.0), Decoy("temperature", 0x3A1, 2.0), Decoy("noise", 0x3A2, 20.0))


class ImuDecoys:
    """Periodic frames a real bus carries besides the gyro: a rolling counter (uint16), a temperature
    (int16, 0.01 °C, drifting slowly) and 8 bytes of noise; on the IMU's clock, seeded."""

    def __init__(self, network: SimNetwork, node_id: int, decoys: tuple[Decoy, ...] = DEFAULT_DECOYS, seed: int = 0):
        self.network = network
        self.node_id = node_id
        self.decoys = decoys
        self._next: list[float | None] = [None] * len(decoys)
        self._counter = 0
        self._rng = np.random.default_rng(seed + 1000)

    def poll(self, clock_s: float) -> None:
        """Send every decoy frame due up to ``clock_s``."""
        for i, d in enumerate(self.decoys):
            nxt = self._next[i]
            if nxt is None:
                nxt = clock_s
            while clock_s + 1e-12 >= nxt:
                self.network.send_from(d.can_id, self._payload(d, nxt), self.node_id)
                nxt += 1.0 / d.rate_hz
            self._next[i] = nxt

    def _payload(self, d: Decoy, t_s: float) -> bytes:
        if d.kind == "counter":
            self._counter = (self._counter + 1) & 0xFFFF
            return struct.pack("<H", self._counter)
        if d.kind == "temperature":
            return struct.pack("<h", round(2500 + 50 * np.sin(t_s / 60.0) + self._rng.normal(0.0, 2.0)))
        return bytes(self._rng.integers(0, 256, 8, dtype=np.uint8))
