"""The trace recorder: readable by can.LogReader, both directions, and never fatal to the notifier."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from crawlerbench.bus import TraceError, TraceRecorder


@pytest.mark.parametrize("suffix", [".log", ".blf", ".asc"])
def test_rx_and_tx_frames_round_trip(tmp_path: Path, suffix: str) -> None:
    rec = TraceRecorder(tmp_path / f"t{suffix}", channel="vcan0")
    # a channel name ending in digits would overflow the BLF channel field: it must not matter
    rec.on_message_received(can.Message(arbitration_id=0x185, data=b"\x37\x12\x0a\x00\x00", channel="bench-987654321"))
    rec.record_tx(0x080, b"")
    rec.record_tx(0x205, b"\x0f\x00\xee\x00\x0a")
    # python-can's SocketCAN calls a frame from another socket on this host (all of vcan0) "not rx"
    rec.on_message_received(can.Message(arbitration_id=0x285, data=b"\x00" * 8, is_rx=False))
    rec.stop()
    assert rec.error is None and rec.frames == 4
    msgs = list(can.LogReader(str(rec.path)))
    assert [(m.arbitration_id, bytes(m.data)) for m in msgs] == [
        (0x185, b"\x37\x12\x0a\x00\x00"), (0x080, b""), (0x205, b"\x0f\x00\xee\x00\x0a"), (0x285, b"\x00" * 8)]
    if suffix in (".log", ".blf"):
        assert [m.is_rx for m in msgs] == [True, False, False, True]  # received, sent, sent, received


class _Broken:
    def on_message_received(self, msg: can.Message) -> None:
        raise OSError(28, "No space left on device")

    def stop(self) -> None:
        pass


def test_writer_failure_stops_the_trace_not_the_notifier(tmp_path: Path) -> None:
    rec = TraceRecorder(tmp_path / "t.log")
    rec.record_tx(0x80, b"")
    real = rec._writer
    rec._writer = _Broken()  # type: ignore[assignment]
    rec.on_message_received(can.Message(arbitration_id=1))  # must not raise on the notifier thread
    assert rec.error is not None and "trace stopped after 1 frames" in rec.error
    rec.on_message_received(can.Message(arbitration_id=2))
    assert rec.frames == 1
    real.stop()


def test_unwritable_trace_is_a_trace_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(TraceError, match="cannot write trace"):
        TraceRecorder(blocker / "sub" / "t.log")
