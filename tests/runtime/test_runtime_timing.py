"""Deadline grid, overrun skipping and lateness statistics."""

from __future__ import annotations

import numpy as np

from crawlerbench.runtime.timing import DeadlineClock, LatenessStats


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_deadlines_are_absolute_and_do_not_drift():
    clk = FakeClock()
    dc = DeadlineClock(0.02, spin_s=0.0, clock=clk)
    dc.start()
    for _ in range(3):
        dc.advance()
    assert dc.deadline() == 100.0 + 3 * 0.02
    # a late cycle does not shift the grid: the next deadline stays on t0 + k*T
    clk.t = 100.0 + 3 * 0.02 + 0.005
    assert abs(dc.wait() - 0.005) < 1e-12
    dc.advance()
    assert abs(dc.deadline() - (100.0 + 4 * 0.02)) < 1e-12


def test_overrun_skips_to_the_next_future_slot():
    clk = FakeClock()
    dc = DeadlineClock(0.01, spin_s=0.0, clock=clk)
    dc.start()
    clk.t = 100.0 + 0.035  # slots 1, 2, 3 already passed
    skipped = dc.advance(skip_to_now=True)
    assert skipped == 3 and dc.k == 4
    assert dc.deadline() > clk.t


def test_real_wait_meets_the_deadline():
    dc = DeadlineClock(0.005)
    dc.start()
    late = []
    for _ in range(20):
        dc.advance()
        late.append(dc.wait())
    assert min(late) >= 0.0


def test_lateness_summary_matches_hand_computation():
    st = LatenessStats(100)
    values = [0.001, 0.002, 0.003, 0.010]
    for v in values:
        st.add(v, overrun=v > 0.005)
    s = st.summary()
    assert s["lateness_max_ms"] == 10.0
    assert s["lateness_p50_ms"] == round(float(np.percentile(np.array(values) * 1e3, 50)), 4)
    assert s["overruns"] == 1 and s["cycles_timed"] == 4


def test_consecutive_overruns_are_counted_and_reset():
    st = LatenessStats(10)
    assert [st.add(0.1, True) for _ in range(3)] == [1, 2, 3]
    assert st.add(0.0, False) == 0
    assert st.summary()["max_consecutive_overruns"] == 3
