"""The stop waits for each drive's own quick-stop ramp (0x605A = 6) before disable voltage (issue 13).

Against the simulated plant with the crawler model: the simulated drive brakes on 0x6085 and records the motor speed
at every ramp a controlword ended (``ramps_cut``), so these tests see from the drive's side whether the
master waited for standstill.
"""

from __future__ import annotations

import time

import can
import pytest
from devices_peer import unique_channel, wait_until

from crawlerbench.bus import BusSettings
from crawlerbench.config import load_scenario
from crawlerbench.devices.bench import Bench, StopReport
from crawlerbench.protocol import objects as eo
from crawlerbench.sim.cia402 import Cia402, State
from crawlerbench.sim.epos4_od import DEFAULT_DECELERATION_RPM_S
from crawlerbench.sim.plant import SimulatedPlant


def _moving_bench(profile, channel: str, cycles: int = 40) -> tuple[SimulatedPlant, Bench]:
    bus = can.Bus(interface="virtual", channel=channel)
    plant = SimulatedPlant(profile, "3wd", load_scenario("nom").doc, bus).start()
    bench = Bench.open(BusSettings("virtual", channel, None), profile, "3wd")
    bench.bring_up()
    for _ in range(cycles):
        m = bench._paced_cycle([54.0, 54.0, 54.0])
    assert m.ok, m.faults
    assert all(abs(d.sample().velocity_rpm) > 2000 for d in bench.drives)  # the wheels really turn
    return plant, bench


@pytest.mark.timeout(60)
def test_safe_stop_waits_for_each_drives_ramp_and_records_its_time(profile) -> None:
    plant, bench = _moving_bench(profile, unique_channel("cb-ramp"))
    try:
        speeds = {d.node_id: abs(d.sample().velocity_rpm) for d in bench.drives}
        report = bench.safe_stop()
        assert report.all_confirmed and not report.problems, report
        decel = float(DEFAULT_DECELERATION_RPM_S)  # the simulated drive's 0x6085 default, rpm/s
        for node, ramp_s in report.ramp_s.items():
            # the drive needs about speed / deceleration to stop; the master waited at least that long
            assert ramp_s is not None and ramp_s >= 0.8 * speeds[node] / decel, (node, ramp_s, speeds[node])
        standstill = profile.can.standstill_rpm.value
        for drive in plant.drives.values():
            # disable voltage reached the drive only once its motor had (nearly) stopped
            assert all(abs(rpm) <= 2 * standstill for rpm in drive.ramps_cut), drive.ramps_cut
            assert drive.cia.state == State.SWITCH_ON_DISABLED
    finally:
        bench.close()
        plant.stop()


@pytest.mark.timeout(60)
def test_emergency_stop_does_not_wait_for_the_ramp(profile) -> None:
    """The second Ctrl-C arrives while the drives brake: disable voltage goes out at once."""
    plant, bench = _moving_bench(profile, unique_channel("cb-ramp-e"))
    try:
        now = time.monotonic()
        for drive in bench.drives:
            drive.begin_stop(now)
        bench._cycle_until_reached(now + 0.1, StopReport(), lambda d, t: False)  # 0.1 s into the ramp
        assert all(d.cia.ramping for d in plant.drives.values())
        bench.emergency_stop()
        assert wait_until(lambda: all(d.cia.state == State.SWITCH_ON_DISABLED for d in plant.drives.values()),
                          timeout_s=5.0)
        # cut at speed: the drives were still braking hard
        assert all(len(d.ramps_cut) == 1 and abs(d.ramps_cut[0]) > 500 for d in plant.drives.values())
        assert all(d.applied_torque_nm == 0.0 for d in plant.drives.values())
    finally:
        bench.close()
        plant.stop()


@pytest.mark.timeout(60)
def test_a_ramp_that_does_not_end_is_cut_at_the_profile_timeout(profile) -> None:
    short = profile.model_copy(update={"can": profile.can.model_copy(update={
        "quick_stop_timeout_s": profile.can.quick_stop_timeout_s.model_copy(update={"value": 0.2})})})
    plant, bench = _moving_bench(short, unique_channel("cb-ramp-t"))
    try:
        for drive in plant.drives.values():
            drive.node.data_store.setdefault(eo.QUICK_STOP_DECELERATION, {})[0] = (100).to_bytes(4, "little")
        report = bench.safe_stop()
        assert all(v is None for v in report.ramp_s.values()), report
        assert any("quick-stop ramp not seen to end within 0.2 s" in p for p in report.problems)
        assert report.all_confirmed  # disable voltage still went out and was confirmed
        assert all(len(d.ramps_cut) == 1 for d in plant.drives.values())
    finally:
        bench.close()
        plant.stop()


def test_simulated_quick_stop_options_ramp_then_stay_or_drop() -> None:
    for option, after in ((6, State.QUICK_STOP_ACTIVE), (5, State.QUICK_STOP_ACTIVE), (2, State.SWITCH_ON_DISABLED)):
        cia = Cia402()
        cia.power_on()
        cia.quick_stop_option = option
        for cw in (0x06, 0x07, 0x0F):
            cia.controlword(cw)
        cia.controlword(0x02)
        assert cia.state == State.QUICK_STOP_ACTIVE and cia.ramping and cia.torque_gate == 0.0
        assert not cia.statusword(10) & (1 << 10)  # target not reached while braking
        cia.controlword(0x0F)
        assert cia.state == State.QUICK_STOP_ACTIVE  # no re-enable during the ramp
        cia.end_ramp()
        assert cia.state == after and not cia.ramping
    cia = Cia402()
    cia.power_on()
    cia.quick_stop_option = 0
    for cw in (0x06, 0x07, 0x0F, 0x02):
        cia.controlword(cw)
    assert cia.state == State.SWITCH_ON_DISABLED and not cia.ramping  # 0: no ramp at all
