"""Send signals to this process at moments a simulated plant shows (a pulse on, a quick-stop ramp running).

The CLI runs in-process (CliRunner) on python-can's virtual bus, so the signal reaches the command's own
handler, as Ctrl-C or a SIGTERM from a supervisor reaches the real command.
"""

from __future__ import annotations

import os
import signal
import time

from crawlerbench.sim.plant import SimulatedPlant


def signal_when(plant: SimulatedPlant, signals: list[tuple[signal.Signals, str]], seen: list[str]) -> None:
    """Send each signal to this process once the plant shows its condition: 'torque' (node 5 applies
    torque: the pulse is on), 'stopping' (node 5 is in its quick-stop ramp)."""
    drive = plant.drives[5]
    for signum, when in signals:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            state = drive.status().state.name
            if (when == "torque" and drive.applied_torque_nm != 0.0) or (
                    when == "stopping" and state == "QUICK_STOP_ACTIVE"):
                seen.append(f"{signum.name} at {when}")
                os.kill(os.getpid(), signum)
                break
            time.sleep(0.002)
