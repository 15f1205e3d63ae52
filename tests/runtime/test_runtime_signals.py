"""signals.csv: the ring + writer keeps every row, flushes while running, and reads back exactly."""

from __future__ import annotations

import time

import numpy as np

from crawlerbench.runtime.signals import COL, SIGNAL_COLUMNS, SignalRecorder, read_signals, wheel_col
from crawlerbench.trial.plots import moving_average


def fill(rec: SignalRecorder, k: int) -> None:
    row = rec.row()
    row[:] = 0.0
    row[COL["cycle"]] = k
    row[COL["t_s"]] = k * 0.02
    row[wheel_col(2, "torque_cmd_nm")] = 0.5 * k
    rec.commit()


def test_rows_written_in_order_and_read_back(tmp_path):
    path = tmp_path / "signals.csv"
    rec = SignalRecorder(path, capacity=64, flush_s=0.01)
    for k in range(500):
        fill(rec, k)
        if k % 50 == 0:
            time.sleep(0.02)  # let the writer drain; a ring of 64 must not lose rows
    assert rec.close() == 0
    sig = read_signals(path)
    assert list(sig) == list(SIGNAL_COLUMNS)
    np.testing.assert_array_equal(sig["cycle"], np.arange(500))
    np.testing.assert_allclose(sig["wheel2_torque_cmd_nm"], 0.5 * np.arange(500))


def test_file_is_flushed_while_the_run_is_still_going(tmp_path):
    path = tmp_path / "signals.csv"
    rec = SignalRecorder(path, capacity=256, flush_s=0.05)
    for k in range(10):
        fill(rec, k)
    time.sleep(0.3)
    lines = path.read_text().splitlines()
    assert len(lines) == 11  # header + 10 rows on disk before close()
    rec.close()


def test_moving_average_matches_hand_computation():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(moving_average(x, 2), [1.0, 1.5, 2.5, 3.5])
