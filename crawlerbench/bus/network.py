"""A canopen Network on a bus opened with the users' conventions, with an optional trace.

There is exactly one python-can Notifier per bus (the network's; none on the in-process lock-step bus,
which calls the same listeners in the sender's thread); the trace recorder is one of its listeners and
every frame the master sends goes through ``send_message``, so the trace holds both directions.
"""

from __future__ import annotations

from pathlib import Path

import can
import canopen

from .inprocess import InProcessBus, connect
from .open import open_bus
from .settings import BusSettings
from .trace import TraceRecorder


class BenchNetwork(canopen.Network):
    """canopen.Network that traces what it sends and stops its notifier promptly."""

    NOTIFIER_CYCLE = 0.05  # the notifier thread notices a shutdown within this many seconds

    def __init__(self, bus: can.BusABC, settings: BusSettings | None = None, trace: TraceRecorder | None = None):
        super().__init__(bus)
        self.settings = settings
        self.trace = trace
        # the in-process bus runs the receivers, and so their answers, inside send(): trace the frame first
        self._answers_inside_send = isinstance(bus, InProcessBus)
        if trace is not None:
            self.listeners.append(trace)

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        if self.trace is not None and self._answers_inside_send:
            self.trace.record_tx(can_id, bytes(data), remote)
            super().send_message(can_id, data, remote)
            return
        super().send_message(can_id, data, remote)
        if self.trace is not None:
            self.trace.record_tx(can_id, bytes(data), remote)

    def disconnect(self) -> None:
        try:
            super().disconnect()
        finally:
            if self.trace is not None:
                self.trace.stop()


def connect_network(settings: BusSettings, trace_path: str | Path | None = None) -> BenchNetwork:
    """Open the bus (``BusOpenError`` on failure), start the network's notifier, attach a trace."""
    bus = open_bus(settings)
    try:
        trace = TraceRecorder(trace_path, channel=settings.channel) if trace_path is not None else None
    except Exception:
        bus.shutdown()
        raise
    net = BenchNetwork(bus, settings, trace)
    connect(net)
    return net
