"""bus layer: opening a python-can bus with the users' conventions (-i/-c/-b, env, config files); traces."""

from .network import BenchNetwork, connect_network
from .open import BusOpenError, open_bus
from .settings import BusSettings, BusSettingsError, resolve_bus_settings
from .trace import TraceError, TraceRecorder, trace_path

__all__ = [
    "BenchNetwork",
    "BusOpenError",
    "BusSettings",
    "BusSettingsError",
    "TraceError",
    "TraceRecorder",
    "connect_network",
    "open_bus",
    "resolve_bus_settings",
    "trace_path",
]
