"""An in-process CAN bus that hands each frame to the other ends in the sender's thread.

python-can's ``virtual`` bus queues every frame for a Notifier thread at each end. That is the right
model for real time (the master and the drives run concurrently, as on a wire), but a lock-step trial
pays for it on every cycle: a deep copy per frame and three thread hand-offs (SYNC to the plant, TPDOs
back, the loop woken), about half of the cycle's cost. This bus delivers a frame straight to the
listeners of each other end attached with ``attach`` (a canopen Network's ``MessageListener``, a trace),
so one thread of control runs master → drives → master and the frames on the wire stay the same:
the same CANopen code on both sides, only "which bus is opened" differs (docs/simulator.md).

An end with nothing attached queues its frames for ``recv`` like any python-can bus. Frames are
delivered to each end in the order they were sent by one thread; an exception in a listener is logged
and counted, never raised into the sender (a python-can Notifier does the same for its thread).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Sequence
from typing import Any

import can

INTERFACE = "inprocess"

logger = logging.getLogger(__name__)

_channels: dict[str, tuple[InProcessBus, ...]] = {}
_channels_lock = threading.Lock()


class InProcessBus(can.BusABC):
    """One end of an in-process channel (``interface="inprocess"``); see the module docstring."""

    def __init__(self, channel: str = "inprocess-0", **kwargs: Any) -> None:
        kwargs.pop("bitrate", None)  # no wire, no bit timing: accepted for a uniform BusSettings
        super().__init__(channel=channel, **kwargs)
        self.channel_id = str(channel)
        self.channel_info = f"in-process bus channel {self.channel_id}"
        self.listener_errors = 0
        self._listeners: Sequence[can.Listener] | None = None
        self._queue: queue.SimpleQueue[can.Message] = queue.SimpleQueue()
        self._open = True
        with _channels_lock:
            _channels[self.channel_id] = (*_channels.get(self.channel_id, ()), self)

    def attach(self, listeners: Sequence[can.Listener]) -> None:
        """Deliver this end's frames to ``listeners`` (kept by reference: a listener appended later is
        served too) in the sender's thread, instead of queueing them for ``recv``."""
        self._listeners = listeners

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self._open:
            raise can.CanOperationError("Cannot operate on a closed bus")
        stamp = time.time()
        for end in _channels.get(self.channel_id, ()):
            if end is self or not end._open:
                continue
            copy = can.Message(
                timestamp=stamp, arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
                is_remote_frame=msg.is_remote_frame, is_error_frame=msg.is_error_frame, dlc=msg.dlc,
                data=bytearray(msg.data), channel=self.channel_id, is_rx=True, check=False,
            )
            listeners = end._listeners
            if listeners is None:
                end._queue.put(copy)
                continue
            for listener in listeners:
                try:
                    listener.on_message_received(copy)
                except Exception:  # the sender must not fail for a receiver's bug
                    end.listener_errors += 1
                    logger.exception("in-process bus %s: a listener failed on 0x%03X", self.channel_id,
                                     msg.arbitration_id)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._open:
            raise can.CanOperationError("Cannot operate on a closed bus")
        try:
            return self._queue.get(timeout=timeout), False
        except queue.Empty:
            return None, False

    def shutdown(self) -> None:
        super().shutdown()
        if not self._open:
            return
        self._open = False
        with _channels_lock:
            rest = tuple(b for b in _channels.get(self.channel_id, ()) if b is not self)
            if rest:
                _channels[self.channel_id] = rest
            else:
                _channels.pop(self.channel_id, None)


def connect(network: Any) -> None:
    """Start a canopen Network on its bus: attached in the sender's thread on an in-process bus, else
    ``network.connect()`` (python-can's Notifier thread)."""
    if isinstance(network.bus, InProcessBus):
        network.bus.attach(network.listeners)
    else:
        network.connect()
