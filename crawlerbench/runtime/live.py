"""The live view: a Rich panel redrawn by its own thread from a snapshot the loop overwrites.

The loop only stores numbers into ``LiveState`` (no formatting, no terminal I/O in the cycle); the
view thread renders at a few Hz. Off when stdout is not a terminal, so CI logs stay clean.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from rich.console import Console
from rich.live import Live
from rich.markup import escape
from rich.table import Table


@dataclass
class LiveState:
    title: str = ""
    total_s: float = 0.0
    elapsed_s: float = 0.0
    reference_rad_s: float = 0.0
    crawler_rate_rad_s: float = 0.0
    crawler_angle_rad: float = 0.0
    drive_state: list[str] = field(default_factory=lambda: ["-", "-", "-"])
    torque_nm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    speed_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    slip: np.ndarray = field(default_factory=lambda: np.zeros(3))
    supervisor: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=bool))
    driven: tuple[bool, bool, bool] = (True, True, True)
    lateness_ms: float = 0.0
    overruns: int = 0
    status: str = "starting"
    drive_states: Callable[[], list[str]] | None = None  # polled by the view thread, not the loop


def render(s: LiveState) -> Table:
    if s.drive_states is not None:
        with contextlib.suppress(Exception):
            s.drive_state = list(s.drive_states())
    table = Table(title=f"{s.title}  [{s.status}]", expand=False)
    table.add_column("drive")
    table.add_column("CiA 402 state")
    table.add_column(escape("torque [Nm]"), justify="right")
    table.add_column(escape("speed [rad/s]"), justify="right")
    table.add_column("slip", justify="right")
    table.add_column("slip ctrl")
    for i in range(3):
        if not s.driven[i]:
            table.add_row(f"{i + 1}", "undriven", "-", f"{s.speed_rad_s[i]:.3f}", "-", "-")
            continue
        table.add_row(
            f"{i + 1}",
            s.drive_state[i],
            f"{s.torque_nm[i]:7.2f}",
            f"{s.speed_rad_s[i]:.3f}",
            f"{s.slip[i]:.3f}",
            "ON" if s.supervisor[i] else "off",
        )
    band = abs(s.crawler_rate_rad_s - s.reference_rad_s) <= 0.2 * abs(s.reference_rad_s)
    table.caption = (
        f"crawler {s.crawler_rate_rad_s:+.4f} rad/s (ref {s.reference_rad_s:.3f}, "
        f"{'in' if band else 'OUT of'} ±20 %)  angle {s.crawler_angle_rad:+.3f} rad   "
        f"lateness {s.lateness_ms:.3f} ms  overruns {s.overruns}   "
        f"{s.elapsed_s:5.1f} / {s.total_s:.1f} s"
    )
    return table


class LiveView:
    """Start/stop a background renderer; a no-op when disabled."""

    def __init__(self, state: LiveState, enabled: bool, refresh_hz: float = 4.0, console: Console | None = None):
        self.state = state
        self.enabled = enabled
        self.period_s = 1.0 / refresh_hz
        self.console = console or Console()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> LiveView:
        if self.enabled:
            self._thread = threading.Thread(target=self._run, name="live-view", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)

    def _run(self) -> None:
        with Live(render(self.state), console=self.console, refresh_per_second=8, transient=False) as live:
            while not self._stop.wait(self.period_s):
                live.update(render(self.state))
            live.update(render(self.state))
