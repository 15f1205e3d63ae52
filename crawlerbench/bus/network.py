"""A canopen Network on a bus opened with the users' conventions, with an optional trace.

There is exactly one python-can Notifier per bus (the network's; none on the in-process lock-step bus,
which calls the same listeners in the sender's thread); the trace recorder is one of its listeners and
every frame the master sends goes through ``send_message``, so the trace holds both directions.
"""

from __future__ import annotations

from pathlib import Path

import can
import canopen

from .inprocess import connect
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
        # the bus hands back the master's own frames once they are on the wire (SocketCAN's
        # receive_own_messages): the bench uses them to confirm frame order; the trace must not hold them twice
        self.echoes_own = bool(settings is not None and settings.extra.get("receive_own_messages"))
        self.sent_ids: set[int] = set()  # every COB-ID this master has produced (CANopen: one producer per ID)
        if trace is not None:
            trace.skip = self.is_own_echo
            self.listeners.append(trace)

    def is_own_echo(self, msg: can.Message) -> bool:
        """A received frame that is the bus's echo of one the master sent: its COB-ID is one the master
        produces. python-can cannot tell the echo apart otherwise (on vcan0 every frame is "local")."""
        return self.echoes_own and msg.arbitration_id in self.sent_ids

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        """Trace the frame, then send it: its answers may be traced before send() returns (always on the
        in-process bus, which runs the receivers inside send(); on a fast wire too), and a frame must stand
        before its answers. A send that raises leaves the attempt in the trace; the caller gets the error."""
        self.sent_ids.add(can_id)
        if self.trace is not None:
            self.trace.record_tx(can_id, bytes(data), remote)
        super().send_message(can_id, data, remote)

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
