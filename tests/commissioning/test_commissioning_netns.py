"""Acceptance (issue 13): a first day on a robot that differs from the built-in profile, cross-process.

The simulated robot (`crawlerbench plant`) has other drive data, a mirrored drivetrain, an inverted
drive polarity and another IMU framing among decoy frames. `commission`, `jog` and `imu-sniff` write a
profile from what they find; `run --plant hw` with that profile then passes. Every process talks over
python-can's udp_multicast inside a private network namespace this test makes (`unshare -n`, lo only,
multicast routed on lo): flow.py checks that only lo exists before anything is sent. Skips with the
reason where no namespace can be made.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

FLOW = Path(__file__).with_name("flow.py")
GROUP = "239.74.163.13"
NETNS = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\""


def _netns_unusable() -> str | None:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "no unshare/ip: cannot make a private network namespace"
    probe = subprocess.run(["unshare", "-n", "sh", "-c", NETNS, "netns", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"cannot make a private network namespace here: {probe.stderr.strip()[:200]}"
    try:
        import msgpack  # noqa: F401  (python-can's udp_multicast needs it)
    except ImportError:
        return "msgpack missing: python-can's udp_multicast interface needs it"
    return None


def check_flow(result: dict, work: Path, echoes_own_frames: bool = False) -> None:
    """What a user relies on after the first day: each tool found what differs, the trial passed.
    On SocketCAN (``echoes_own_frames``) the record confirms each cycle's RPDOs were on the wire before
    its SYNC; on udp_multicast it says that order was not checked."""
    assert result["commission"]["rc"] == 0, result["commission"]
    drive = yaml.safe_load((work / "p1.yaml").read_text())["can"]["drive"]
    assert drive["nominal_current_ma"]["value"] == 3000 and drive["motor_rated_torque_unm"]["value"] == 90000
    assert drive["nominal_current_ma"]["source"].startswith("drive: read from node 5 on ")
    jog = json.loads(result["jog"]["stdout"])
    assert result["jog"]["rc"] == 1, result["jog"]  # drivetrain 2 disagrees with the built-in profile
    assert {r["drivetrain"]: r["measured_direction"] for r in jog["results"]} == {1: 1, 2: -1, 3: 1}
    assert {r["drivetrain"]: r["polarity"] for r in jog["results"]}[3] == 1
    assert result["imu_sniff"]["rc"] == 0, result["imu_sniff"]
    imu = yaml.safe_load((work / "p3.yaml").read_text())["can"]["imu"]
    assert (imu["can_id"], imu["dtype"], imu["byte_order"], imu["byte_offset"], imu["sign"]) == (
        0x2A1, "int32", "big", 4, -1)
    assert imu["scale"] == pytest.approx(2e-6, rel=0.03)  # from a 4 s jog at 0.75 of the limit: ±1 % seen
    assert result["jog_again"]["rc"] == 0, result["jog_again"]  # the written profile agrees with the robot
    assert result["run"]["rc"] == 0, result["run"]
    record = json.loads((work / "runs/first-trial/record.json").read_text())
    assert record["stop_reason"] == "completed" and record["verdict"] == "pass", record.get("verdict_detail")
    assert all(record["safe_stop"]["confirmed"].values()), record["safe_stop"]
    ramps = record["safe_stop"]["ramp_s"]  # JSON keys: the node IDs as text
    assert set(ramps) == {"5", "6", "7"} and all(v is not None for v in ramps.values()), ramps
    order = record["bench"]["rpdo_order"]
    if echoes_own_frames:
        assert order["checked"] is True and order["cycles"] >= 0.9 * record["cycles"] > 0, (order, record["cycles"])
    else:
        assert order["checked"] is False and "not confirmed" in order["why"], order


@pytest.mark.timeout(900)
def test_first_day_on_a_different_robot_over_udp_multicast_in_a_private_namespace(tmp_path: Path) -> None:
    reason = _netns_unusable()
    if reason:
        pytest.skip(reason)
    proc = subprocess.run(["unshare", "-n", "sh", "-c", NETNS, "netns", sys.executable, str(FLOW), str(tmp_path),
                           "udp_multicast", GROUP], capture_output=True, text=True, timeout=850)
    result = json.loads((tmp_path / "result.json").read_text())
    assert proc.returncode == 0 and result["interfaces"] == ["lo"], (proc.returncode, proc.stderr[-2000:], result)
    check_flow(result, tmp_path)
