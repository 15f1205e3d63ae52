"""The trace checker on synthetic traces (runs on any host: no bus).

A conforming trace passes; a deliberately broken master (wrong COB-ID, wrong DLC, wrong SYNC period,
duplicate PDOs) is reported, which is what makes the vcan tier fail when the master regresses.
"""

from __future__ import annotations

from dataclasses import replace

import can
import pytest

from crawlerbench.protocol import trace_check
from crawlerbench.protocol.trace_check import TracePlan, check_trace, check_trace_file

NODES = (5, 6, 7)
IMU_ID = 0x180 + 120
T = 0.02  # 50 Hz loop
PLAN = TracePlan(
    node_ids=NODES, sync_period_s=T, imu_id=IMU_ID, imu_dlc=4, sync_jitter=0.5, extra_ids=frozenset({0x701})
)


def bench_trace(
    cycles: int = 50,
    *,
    period: float = T,
    rpdo_base: int = 0x200,
    rpdo_dlc: int = 5,
    sync_dlc: int = 0,
    tpdo2_twice_at: int | None = None,
    t0: float = 1000.0,
) -> list[can.Message]:
    """What master + plant put on the wire in lock-step: SYNC, the drives' TPDOs, the master's RPDOs, IMU."""
    msgs: list[can.Message] = []

    def add(t: float, cob: int, dlc: int) -> None:
        msgs.append(can.Message(timestamp=t, arbitration_id=cob, is_extended_id=False, dlc=dlc, data=bytes(dlc)))

    add(t0 - 0.5, 0x000, 2)  # NMT start all
    for k in range(cycles):
        t = t0 + k * period
        add(t, 0x080, sync_dlc)
        for j, n in enumerate(NODES):
            add(t + 0.0002 + j * 1e-4, 0x180 + n, 5)
            add(t + 0.0003 + j * 1e-4, 0x280 + n, 8)
            if tpdo2_twice_at == k:
                add(t + 0.0004 + j * 1e-4, 0x280 + n, 8)
        if k % 2 == 0:
            add(t + 0.001, IMU_ID, 4)
        for j, n in enumerate(NODES):
            add(t + 0.002 + j * 1e-4, rpdo_base + n, rpdo_dlc)
        if k % 25 == 0:
            add(t + 0.003, 0x701, 1)  # the master's heartbeat (an extra id in the plan)
            for n in NODES:
                add(t + 0.004, 0x700 + n, 1)
    msgs.sort(key=lambda m: m.timestamp)  # stable: frames in the order they hit the wire
    return msgs


def test_conforming_trace_has_no_violations():
    assert check_trace(bench_trace(), PLAN) == []


def test_pdo_per_sync_conforming():
    plan = TracePlan(node_ids=NODES, sync_period_s=T, imu_id=IMU_ID, pdo_per_sync=True, extra_ids=frozenset({0x701}))
    assert check_trace(bench_trace(), plan) == []


def test_broken_master_wrong_cob_id_is_reported():
    # the master maps its command to RPDO2 (0x300+n) instead of RPDO1 (0x200+n)
    v = check_trace(bench_trace(rpdo_base=0x300), PLAN)
    text = "\n".join(v)
    assert "unexpected COB-ID 0x305" in text
    for n in NODES:
        assert f"no RPDO1 of node {n} (0x{0x200 + n:03X}) in the trace" in text
    # 150 wrong frames: the first few listed, the rest counted
    assert any("more id violations (150 in all)" in s for s in v)


def test_broken_master_wrong_dlc_is_reported():
    v = check_trace(bench_trace(rpdo_dlc=4), PLAN)
    assert any("RPDO1 of node 5 (0x205) has DLC 4, expected 5" in s for s in v), v
    assert not any("unexpected" in s for s in v)


def test_sync_with_counter_byte_is_reported():
    v = check_trace(bench_trace(sync_dlc=1), PLAN)
    assert any("SYNC (0x080) has DLC 1, expected 0" in s for s in v), v


def test_broken_master_wrong_sync_period_is_reported():
    v = check_trace(bench_trace(period=0.025), PLAN)
    assert any("mean SYNC period 25.000 ms over 49 intervals, expected 20.000 ms" in s for s in v), v


def test_sync_jitter_is_reported_even_when_the_mean_is_right():
    msgs = bench_trace(cycles=10)
    syncs = [m for m in msgs if m.arbitration_id == 0x080]
    syncs[5].timestamp += 0.015  # one interval 35 ms, the next 5 ms: the mean stays 20 ms
    msgs.sort(key=lambda m: m.timestamp)
    v = check_trace(msgs, PLAN)
    assert len(v) == 1 and "2 of 9 SYNC intervals outside 10.000..30.000 ms; worst " in v[0], v


def test_duplicate_pdo_in_a_cycle_is_reported_when_asked():
    plan = TracePlan(node_ids=NODES, sync_period_s=T, imu_id=IMU_ID, pdo_per_sync=True, extra_ids=frozenset({0x701}))
    v = check_trace(bench_trace(tpdo2_twice_at=3), plan)
    assert len(v) == 3 and all("TPDO2 of node" in s and "seen 2 times, expected exactly once" in s for s in v), v
    assert check_trace(bench_trace(tpdo2_twice_at=3), PLAN) == []  # not asked: not a violation


def test_unplanned_node_heartbeat_and_extended_ids_and_error_frames():
    msgs = bench_trace(cycles=5)
    t = msgs[-1].timestamp
    msgs += [
        can.Message(timestamp=t + 0.001, arbitration_id=0x708, is_extended_id=False, dlc=1, data=b"\x05"),
        can.Message(timestamp=t + 0.002, arbitration_id=0x205, is_extended_id=True, dlc=5, data=bytes(5)),
        can.Message(timestamp=t + 0.003, arbitration_id=0x0, is_error_frame=True),
        can.Message(timestamp=t + 0.004, arbitration_id=0x185, is_extended_id=False, is_remote_frame=True, dlc=5),
    ]
    v = "\n".join(check_trace(msgs, PLAN))
    assert "unexpected COB-ID 0x708" in v
    assert "extended (29-bit) id 0x00000205" in v
    assert "error frame on the bus" in v
    assert "remote frame at 0x185" in v


def test_missing_frames_and_empty_trace():
    assert check_trace([], PLAN) == ["the trace is empty"]
    only_sync = [m for m in bench_trace(cycles=3) if m.arbitration_id == 0x080]
    v = check_trace(only_sync, PLAN)
    assert "no IMU (0x1F8) in the trace" in v
    assert "no TPDO2 of node 7 (0x287) in the trace" in v
    no_sync = [m for m in bench_trace(cycles=3) if m.arbitration_id != 0x080]
    assert "only 0 SYNC frame(s) in the trace, expected at least 2" in check_trace(no_sync, PLAN)


def test_frames_received_slightly_out_of_order_are_analysed_in_wire_order():
    # as seen on vcan0 in the VM: a TPDO2 stamped before the RPDO1s reaches the recorder after them
    plan = TracePlan(node_ids=NODES, sync_period_s=T, imu_id=IMU_ID, pdo_per_sync=True, extra_ids=frozenset({0x701}))
    msgs = bench_trace(cycles=6)
    late = next(i for i, m in enumerate(msgs) if m.arbitration_id == 0x287)
    msgs.insert(late + 4, msgs.pop(late))  # now after the three RPDO1s, timestamp 2 ms older
    assert check_trace(msgs, plan) == []
    # even past the next SYNC: counted in the cycle its timestamp belongs to
    msgs = bench_trace(cycles=6)
    late = next(i for i, m in enumerate(msgs) if m.arbitration_id == 0x287)
    sync2 = next(i for i, m in enumerate(msgs) if i > late and m.arbitration_id == 0x080)
    msgs.insert(sync2, msgs.pop(late))  # recorded just after the second SYNC, 19.5 ms older
    assert check_trace(msgs, replace(plan, reorder_tolerance_s=0.025)) == []
    assert any("ms before a frame recorded earlier" in v for v in check_trace(msgs, plan))


def test_time_going_backwards_beyond_the_tolerance_is_reported():
    msgs = bench_trace(cycles=4)
    msgs.append(msgs.pop(5))  # a frame of the first cycle recorded after the last: 60 ms back in time
    v = check_trace(msgs, PLAN)
    assert (
        len(v) == 1
        and v[0].startswith(f"frame #{len(msgs) - 1} (t=1000.000")
        and "ms before a frame recorded earlier (tolerance 10.000 ms)" in v[0]
    ), v
    assert (
        check_trace(
            msgs,
            TracePlan(
                node_ids=NODES, sync_period_s=T, imu_id=IMU_ID, reorder_tolerance_s=0.1, extra_ids=frozenset({0x701})
            ),
        )
        == []
    )


def test_bad_plans_are_rejected():
    with pytest.raises(ValueError):
        TracePlan(node_ids=(), sync_period_s=T)
    with pytest.raises(ValueError):
        TracePlan(node_ids=(128,), sync_period_s=T)
    with pytest.raises(ValueError):
        TracePlan(node_ids=(5,), sync_period_s=0)
    with pytest.raises(ValueError):
        TracePlan(node_ids=(5,), sync_period_s=T, reorder_tolerance_s=-1)


def _write_candump(path, msgs):
    with can.Logger(str(path)) as log:  # .log → candump format (CanutilsLogWriter)
        for m in msgs:
            m.channel = "vcan0"
            log.on_message_received(m)


def test_candump_file_roundtrip_and_cli(tmp_path, capsys):
    good, bad = tmp_path / "good.log", tmp_path / "bad.log"
    _write_candump(good, bench_trace())
    _write_candump(bad, bench_trace(rpdo_base=0x300, period=0.03))
    text = good.read_text()
    lines = text.splitlines()  # candump -l format (python-can appends the direction, R or T)
    assert lines[0].startswith("(999.500000) vcan0 000#0000") and lines[1].startswith("(1000.000000) vcan0 080#")
    assert check_trace_file(good, PLAN) == []
    assert len(check_trace_file(bad, PLAN)) > 3

    args = ["--nodes", "5,6,7", "--sync-period", "0.02", "--imu", "0x1F8", "--extra", "0x701"]
    assert trace_check.main([str(good), *args]) == 0
    assert "conform to the plan" in capsys.readouterr().out
    assert trace_check.main([str(bad), *args]) == 1
    out = capsys.readouterr().out
    assert "unexpected COB-ID 0x305" in out and "mean SYNC period 30.000 ms" in out
    assert trace_check.main([str(tmp_path / "missing.log"), *args]) == 2
