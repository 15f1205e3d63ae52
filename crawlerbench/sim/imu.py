"""The simulated IMU at node 120: the crawler rate at the profile's own rate, in the profile's framing.

Frames come from ``devices.imu_codec.encode_rate``, the exact inverse of the master's decoder. The
sample clock is the IMU's own (43 Hz in Table 1), not SYNC: in real time it runs on wall-clock time,
in lock-step on plant time. With the CANopen-style framing the IMU behaves as a CANopen node (boot-up,
PDOs only while OPERATIONAL, as the bench NMT-starts it; heartbeat at the drives' period, a guess);
raw and EasyProfile framings stream always and send nothing else.
Faults: ``imu-silence`` suppresses frames, ``imu-stuck`` repeats the last value sent.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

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
            if gate.imu_stuck and self.last_rate_rad_s is not None:
                rate = self.last_rate_rad_s
            else:
                rate = float(self.measure(t_s))
            self.last_rate_rad_s = rate
        for can_id, data in encode_rate(self.framing, rate, t_s, from_id=self.node_id):
            self.network.send_from(can_id, data, self.node_id)
        self.samples_sent += 1
