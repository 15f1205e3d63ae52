"""A session's trace opens with can.LogReader and holds SYNC, RPDO, TPDO and heartbeat frames."""

from __future__ import annotations

import time
from pathlib import Path

import can
import pytest

from crawlerbench.bus import TraceError, trace_path

pytestmark = pytest.mark.timeout(20)


@pytest.mark.parametrize("suffix", [".log", ".blf", ".asc"])
def test_trace_holds_both_directions_with_the_right_cob_ids(make_peers, make_bench, tmp_path: Path,
                                                            suffix: str) -> None:
    make_peers()
    path = tmp_path / f"session{suffix}"
    bench = make_bench("3wd", trace_path=path)
    bench.bring_up()
    for _ in range(5):
        bench.cycle([5.0, 5.0, 5.0])
        time.sleep(bench.period_s)
    bench.safe_stop()
    bench.close()
    msgs = list(can.LogReader(str(path)))
    ids = {m.arbitration_id for m in msgs}
    assert 0x080 in ids  # SYNC
    assert {0x205, 0x206, 0x207} <= ids  # RPDO1 out
    assert {0x185, 0x186, 0x187, 0x285, 0x286, 0x287} <= ids  # TPDO1/2 in
    assert {0x605, 0x585, 0x701, 0x1F8} <= ids  # SDO, master heartbeat, IMU
    syncs = [m for m in msgs if m.arbitration_id == 0x080]
    assert all(m.dlc == 0 for m in syncs)  # EPOS4 consumes SYNC without a counter
    rpdo = [m for m in msgs if m.arbitration_id == 0x205]
    assert all(m.dlc == 5 for m in rpdo) and any(m.data[2:4] == (119).to_bytes(2, "little") for m in rpdo)
    if suffix == ".log":
        text = path.read_text()
        assert " 080# T" in text and " 185#" in text  # candump: SYNC sent (T), empty; TPDO received
        assert any(not m.is_rx for m in syncs) and any(m.is_rx for m in msgs if m.arbitration_id == 0x185)


def test_trace_suffixes() -> None:
    assert trace_path("run").suffix == ".log"
    assert trace_path("run.BLF").suffix == ".BLF"
    with pytest.raises(TraceError, match=r"'\.txt' not supported: expected one of \.log, \.blf, \.asc"):
        trace_path("run.txt")
