"""Acceptance (issue 13) on vcan0: the commissioning flow of tests/commissioning over SocketCAN.

The same separate processes (plant, commission, jog, imu-sniff, run --plant hw) as the namespace test,
through the kernel's CAN path instead of udp_multicast.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "commissioning"))
from test_commissioning_netns import FLOW, check_flow
from test_vcan_bench import IN_VM, PLANT_TICK_MS, RATE_HZ, REALTIME_ARGS

# In the emulated VM (docs/ci.md): the robot's loop at RATE_HZ against a lock-step plant, as the tier's other
# trials; each command's start-up alone takes ~30 s there, so a step gets more time.
VM_ARGS = ["--rate-hz", str(RATE_HZ), "--plant-arg=--fast", f"--plant-arg=--tick-ms={PLANT_TICK_MS}",
           *(f"--run-arg={a}" for a in REALTIME_ARGS), "--step-timeout-s", "400"] if IN_VM else []

pytestmark = pytest.mark.vcan


@pytest.mark.timeout(1500)
def test_first_day_on_a_different_robot_over_vcan(vcan_channel: str, tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(FLOW), str(tmp_path), "socketcan", vcan_channel, *VM_ARGS],
                          capture_output=True, text=True, timeout=1450)
    assert proc.returncode == 0, proc.stderr[-2000:]
    check_flow(json.loads((tmp_path / "result.json").read_text()), tmp_path, echoes_own_frames=True)
