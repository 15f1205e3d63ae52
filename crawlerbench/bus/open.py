"""Opening a python-can bus, with every failure turned into one line that says what to do."""

from __future__ import annotations

import errno

import can

from ..errors import BusError
from .inprocess import INTERFACE, InProcessBus
from .settings import BusSettings


class BusOpenError(BusError):
    """The CAN bus cannot be opened; the message is one line naming interface, channel and cause."""


def _explain(settings: BusSettings, exc: BaseException) -> str:
    where = f"cannot open CAN bus -i {settings.interface} -c {settings.channel}"
    code = getattr(exc, "errno", None)
    if code is None and isinstance(exc.__cause__, OSError):
        code = exc.__cause__.errno
    if code == errno.EAFNOSUPPORT:
        return f"{where}: this kernel has no SocketCAN support (socket.AF_CAN: errno 97, address family not " \
               "supported); use a host with the can/vcan modules, or -i virtual for an in-process bus"
    if code == errno.ENODEV:
        return f"{where}: no such network interface (errno 19); check `ip link` for CAN interfaces"
    if code == errno.ENETDOWN:
        return f"{where}: the interface is down (errno 100); `ip link set {settings.channel} up`"
    if code in (errno.EPERM, errno.EACCES):
        return f"{where}: permission denied (errno {code})"
    if isinstance(exc, can.exceptions.CanInterfaceNotImplementedError):
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return f"{where}: interface not available: {first}"
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"{where}: {text}"


def open_bus(settings: BusSettings) -> can.BusABC:
    """A connected python-can bus for ``settings``, or ``BusOpenError`` with a one-line reason."""
    try:
        if settings.interface == INTERFACE:
            kwargs = settings.bus_kwargs()
            del kwargs["interface"]
            return InProcessBus(**kwargs)
        return can.Bus(**settings.bus_kwargs())
    except (can.CanError, OSError, ValueError, TypeError, ImportError, NotImplementedError) as exc:
        raise BusOpenError(_explain(settings, exc)) from exc
