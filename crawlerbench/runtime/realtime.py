"""Best-effort real-time settings for the loop thread: SCHED_FIFO, CPU affinity, a frozen GC.

Each is attempted and recorded; none is required. A bench on a laptop without privileges still
runs, with a warning, and the trial record says what the loop actually got.
"""

from __future__ import annotations

import contextlib
import gc
import os
from dataclasses import asdict, dataclass, field


@dataclass
class SchedulerInfo:
    policy: str = "SCHED_OTHER"
    priority: int = 0
    cpus: list[int] = field(default_factory=list)
    gc_frozen: bool = False
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


def apply_realtime(priority: int = 50, cpu: int | None = None, want_fifo: bool = True) -> SchedulerInfo:
    """Apply what is permitted to the calling thread; never raise."""
    info = SchedulerInfo()
    if want_fifo and hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            info.policy, info.priority = "SCHED_FIFO", priority
        except (PermissionError, OSError) as exc:
            info.warnings.append(f"SCHED_FIFO not permitted ({exc.strerror or exc}); running SCHED_OTHER")
    if hasattr(os, "sched_getaffinity"):
        try:
            if cpu is not None:
                os.sched_setaffinity(0, {cpu})
            info.cpus = sorted(os.sched_getaffinity(0))
        except OSError as exc:
            info.warnings.append(f"CPU affinity not set ({exc.strerror or exc})")
            info.cpus = sorted(os.sched_getaffinity(0))
    gc.collect()
    gc.freeze()
    info.gc_frozen = True
    return info


def restore_normal() -> None:
    """Back to SCHED_OTHER for the shutdown path (writing files must not starve the system)."""
    if hasattr(os, "sched_setscheduler"):
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    gc.unfreeze()
