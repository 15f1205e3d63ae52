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

pytestmark = pytest.mark.vcan


@pytest.mark.timeout(900)
def test_first_day_on_a_different_robot_over_vcan(vcan_channel: str, tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(FLOW), str(tmp_path), "socketcan", vcan_channel],
                          capture_output=True, text=True, timeout=850)
    assert proc.returncode == 0, proc.stderr[-2000:]
    check_flow(json.loads((tmp_path / "result.json").read_text()), tmp_path, echoes_own_frames=True)
