"""Watching the other nodes on the bus: heartbeats (with a timeout), boot-ups, EMCY; and the master's
own heartbeat, which the control loop sends so that a stalled loop falls silent.

Callbacks run on the network's notifier thread and only store a few values; the loop reads them with
``check(now_s)`` / ``drain()``. Times are ``time.monotonic()`` seconds taken at reception.
"""

from __future__ import annotations

import collections
import struct
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import canopen

from ..protocol.cobid import COB_EMCY, COB_HEARTBEAT
from ..protocol.nmt import NMT_OPERATIONAL

_EMCY_RANGES: tuple[tuple[int, int, str], ...] = (  # (mask, value, meaning), most specific first
    (0xFFFF, 0x0000, "error reset / no error"),
    (0xFFFF, 0x8110, "communication: CAN overrun (frames lost)"),
    (0xFFFF, 0x8120, "communication: CAN in error passive mode"),
    (0xFFFF, 0x8130, "communication: life guard or heartbeat error"),
    (0xFFFF, 0x8140, "communication: recovered from bus off"),
    (0xFFFF, 0x8210, "protocol: PDO not processed due to length error"),
    (0xFFFF, 0x8611, "control: following error"),
    (0xFF00, 0x8100, "communication (CAN)"),
    (0xFF00, 0x8200, "protocol error"),
    (0xFF00, 0x8600, "control (monitoring)"),
    (0xFF00, 0xFF00, "device specific (manufacturer)"),
    (0xF000, 0x1000, "generic error"),
    (0xF000, 0x2000, "current"),
    (0xF000, 0x3000, "voltage"),
    (0xF000, 0x4000, "temperature"),
    (0xF000, 0x5000, "device hardware"),
    (0xF000, 0x6000, "device software"),
    (0xF000, 0x7000, "additional modules"),
    (0xF000, 0x8000, "monitoring"),
    (0xF000, 0x9000, "external error"),
)


def emcy_meaning(code: int) -> str:
    """The CiA 301/402 meaning of an EMCY error code's range (the exact EPOS4 list is maxon's)."""
    for mask, value, meaning in _EMCY_RANGES:
        if code & mask == value:
            return meaning
    return "unknown range"


@dataclass(frozen=True)
class Emcy:
    """One emergency message: raw code always kept, plus the range's meaning."""

    node_id: int
    code: int
    register: int
    manufacturer: bytes
    timestamp_s: float

    @property
    def meaning(self) -> str:
        return emcy_meaning(self.code)

    @property
    def is_reset(self) -> bool:
        return self.code == 0

    def __str__(self) -> str:
        return (f"node {self.node_id}: EMCY 0x{self.code:04X} ({self.meaning}), error register 0x{self.register:02X}, "
                f"manufacturer {self.manufacturer.hex() or '-'}")


def decode_emcy(node_id: int, data: bytes, timestamp_s: float) -> Emcy | None:
    """Decode an EMCY payload; short frames are kept (padded) rather than dropped, < 2 bytes is None."""
    if len(data) < 2:
        return None
    padded = bytes(data) + bytes(max(0, 8 - len(data)))
    code, register = struct.unpack_from("<HB", padded, 0)
    return Emcy(node_id, code, register, padded[3:8], timestamp_s)


class EmcyWatcher:
    """Collects EMCY frames of the given nodes; ``drain()`` hands over what arrived since last time."""

    def __init__(self, network: canopen.Network, node_ids: Iterable[int], clock: Callable[[], float] = time.monotonic):
        self._clock = clock
        self._events: collections.deque[Emcy] = collections.deque(maxlen=256)
        self.history: collections.deque[Emcy] = collections.deque(maxlen=64)
        self._network = network
        self._ids = list(node_ids)
        self.malformed: dict[int, int] = {n: 0 for n in self._ids}  # EMCYs shorter than 8 bytes (kept if >= 2)
        for node_id in self._ids:
            network.subscribe(COB_EMCY + node_id, self._on_emcy)

    def _on_emcy(self, can_id: int, data: bytearray, timestamp: float) -> None:
        node_id = can_id - COB_EMCY
        if len(data) != 8:
            self.malformed[node_id] = self.malformed.get(node_id, 0) + 1
        event = decode_emcy(node_id, bytes(data), self._clock())
        if event is not None:
            self._events.append(event)
            self.history.append(event)

    def drain(self) -> list[Emcy]:
        out: list[Emcy] = []
        while self._events:
            out.append(self._events.popleft())
        return out

    def close(self) -> None:
        for node_id in self._ids:
            self._network.unsubscribe(COB_EMCY + node_id, self._on_emcy)


class HeartbeatWatcher:
    """Heartbeat consumer for several nodes, with a timeout each, and boot-up detection.

    Before ``arm()`` boot-ups are just noted (nodes power up); after it, a boot-up means the node
    rebooted mid-run and is reported as a fault, as is a heartbeat older than the timeout on two
    consecutive checks (one loop period apart): a master that wakes late finds its notifier thread
    behind, and the heartbeat it has not yet read is no reason to stop a trial. The drives' own
    consumers (0x1016) still stop the motors on time if the master really went silent.
    """

    def __init__(self, network: canopen.Network, timeouts_s: dict[int, float],
                 clock: Callable[[], float] = time.monotonic):
        self._network = network
        self._clock = clock
        self.timeouts_s = dict(timeouts_s)
        self.last_s: dict[int, float | None] = {n: None for n in timeouts_s}
        self.state: dict[int, int | None] = {n: None for n in timeouts_s}
        self.bootups: dict[int, int] = {n: 0 for n in timeouts_s}
        self.malformed: dict[int, int] = {n: 0 for n in timeouts_s}  # heartbeats whose DLC is not 1: ignored
        self._lock = threading.Lock()
        self._armed_s: float | None = None
        self._rebooted: set[int] = set()
        self._overdue: set[int] = set()  # overdue at the previous check
        for node_id in timeouts_s:
            network.subscribe(COB_HEARTBEAT + node_id, self._on_heartbeat)

    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        node_id = can_id - COB_HEARTBEAT
        if len(data) != 1:
            with self._lock:
                self.malformed[node_id] = self.malformed.get(node_id, 0) + 1
            return
        now = self._clock()
        value = data[0] & 0x7F
        with self._lock:
            self.last_s[node_id] = now
            self.state[node_id] = value
            if value == 0x00:
                self.bootups[node_id] += 1
                if self._armed_s is not None:
                    self._rebooted.add(node_id)

    def arm(self, now_s: float | None = None) -> None:
        """Start supervising: timeouts count from now, boot-ups from now on are faults."""
        now = self._clock() if now_s is None else now_s
        with self._lock:
            self._armed_s = now
            self._rebooted.clear()
            self._overdue.clear()

    def disarm(self) -> None:
        with self._lock:
            self._armed_s = None

    def check(self, now_s: float) -> list[str]:
        """Faults at ``now_s``: nodes whose heartbeat is overdue (here and at the previous check) and nodes
        that rebooted."""
        faults: list[str] = []
        with self._lock:
            if self._armed_s is None:
                return faults
            for node_id, timeout in self.timeouts_s.items():
                last = self.last_s[node_id]
                since = max(last if last is not None else self._armed_s, self._armed_s)
                if now_s - since <= timeout:
                    self._overdue.discard(node_id)
                elif node_id not in self._overdue:
                    self._overdue.add(node_id)  # confirmed (or not) at the next check
                else:
                    faults.append(f"node {node_id}: heartbeat lost (none for {now_s - since:.3f} s, "
                                  f"timeout {timeout:g} s)")
            for node_id in sorted(self._rebooted):
                faults.append(f"node {node_id}: boot-up received mid-run (the node rebooted)")
        return faults

    def close(self) -> None:
        for node_id in self.timeouts_s:
            self._network.unsubscribe(COB_HEARTBEAT + node_id, self._on_heartbeat)


class MasterHeartbeat:
    """The bench's heartbeat producer, sent from the loop (``poll``) so a hung loop stops sending it."""

    def __init__(self, send: Callable[[int, bytes], None], node_id: int, period_s: float,
                 state: int = NMT_OPERATIONAL):
        self._send = send
        self.cob_id = COB_HEARTBEAT + node_id
        self.period_s = period_s
        self._payload = bytes([state])
        self._next_s: float | None = None

    def poll(self, now_s: float) -> bool:
        """Send the heartbeat when due; True when one went out."""
        if self._next_s is not None and now_s < self._next_s:
            return False
        self._send(self.cob_id, self._payload)
        # keep the phase, but never try to catch up a burst after a stall
        self._next_s = now_s + self.period_s if self._next_s is None or now_s - self._next_s > self.period_s \
            else self._next_s + self.period_s
        return True
