"""Raw CAN traces through python-can's writers: candump ``.log`` by default, ``.blf`` / ``.asc`` by suffix.

The recorder is a listener on the network's one Notifier (received frames) and is also told about
every frame the master sends (``record_tx``), because a bus does not hand its own frames back to its
listeners. A lock serialises the two threads that write to it.
"""

from __future__ import annotations

import copy
import threading
import time
from collections.abc import Callable
from pathlib import Path

import can

from ..errors import InputError

TRACE_SUFFIXES = (".log", ".blf", ".asc")


class TraceError(InputError, ValueError):
    """A trace path python-can cannot write (unknown suffix, unwritable directory)."""


def trace_path(path: str | Path) -> Path:
    """The path with ``.log`` appended when it has no suffix; an unsupported suffix is an error."""
    p = Path(path)
    if not p.suffix:
        return p.with_suffix(".log")
    if p.suffix.lower() not in TRACE_SUFFIXES:
        raise TraceError(f"{p}: trace suffix {p.suffix!r} not supported: expected one of {', '.join(TRACE_SUFFIXES)}")
    return p


class TraceRecorder(can.Listener):
    """Writes received and sent frames to one python-can log file."""

    def __init__(self, path: str | Path, channel: str = "can0"):
        self.path = trace_path(path)
        kwargs = {"channel": channel} if self.path.suffix.lower() == ".log" else {}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = can.Logger(str(self.path), **kwargs)
        except OSError as exc:
            raise TraceError(f"{self.path}: cannot write trace: {exc.strerror}") from None
        # BLF/ASC writers turn a channel *name* into a number (trailing digits): drop the name
        self._drop_channel = self.path.suffix.lower() != ".log"
        self._lock = threading.Lock()
        self._closed = False
        self.skip: Callable[[can.Message], bool] | None = None  # the network's own-echo test (bus/network.py)
        self.frames = 0
        self.error: str | None = None

    def on_message_received(self, msg: can.Message) -> None:
        """Write one received frame; a writer failure stops the trace (``error``), never the bus's notifier.

        Marked received (``R``) whatever python-can says: its SocketCAN backend calls a frame from another
        socket on this host (every frame on vcan0, or a second process on can0) "sent", because the kernel
        flags local origin; the master's own frames come through ``record_tx`` instead (their echo, where
        the bus gives one, is skipped)."""
        if self.skip is not None and self.skip(msg):
            return
        if not msg.is_rx or (self._drop_channel and msg.channel is not None):
            msg = copy.copy(msg)
            msg.is_rx = True
            if self._drop_channel:
                msg.channel = None
        self._write(msg)

    def record_tx(self, can_id: int, data: bytes, remote: bool = False) -> None:
        """Write one frame the master sends (``T``)."""
        self._write(can.Message(
            timestamp=time.time(), arbitration_id=can_id, data=data, is_extended_id=can_id > 0x7FF,
            is_remote_frame=remote, is_rx=False,
        ))

    def _write(self, msg: can.Message) -> None:
        with self._lock:
            if self._closed:
                return
            try:
                self._writer.on_message_received(msg)
                self.frames += 1
            except Exception as exc:  # a dead notifier thread would silence the whole bench
                self.error = f"{self.path}: trace stopped after {self.frames} frames: {exc}"
                self._closed = True

    def stop(self) -> None:
        """Flush and close the file; a failure (full disk, file-size limit) is kept in ``error``, not raised:
        the bench is stopping and must finish its safe stop and record."""
        with self._lock:
            if self._closed and self.error is None:
                return
            self._closed = True
            try:
                self._writer.stop()
            except Exception as exc:
                self.error = self.error or f"{self.path}: trace not closed after {self.frames} frames: {exc}"
