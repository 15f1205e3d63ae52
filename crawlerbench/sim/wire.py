"""The simulated devices' side of the bus: one canopen Network whose every frame passes the fault gate.

canopen's LocalNode sends its SDO responses through ``Network.send_message``; overriding it here means
SDO, PDO, heartbeat, EMCY and IMU frames all meet the same faults. Delayed frames wait in a heap that
the plant's ticker drains (``release_due``). A send that the bus refuses (buffer full, bus gone) is
counted, never raised into the notifier thread.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time

import can
import canopen

from .faults import FaultGate


class SimNetwork(canopen.Network):
    """A canopen Network for simulated nodes, with fault injection on transmit and receive."""

    NOTIFIER_CYCLE = 0.1  # the notifier's receive timeout: bounds how long stop() waits

    def __init__(self, bus: can.BusABC, gate: FaultGate):
        super().__init__(bus)
        self.gate = gate
        self.tx_frames = 0
        self.tx_errors = 0
        self.rx_frames = 0
        self._delayed: list[tuple[float, int, int, bytes]] = []
        self._seq = itertools.count()
        self._delay_lock = threading.Lock()

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        self.send_from(can_id, bytes(data), can_id & 0x7F)

    def send_from(self, can_id: int, data: bytes, node_id: int) -> None:
        """Send one frame on behalf of ``node_id`` through the fault gate."""
        out = self.gate.outgoing(can_id, data, node_id)
        if out is None:
            return
        if out.delay_s > 0:
            with self._delay_lock:
                heapq.heappush(self._delayed, (time.monotonic() + out.delay_s, next(self._seq), out.can_id, out.data))
            return
        self._transmit(out.can_id, out.data)

    def release_due(self, now: float | None = None) -> None:
        """Send the delayed frames whose time has come (called from the plant's ticker)."""
        now = time.monotonic() if now is None else now
        due: list[tuple[int, bytes]] = []
        with self._delay_lock:
            while self._delayed and self._delayed[0][0] <= now:
                _, _, can_id, data = heapq.heappop(self._delayed)
                due.append((can_id, data))
        for can_id, data in due:
            if not self.gate.bus_off:
                self._transmit(can_id, data)

    def _transmit(self, can_id: int, data: bytes) -> None:
        if self.bus is None:
            return
        msg = can.Message(arbitration_id=can_id, data=data, is_extended_id=can_id > 0x7FF)
        try:
            with self.send_lock:
                self.bus.send(msg)
            self.tx_frames += 1
        except (can.CanError, OSError, ValueError):
            self.tx_errors += 1

    def notify(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if not self.gate.incoming_ok(can_id):
            return
        self.rx_frames += 1
        super().notify(can_id, data, timestamp)
