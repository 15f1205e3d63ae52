"""Every way a run ends leaves the drives at zero torque and disabled (issue 6, "safe stop on every path").

Faults come from the simulated plant's fault injection; the assertions read the simulated drives'
own state, not what the master believes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from run_helpers import assert_stopped_safely, run_sim

from crawlerbench.config.scenario import Fault

pytestmark = pytest.mark.timeout(120)


def test_normal_end(tmp_path):
    result, plant = run_sim(tmp_path, duration_s=1.0)
    assert result.record["stop_reason"] == "completed" and result.exit_code == 0
    rows = {r.sync_index: r for r in plant.sync_log}
    k = result.record["sync_at_stop"]
    assert all(t == pytest.approx(54.0, abs=0.05) for t in rows[k].torque_nm.values())  # streaming until the end
    assert_stopped_safely(result, plant)
    assert result.record["safe_stop"]["problems"] == []
    assert all(result.record["safe_stop"]["confirmed"].values())


@pytest.mark.parametrize(
    ("fault", "expect", "silent", "faulted"),
    [
        (Fault(kind="drop-node", at=0.4, node=6), "node 6", (6,), ()),
        (Fault(kind="emcy", at=0.4, node=5, code=0x4310), "0x4310", (), ()),
        (Fault(kind="drive-fault", at=0.4, node=7), "node 7", (), (7,)),
        (Fault(kind="imu-silence", at=0.4), "IMU", (), ()),
        (Fault(kind="drop-frames", at=0.4, node=5, share=1.0), "node 5", (5,), ()),
        (Fault(kind="bus-off", at=0.4, until=0.9), "", (5, 6, 7), ()),
    ],
    ids=["lost-node", "emcy", "drive-fault", "stale-imu", "stale-tpdo", "bus-off"],
)
def test_faults_stop_the_run_safely(tmp_path, fault, expect, silent, faulted):
    result, plant = run_sim(tmp_path, faults=(fault,), duration_s=2.0)
    rec = result.record
    assert rec["stop_reason"] == "fault", rec.get("stop_detail")
    assert expect in rec["stop_detail"]
    assert rec["verdict"] == "aborted" and result.exit_code == 1
    assert rec["cycles"] < 100  # stopped early, not at the scenario's end
    assert_stopped_safely(result, plant, silent_nodes=silent, faulted_nodes=faulted)


def test_stale_tpdo_is_named_as_such(tmp_path):
    # real time: 5 missed cycles (100 ms) come before the 300 ms heartbeat timeout
    result, _plant = run_sim(tmp_path, fast=False, duration_s=1.5,
                             faults=(Fault(kind="drop-frames", at=0.4, node=5, share=1.0),))
    assert "no TPDO1" in result.record["stop_detail"]


class Wrap:
    """A controller wrapper that misbehaves from t_at on (the loop must not trust any layer)."""

    def __init__(self, inner, mode: str, t_at: float = 0.4):
        self.inner, self.mode, self.t_at = inner, mode, t_at
        self.name = inner.name

    def reset(self, batch: int = 1) -> None:
        self.inner.reset(batch)

    def update(self, m, dt_s):
        if m.t_s >= self.t_at:
            if self.mode == "raise":
                raise RuntimeError("controller blew up")
            if self.mode == "nan":
                m.crawler_rate_rad_s[:] = math.nan  # a corrupted sensor value reaching a PID
            if self.mode == "slow":
                import time

                time.sleep(0.05)  # 2.5 periods at 50 Hz: every cycle overruns
        return self.inner.update(m, dt_s)


def test_exception_in_a_layer(tmp_path):
    result, plant = run_sim(tmp_path, wrapper=lambda c: Wrap(c, "raise"))
    rec = result.record
    assert rec["stop_reason"] == "exception" and "controller blew up" in rec["stop_detail"]
    assert (result.out_dir / "error.log").read_text().count("RuntimeError") >= 1
    assert result.exit_code == 1
    assert_stopped_safely(result, plant)


def test_limiter_fault_on_non_finite_torque(tmp_path):
    result, plant = run_sim(tmp_path, ctrl="pid", wrapper=lambda c: Wrap(c, "nan"))
    rec = result.record
    assert rec["stop_reason"] == "limiter_fault"
    assert_stopped_safely(result, plant)


def test_limiter_replaces_nan_before_it_reaches_the_wire(tmp_path):
    """Even one NaN cycle never reaches a drive: the plant never applied a non-finite torque."""
    _result, plant = run_sim(tmp_path, ctrl="pid", wrapper=lambda c: Wrap(c, "nan"))
    assert all(np.isfinite(t) for r in plant.sync_log for t in r.torque_nm.values())


def test_too_many_overruns(tmp_path):
    result, plant = run_sim(tmp_path, fast=False, duration_s=3.0, wrapper=lambda c: Wrap(c, "slow", 0.5))
    rec = result.record
    assert rec["stop_reason"] == "overruns"
    assert rec["loop"]["overruns"] >= 5
    assert_stopped_safely(result, plant)


def test_stop_request_from_a_signal_handler(tmp_path):
    """What the first Ctrl-C and SIGTERM do: a stop request the loop honours at the next cycle."""
    from crawlerbench.runtime import loop as loop_mod

    captured = {}

    class StopAfter:
        def __init__(self, inner):
            self.inner, self.name = inner, inner.name

        def reset(self, batch=1):
            self.inner.reset(batch)

        def update(self, m, dt_s):
            if m.t_s >= 0.3 and "req" not in captured:
                captured["req"] = True
                import os
                import signal

                os.kill(os.getpid(), signal.SIGTERM)  # delivered to the main thread's handler
            return self.inner.update(m, dt_s)

    result, plant = run_sim(tmp_path, wrapper=StopAfter)
    assert result.record["stop_reason"] == loop_mod.TERMINATED
    assert result.exit_code == 130
    assert_stopped_safely(result, plant)


def test_second_ctrl_c_during_the_stop_disables_at_once(tmp_path, monkeypatch):
    from crawlerbench.devices.bench import Bench

    calls = []
    real_emergency = Bench.emergency_stop

    def interrupted_safe_stop(self, timeout_s=1.0):
        calls.append("safe_stop")
        raise KeyboardInterrupt  # the second Ctrl-C arrives while stopping

    def spy_emergency(self):
        calls.append("emergency")
        real_emergency(self)

    monkeypatch.setattr(Bench, "safe_stop", interrupted_safe_stop)
    monkeypatch.setattr(Bench, "emergency_stop", spy_emergency)
    result, plant = run_sim(tmp_path, duration_s=0.5)
    assert calls[:2] == ["safe_stop", "emergency"]
    import time

    time.sleep(0.1)
    for drive in plant.drives.values():
        assert drive.applied_torque_nm == 0.0
    assert "emergency" in " ".join(result.record["stop_path"])


class CorruptHeartbeat:
    """A controller wrapper that, once, makes the plant send node 6's heartbeat with a byte flipped (in the
    last cycle, so that it is the last heartbeat the master has seen when the safe stop begins)."""

    def __init__(self, inner, plants: list, t_at: float = 0.98):
        self.inner, self.plants, self.t_at, self.sent = inner, plants, t_at, False
        self.name = inner.name

    def reset(self, batch: int = 1) -> None:
        self.inner.reset(batch)

    def update(self, m, dt_s):
        if m.t_s >= self.t_at and not self.sent:
            self.sent = True
            self.plants[0].network.send_message(0x706, bytes([0x05 ^ 0x36]))  # NMT state 0x33: no such state
        return self.inner.update(m, dt_s)


def test_a_corrupted_frame_never_cuts_the_safe_stop(tmp_path):
    """Seen: one corrupted heartbeat made canopen raise KeyError in the safe stop; the stop ended after
    the first drive, with a traceback and no record.json."""
    plants: list = []
    result, plant = run_sim(tmp_path, duration_s=1.0, on_plant=plants.append,
                            wrapper=lambda c: CorruptHeartbeat(c, plants))
    rec = result.record
    assert rec["stop_reason"] == "completed" and result.exit_code == 0
    assert rec["safe_stop"]["errors"] == {} and all(rec["safe_stop"]["confirmed"].values())
    assert rec["malformed_frames"] == {}  # a flipped byte keeps the length: nothing to count, nothing parsed blindly
    assert_stopped_safely(result, plant)


@pytest.mark.parametrize("seed", [0, 3])
def test_corrupt_frames_fault_ends_in_a_record_and_stopped_drives(tmp_path, seed):
    result, plant = run_sim(tmp_path, duration_s=2.0, seed=seed,
                            faults=(Fault(kind="corrupt-frames", at=0.3, share=0.2),))
    rec = result.record
    assert rec["stop_reason"] == "fault" and rec["verdict"] == "aborted" and result.exit_code == 1
    assert "errors" in rec["safe_stop"]
    assert_stopped_safely(result, plant)


def test_lock_step_imu_staleness_is_told_in_cycles_and_loop_time(tmp_path):
    """Seen: in lock-step the staleness was printed in wall seconds (a fast plant's wall time is not its time)."""
    import re

    result, _plant = run_sim(tmp_path, duration_s=2.0, faults=(Fault(kind="imu-silence", at=0.4),))
    found = re.search(r"IMU: no sample for (\d+) cycles \(([\d.]+) s of loop time", result.record["stop_detail"])
    assert found, result.record["stop_detail"]
    assert float(found.group(2)) == pytest.approx(int(found.group(1)) / 50.0, abs=1e-3)
