"""bus layer: opening a python-can bus with the users' conventions (-i/-c/-b, env, config files); traces."""

from .network import BenchNetwork, connect_network
from .open import BusOpenError, open_bus
from .pacing import BusSendError, retry_on_full_queue, send_paced
from .settings import BusSettings, BusSettingsError, resolve_bus_settings
from .trace import TraceError, TraceRecorder, trace_path

__all__ = [
    "BenchNetwork",
    "BusOpenError",
    "BusSendError",
    "BusSettings",
    "BusSettingsError",
    "TraceError",
    "TraceRecorder",
    "connect_network",
    "open_bus",
    "resolve_bus_settings",
    "retry_on_full_queue",
    "send_paced",
    "trace_path",
]
