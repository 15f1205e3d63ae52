"""The master against the simulated plant (crawlerbench.sim) on one virtual channel: the contract."""

from __future__ import annotations

import time

import can
import pytest
from devices_peer import unique_channel

from crawlerbench.bus import BusSettings
from crawlerbench.config import load_profile, load_scenario
from crawlerbench.devices.bench import Bench

plant_mod = pytest.importorskip("crawlerbench.sim.plant")


@pytest.mark.timeout(30)
def test_bench_brings_up_streams_and_stops_the_simulated_drives() -> None:
    prof = load_profile().doc
    channel = unique_channel("cb-dev-sim")
    bus = can.Bus(interface="virtual", channel=channel)
    plant = plant_mod.SimulatedPlant(prof, "2wd", load_scenario("nom").doc, bus)
    plant.start()
    try:
        with Bench.open(BusSettings("virtual", channel, None), prof, "2wd") as bench:
            bench.bring_up()
            m = None
            for _ in range(15):
                m = bench.cycle([84.0, 84.0, 84.0])
                time.sleep(bench.period_s)
            assert m is not None and m.ok, m.faults
            # 84 Nm is 1999.7 ‰, sent as 1999 so the limit is never exceeded; drivetrain 2 undriven
            assert list(m.command_permille) == [1999, 0, 1999]
            assert m.torque_nm[0] == pytest.approx(84.0, abs=0.1) and m.torque_nm[1] == 0.0
            assert not m.imu_stale
            report = bench.safe_stop()
            assert report.all_confirmed, report
    finally:
        plant.stop()
