"""`crawlerbench replay`: a trace written by `crawlerbench run` arrives frame for frame on a virtual bus.

Timing tolerance: every frame within 50 ms of its recorded offset (divided by --speed) from the first
frame, and the median within 5 ms (time.sleep pacing on a shared machine).
"""

from __future__ import annotations

import os
import time

import can
import numpy as np
import pytest
from identify_helpers import cli_invoke, one_line_error, real_run

from crawlerbench.bus.trace import TraceRecorder


def channel(tag: str) -> str:
    return f"identify-replay-{tag}-{os.getpid()}-{time.monotonic_ns()}"


def recorded(path) -> list[can.Message]:
    with can.LogReader(str(path)) as reader:
        return [m for m in reader if not m.is_error_frame]


def replay_and_receive(trace, speed: float) -> tuple[list[can.Message], list[can.Message]]:
    ch = channel("rx")
    rx = can.Bus(interface="virtual", channel=ch)
    try:
        code, _, stderr = cli_invoke("replay", str(trace), "-i", "virtual", "-c", ch, "--speed", str(speed))
        assert code == 0, stderr
        got = []
        while (m := rx.recv(timeout=0.2)) is not None:
            got.append(m)
    finally:
        rx.shutdown()
    return recorded(trace), got


def check_frames_and_timing(want: list[can.Message], got: list[can.Message], speed: float) -> None:
    assert len(got) == len(want)
    for a, b in zip(want, got, strict=True):
        assert (b.arbitration_id, bytes(b.data), b.is_extended_id, b.is_remote_frame, b.dlc) == \
               (a.arbitration_id, bytes(a.data), a.is_extended_id, a.is_remote_frame, a.dlc)
    t_want = (np.array([m.timestamp for m in want]) - want[0].timestamp) / speed
    t_got = np.array([m.timestamp for m in got]) - got[0].timestamp
    err = np.abs(t_got - t_want)
    assert float(np.median(err)) < 0.005, float(np.median(err))
    assert float(err.max()) < 0.050, float(err.max())


@pytest.fixture(scope="module")
def run_trace(tmp_path_factory):
    run = real_run(tmp_path_factory.mktemp("trace") / "run", "step-validation", seed=2)
    return run / "trace.log"


def test_trace_from_run_is_received_frame_for_frame(run_trace):
    want, got = replay_and_receive(run_trace, speed=1.0)
    assert len(want) > 1000  # SYNC, PDOs, IMU, heartbeats of 500 cycles
    check_frames_and_timing(want, got, 1.0)


def test_speed_scales_the_recorded_time_base(tmp_path):
    path = tmp_path / "synthetic.log"
    rec = TraceRecorder(path, channel="can0")
    t0 = 1_700_000_000.0
    for k in range(12):
        rec.on_message_received(can.Message(timestamp=t0 + 0.1 * k, arbitration_id=0x180 + k,
                                            data=bytes([k, 0xA5, k ^ 0xFF]), is_extended_id=False))
    rec.on_message_received(can.Message(timestamp=t0 + 1.2, arbitration_id=0x1ABCDE, data=b"\x01",
                                        is_extended_id=True))
    rec.stop()
    want, got = replay_and_receive(path, speed=2.0)
    check_frames_and_timing(want, got, 2.0)
    span = got[-1].timestamp - got[0].timestamp
    assert span == pytest.approx(0.6, abs=0.03)


def test_unreadable_or_missing_trace_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.log"
    bad.write_text("this is not a candump line\n(1.0) can0 12#zz\n")
    code, _, stderr = cli_invoke("replay", str(bad), "-i", "virtual", "-c", channel("bad"))
    assert code == 2
    assert "bad.log" in one_line_error(stderr)
    code, _, stderr = cli_invoke("replay", str(tmp_path / "none.log"), "-i", "virtual", "-c", channel("none"))
    assert code == 2
    assert "no such file" in one_line_error(stderr)
    other = tmp_path / "trace.xyz"
    other.write_text("x")
    code, _, stderr = cli_invoke("replay", str(other), "-i", "virtual", "-c", channel("xyz"))
    assert code == 2
    assert "trace.xyz" in one_line_error(stderr)
    empty = tmp_path / "empty.log"
    empty.write_text("")
    code, _, stderr = cli_invoke("replay", str(empty), "-i", "virtual", "-c", channel("empty"))
    assert code == 2
    assert "found none" in one_line_error(stderr)


def test_bad_speed_and_unopenable_bus(run_trace):
    code, _, stderr = cli_invoke("replay", str(run_trace), "-i", "virtual", "-c", channel("s"), "--speed", "0")
    assert code == 2
    assert "--speed" in one_line_error(stderr)
    code, _, stderr = cli_invoke("replay", str(run_trace), "-i", "no-such-interface", "-c", "x")
    assert code == 3
    assert "cannot open CAN bus" in one_line_error(stderr)
