"""`crawlerbench run` end to end on the simulated plant: every setup x controller, the record's fields
checked against a hand computation from signals.csv, and the files a run leaves behind."""

from __future__ import annotations

import itertools
import json
import os

import numpy as np
import pytest
from run_helpers import assert_stopped_safely, run_sim

from crawlerbench.runtime.signals import read_signals

pytestmark = pytest.mark.timeout(180)

DRIVEN = {"1wd": (2,), "2wd": (1, 3), "3wd": (1, 2, 3)}


def hand_metrics(sig: dict, driven: tuple[int, ...]) -> dict:
    t = sig["t_s"]
    dt = np.diff(t, append=t[-1] + np.median(np.diff(t)))
    slips = np.stack([sig[f"wheel{w}_slip"] for w in driven], axis=1)
    torques = np.stack([sig[f"wheel{w}_torque_cmd_nm"] for w in driven], axis=1)
    speeds = np.stack([sig[f"wheel{w}_speed_rad_s"] for w in driven], axis=1)
    distance = sig["crawler_angle_rad"][-1] - sig["crawler_angle_rad"][0]
    energy = float(np.sum(np.abs(torques * speeds).sum(axis=1) * dt))
    return {
        "distance_rad": distance,
        "mean_abs_slip": float(np.mean(np.abs(slips))),
        "iae": float(np.sum(np.abs(sig["reference_rad_s"] - sig["crawler_rate_rad_s"]) * dt) / dt.sum()),
        "meaci": float(np.mean(np.abs(torques).sum(axis=1))),
        "meaci_nominal": float(np.mean(np.abs(torques).sum(axis=1))) / 42.0,  # Eq. 41: x the 42 Nm nominal torque
        "iae_paper": float(np.sum(np.abs(sig["reference_rad_s"] - sig["crawler_rate_rad_s"])) / dt.sum()),
        "energy_per_rad": energy / abs(distance),
    }


@pytest.mark.parametrize("setup", ["1wd", "2wd", "3wd"])
@pytest.mark.parametrize("ctrl", ["open-loop", "pid", "slip"])
def test_every_setup_and_controller_on_nom_lock_step(tmp_path, setup, ctrl):
    result, plant = run_sim(tmp_path, setup=setup, ctrl=ctrl, duration_s=3.0)
    rec = result.record
    assert rec["stop_reason"] == "completed" and result.exit_code == 0
    assert rec["setup"] == setup and rec["controller"] == ctrl and rec["scenario"] == "nom"
    assert rec["plant"] == "sim" and rec["bus"]["interface"] == "inprocess"  # lock-step: bus/inprocess.py
    assert rec["rate_hz"] == 50.0 and rec["duration_s"] == 3.0 and rec["cycles"] == 150
    sig = read_signals(result.out_dir / "signals.csv")
    assert sig["cycle"].size == 150
    hand = hand_metrics(sig, DRIVEN[setup])
    for key, value in hand.items():
        assert rec["metrics"][key] == pytest.approx(value, rel=1e-6, abs=1e-9), key
    undriven = [w for w in (1, 2, 3) if w not in DRIVEN[setup]]
    for w in undriven:
        assert np.all(sig[f"wheel{w}_torque_cmd_nm"] == 0.0)
    assert_stopped_safely(result, plant)
    # the record on disk is the record returned
    assert json.loads((result.out_dir / "record.json").read_text())["metrics"]["meaci"] == rec["metrics"]["meaci"]


def test_torque_limit_holds_on_the_wire(tmp_path):
    """An open-loop controller asking 80 Nm on a 3wd run must be held at the 3wd limit of 54 Nm (the option
    --torque-nm 80 is refused before the run: config/run_options.py)."""
    from crawlerbench.control.open_loop import OpenLoop

    result, plant = run_sim(tmp_path, setup="3wd", ctrl="open-loop", duration_s=1.0,
                            wrapper=lambda c: OpenLoop(80.0, c.limiter))
    applied = [t for r in plant.sync_log for t in r.torque_nm.values()]
    assert max(applied) <= 54.0 + 1e-9
    assert max(applied) > 53.9
    sig = read_signals(result.out_dir / "signals.csv")
    assert np.all(sig["wheel1_torque_cmd_nm"] <= 54.0)


def test_a_reduced_torque_limit_holds_on_the_wire_and_is_recorded(tmp_path):
    """--torque-limit-nm 20 (a first trial on a new robot): the open-loop 54 Nm is held at 20 Nm by what
    the simulated drives applied, and the record says which limit the run had and why."""
    result, plant = run_sim(tmp_path, setup="3wd", ctrl="open-loop", duration_s=1.0, torque_limit_nm=20.0)
    applied = [abs(t) for r in plant.sync_log for t in r.torque_nm.values()]
    assert 19.9 < max(applied) <= 20.0 + 1e-9
    limit = result.record["torque_limit_nm"]
    assert limit["value"] == 20.0 and "--torque-limit-nm 20" in limit["source"] and "54 Nm" in limit["source"]
    assert_stopped_safely(result, plant)


@pytest.mark.parametrize("value", [60.0, 0.0, -5.0, float("nan"), float("inf")])
def test_the_torque_limit_option_only_ever_lowers_the_profiles(tmp_path, value):
    from crawlerbench.config import ConfigError

    with pytest.raises(ConfigError) as exc:
        run_sim(tmp_path, setup="3wd", ctrl="open-loop", duration_s=1.0, torque_limit_nm=value)
    assert exc.value.problems[0].startswith("--torque-limit-nm: expected a wheel torque in (0, 54] Nm")
    assert not (tmp_path / "run").exists()  # refused before anything was opened or written


def test_short_real_time_run_and_its_timing(tmp_path):
    result, plant = run_sim(tmp_path, setup="3wd", ctrl="pid", duration_s=2.0, fast=False)
    rec = result.record
    assert rec["stop_reason"] == "completed" and rec["cycles"] == 100, rec.get("stop_detail")
    loop = rec["loop"]
    for key in ("lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms", "overruns", "scheduler"):
        assert key in loop
    assert loop["lateness_p50_ms"] <= loop["lateness_p99_ms"] <= loop["lateness_max_ms"]
    sig = read_signals(result.out_dir / "signals.csv")
    assert loop["lateness_max_ms"] == pytest.approx(sig["lateness_ms"].max(), abs=1e-3)
    # real time: the SYNCs on the wire are paced by the clock at the 20 ms period, never ahead of it
    # (lateness delays a cycle, it cannot bring one forward); no upper bound, a loaded machine runs late
    import can

    syncs = [m.timestamp for m in can.LogReader(result.out_dir / "trace.log") if m.arbitration_id == 0x080]
    assert len(syncs) >= 100
    gaps = np.diff(syncs[:100])
    assert syncs[99] - syncs[0] >= 99 * 0.020 - 0.005
    assert float(np.median(gaps)) == pytest.approx(0.020, rel=0.25)
    assert loop["wall_s"] >= 2.0 - 0.005
    assert_stopped_safely(result, plant)


def test_run_leaves_record_signals_trace_and_plots(tmp_path):
    import can

    from crawlerbench.trial.runner import RunOptions, run_trial

    opts = RunOptions(setup="3wd", ctrl="slip", scenario="nom", plant="sim", fast=True, duration_s=1.0,
                      out=tmp_path / "r", no_input=True, realtime=False, say=lambda _s: None)
    result = run_trial(opts)
    files = {p.name for p in result.out_dir.iterdir()}
    assert {"record.json", "signals.csv", "trace.log", "velocity.png", "slip.png", "torque.png"} <= files
    frames = list(can.LogReader(result.out_dir / "trace.log"))
    ids = [m.arbitration_id for m in frames]
    assert ids.count(0x080) >= 50  # one SYNC per cycle
    for node in (5, 6, 7):
        assert 0x200 + node in ids and 0x180 + node in ids and 0x280 + node in ids
    # wire order, also on the in-process bus that answers inside send(): each SYNC before the TPDOs it
    # triggers, the RPDOs of a cycle before its SYNC, and the timestamps never step back
    first_sync = ids.index(0x080)
    assert all(ids.index(0x180 + n) > first_sync and ids.index(0x200 + n) < first_sync for n in (5, 6, 7))
    syncs = [i for i, cid in enumerate(ids) if cid == 0x080]
    for a, b in itertools.pairwise(syncs):
        assert sorted(c for c in ids[a:b] if c in (0x185, 0x186, 0x187)) == [0x185, 0x186, 0x187], ids[a:b]
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps)
    rec = result.record
    for key in ("software", "profile", "scenario_file", "verdict", "stop_reason", "loop", "metrics"):
        assert key in rec
    assert len(rec["profile"]["sha256"]) == 64


def test_lock_step_on_the_in_process_bus_equals_lock_step_on_the_virtual_bus(tmp_path):
    """Handing frames over in the sender's thread changes who runs them, not what is on the wire: the same
    seeded trial gives the same signals, frame for frame, as on python-can's threaded virtual bus."""
    from crawlerbench.bus import BusSettings

    fast, _ = run_sim(tmp_path / "inprocess", ctrl="slip", duration_s=2.0)
    ch = f"cb-equal-{os.getpid()}"
    slow, _ = run_sim(tmp_path / "virtual", ctrl="slip", duration_s=2.0,
                      bus=BusSettings(interface="virtual", channel=ch, bitrate=1_000_000))
    assert fast.record["bus"]["interface"] == "inprocess" and slow.record["bus"]["interface"] == "virtual"
    a, b = read_signals(fast.out_dir / "signals.csv"), read_signals(slow.out_dir / "signals.csv")
    for col in a:
        if col != "lateness_ms":
            assert np.array_equal(a[col], b[col]), col
    assert fast.record["metrics"] == slow.record["metrics"]
