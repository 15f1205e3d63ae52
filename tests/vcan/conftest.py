"""The vcan tier: tests marked ``vcan`` need a real SocketCAN ``vcan0``.

They are collected by the normal suite (``make test``, plain ``pytest``) and skip there with a clear
reason when no vcan0 is usable (this project's machines: the kernel has no CAN at all), so they run
exactly once: in ``make test-vcan`` (scripts/vcan-vm), which gives them a vcan0, directly or in a VM.
On a machine that has vcan0 they simply run in the normal suite too.

``CRAWLERBENCH_REQUIRE_VCAN=1`` (set by scripts/vcan-vm) turns the skip into a failure, so a tier whose
vcan0 setup broke cannot pass by skipping everything. ``CRAWLERBENCH_VCAN_CHANNEL`` picks another
interface (default vcan0).
"""

from __future__ import annotations

import errno
import functools
import os
import socket
from pathlib import Path

import pytest

CHANNEL = os.environ.get("CRAWLERBENCH_VCAN_CHANNEL", "vcan0")
MAKE_HINT = "run `make test-vcan`"


@functools.cache
def vcan_unusable_reason(channel: str = CHANNEL) -> str | None:
    """None when ``channel`` is a SocketCAN interface that is up; else why not (the skip reason)."""
    if not hasattr(socket, "AF_CAN"):
        return f"no {channel}: this platform has no SocketCAN (socket.AF_CAN missing); {MAKE_HINT}"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as e:
        if e.errno == errno.EAFNOSUPPORT:
            return f"no {channel}: the kernel has no CAN (AF_CAN errno {e.errno}); {MAKE_HINT}"
        return f"no {channel}: cannot open a CAN_RAW socket ({e}); {MAKE_HINT}"
    try:
        s.bind((channel,))
    except OSError as e:
        if e.errno == errno.ENODEV:
            return (
                f"no {channel}: the kernel has CAN but no {channel} interface; create it with "
                f"`sudo ip link add dev {channel} type vcan && sudo ip link set up {channel}`, or {MAKE_HINT}"
            )
        return f"no {channel}: cannot bind a CAN_RAW socket to it ({e}); {MAKE_HINT}"
    finally:
        s.close()
    try:
        flags = int(Path(f"/sys/class/net/{channel}/flags").read_text(), 16)
    except (OSError, ValueError):
        flags = 1  # cannot tell: let the tests try
    if not flags & 0x1:  # IFF_UP
        return f"{channel} exists but is down: `sudo ip link set up {channel}`, or {MAKE_HINT}"
    return None


@pytest.fixture(scope="session")
def vcan_channel() -> str:
    """The usable vcan interface's name; skips (or fails, under CRAWLERBENCH_REQUIRE_VCAN=1) otherwise."""
    reason = vcan_unusable_reason(CHANNEL)
    if reason is not None:
        if os.environ.get("CRAWLERBENCH_REQUIRE_VCAN") == "1":
            pytest.fail(f"CRAWLERBENCH_REQUIRE_VCAN=1 but {reason}", pytrace=False)
        pytest.skip(reason)
    return CHANNEL


@pytest.fixture(autouse=True)
def _vcan_gate(request: pytest.FixtureRequest) -> None:
    """Every test marked ``vcan`` under tests/vcan gets the skip/fail logic, even without the fixture."""
    if request.node.get_closest_marker("vcan") is not None:
        request.getfixturevalue("vcan_channel")
