"""Direction and `crawlerbench jog` against a simulated robot whose drivetrains are mounted otherwise.

The plant is built from a "robot" profile (drivetrain 2 mirrored, drive 7 with its polarity inverted in
0x3000:04) while the master starts from the built-in profile, as on a first day with a real robot.
"""

from __future__ import annotations

import json
import signal
import threading
import time
import uuid

import can
import numpy as np
import pytest
import yaml
from plant_signals import signal_when

from crawlerbench.bus import BusSettings
from crawlerbench.config import load_profile, load_scenario
from crawlerbench.config.loader import builtin_dir
from crawlerbench.config.profile import Profile
from crawlerbench.devices.bench import Bench
from crawlerbench.devices.epos4 import DriveMismatchError
from crawlerbench.devices.units import DriveScaling
from crawlerbench.sim.plant import SimulatedPlant


def robot_profile(base: Profile, mirrored: int = 2, inverted: int = 3) -> Profile:
    """The robot as a correct profile describes it: drivetrain ``mirrored`` has direction -1, drivetrain
    ``inverted`` has its drive's polarity set (and, with it, direction +1)."""
    trains = []
    for d in base.drivetrains:
        update = {}
        if d.drivetrain == mirrored:
            update["direction"] = d.direction.model_copy(update={"value": -1})
        if d.drivetrain == inverted:
            update["polarity"] = d.polarity.model_copy(update={"value": 1})
        trains.append(d.model_copy(update=update))
    return base.model_copy(update={"drivetrains": trains})


def _plant(robot: Profile, channel: str, record: bool = False) -> SimulatedPlant:
    plant = SimulatedPlant(robot, "3wd", load_scenario("nom").doc, can.Bus(interface="virtual", channel=channel),
                           record=record)
    plant.start()
    deadline = time.monotonic() + 10
    while plant.t_s == 0.0 and time.monotonic() < deadline:  # the physics is running
        time.sleep(0.01)
    return plant


def test_direction_flips_every_converted_quantity() -> None:
    plus = DriveScaling(gear_ratio=494.2, rated_torque_unm=85000, increments_per_rev=4096, limit_nm=54.0)
    minus = DriveScaling(gear_ratio=494.2, rated_torque_unm=85000, increments_per_rev=4096, limit_nm=54.0,
                         direction=-1)
    assert minus.torque_nm_to_permille(30.0) == -plus.torque_nm_to_permille(30.0) != 0
    assert minus.torque_nm_to_permille(1e9) == -plus.torque_nm_to_permille(1e9)  # the limit holds both ways
    assert minus.permille_to_torque_nm(500) == -plus.permille_to_torque_nm(500)
    assert minus.rpm_to_wheel_rad_s(1000) == -plus.rpm_to_wheel_rad_s(1000)
    assert minus.increments_to_wheel_rad(12345) == -plus.increments_to_wheel_rad(12345)
    with pytest.raises(ValueError, match="direction"):
        DriveScaling(gear_ratio=1, rated_torque_unm=1, increments_per_rev=1, limit_nm=1, direction=0)


@pytest.mark.timeout(60)
def test_bench_refuses_a_drive_whose_polarity_differs_from_the_profile(profile) -> None:
    channel = f"cb-pol-{uuid.uuid4().hex[:8]}"
    plant = _plant(robot_profile(profile), channel)
    try:
        with Bench.open(BusSettings("virtual", channel, None), profile, "3wd") as bench, \
                pytest.raises(DriveMismatchError) as info:
            bench.bring_up()
        text = str(info.value)
        assert "node 7: 0x3000:04 polarity (bit 0): expected 0" in text and "found 1" in text
        assert "node 5" not in text and "node 6" not in text
        assert all(d.status().state.name == "SWITCH_ON_DISABLED" for d in plant.drives.values())  # none enabled
    finally:
        plant.stop()


@pytest.mark.timeout(60)
def test_a_correct_profile_drives_a_mirrored_wheel_the_crawlers_way(profile) -> None:
    """With direction -1 the master sends negative ‰ for positive wheel torque and reads the wheel back
    positive: above the unit conversion a mirrored drivetrain looks like the others."""
    channel = f"cb-dir-{uuid.uuid4().hex[:8]}"
    robot = robot_profile(profile)
    plant = _plant(robot, channel)
    try:
        with Bench.open(BusSettings("virtual", channel, None), robot, "3wd") as bench:
            bench.bring_up()
            for _ in range(25):
                m = bench._paced_cycle([54.0, 54.0, 54.0])
            assert m.ok, m.faults
            assert m.command_permille[1] < 0 < m.command_permille[0]
            assert np.all(m.wheel_speed_rad_s > 0.05), m.wheel_speed_rad_s  # every wheel the crawler's way
            assert np.all(m.torque_nm > 50.0), m.torque_nm
            assert all(d.applied_torque_nm > 50.0 for d in plant.drives.values())  # physically too
    finally:
        plant.stop()


@pytest.mark.timeout(240)
def test_jog_finds_the_mirrored_drivetrain_and_writes_a_profile_that_agrees(profile, cli, tmp_path) -> None:
    channel = f"cb-jog-{uuid.uuid4().hex[:8]}"
    plant = _plant(robot_profile(profile), channel)
    out = tmp_path / "jogged.yaml"
    bus = ["-i", "virtual", "-c", channel]
    try:
        code, _, stderr = cli("jog", *bus, "--no-input")
        assert code == 2 and "pass --yes" in stderr
        code, stdout, stderr = cli("jog", *bus, "--yes", "--json", "--out", str(out))
        assert code == 1, stderr
        doc = json.loads(stdout)
        by_train = {r["drivetrain"]: r for r in doc["results"]}
        assert doc["torque_nm"] == pytest.approx(0.1 * profile.setup("3wd").torque_limit_nm.value)
        assert [by_train[k]["measured_direction"] for k in (1, 2, 3)] == [1, -1, 1]
        assert [by_train[k]["agrees"] for k in (1, 2, 3)] == [True, False, True]
        assert by_train[3]["polarity"] == 1 and "node 7: 0x3000:04 polarity is 1 on the drive" in stderr
        assert "drivetrain 2 (node 6): DISAGREES" in stderr
        for r in doc["results"]:  # each pulse ended in the safe stop, ramp included
            assert all(r["safe_stop"]["confirmed"].values()) and not r["safe_stop"]["problems"], r
        for d in plant.drives.values():
            assert d.status().state.name == "SWITCH_ON_DISABLED" and d.applied_torque_nm == 0.0
        written = yaml.safe_load(out.read_text())
        trains = {t["drivetrain"]: t for t in written["drivetrains"]}
        assert trains[2]["direction"]["value"] == -1 and trains[2]["direction"]["source"].startswith("measured:")
        assert trains[3]["polarity"]["value"] == 1
        # the round trip keeps what the user wrote: the built-in profile's comments and hex literals
        text, origin = out.read_text(), (builtin_dir("profiles") / "lab-crawler.yaml").read_text()
        assert "device_type: {value: 0x00020192" in text
        comments = [[x for x in t.splitlines() if x.startswith("#")] for t in (origin, text)]
        assert comments[0] and comments[0] == comments[1]
        code, _, stderr = cli("jog", *bus, "--yes", "--out", str(out))
        assert code == 2 and "file exists" in stderr  # never silently replaced
        code, stdout, stderr = cli("jog", *bus, "--yes", "--profile", str(out))
        assert code == 0, stdout + stderr
        assert "all jogged drivetrains agree with the profile" in stdout
        # the written profile also enables: the bench's polarity check passes now
        with Bench.open(BusSettings("virtual", channel, None), load_profile(out).doc, "3wd") as bench:
            bench.bring_up()
    finally:
        plant.stop()


def test_jog_refuses_bad_options_and_a_silent_bus(cli) -> None:
    assert cli("jog", "--fraction", "1.5", "--yes")[0] == 2
    assert cli("jog", "--pulse-s", "0", "--yes")[0] == 2
    assert cli("jog", "--setup", "2wd", "--drivetrain", "2", "--yes")[0] == 2  # undriven in 2wd
    code, stdout, stderr = cli("jog", "-i", "virtual", "-c", f"nobody-{uuid.uuid4().hex[:8]}", "--yes")
    assert code == 3 and "missing: node 5" in stdout + stderr


@pytest.mark.timeout(120)
@pytest.mark.parametrize("signals", [
    [(signal.SIGTERM, "torque")],
    [(signal.SIGHUP, "torque")],
    [(signal.SIGINT, "torque"), (signal.SIGINT, "stopping")],
], ids=["TERM", "HUP", "INT-twice"])
def test_asignal_when_a_pulse_stops_the_drive_and_no_other_drive_moves(profile, cli, signals) -> None:
    """As in run: any of INT/TERM/HUP/QUIT during a pulse ends it in the safe stop (a second one during
    the stop disables at once), the command exits 130, and the next drivetrains are never jogged."""
    channel = f"cb-jogsig-{uuid.uuid4().hex[:8]}"
    plant = _plant(robot_profile(profile), channel, record=True)
    seen: list[str] = []
    sender = threading.Thread(target=signal_when, args=(plant, signals, seen), daemon=True)
    try:
        sender.start()
        code, stdout, stderr = cli("jog", "-i", "virtual", "-c", channel, "--yes", "--pulse-s", "3")
        sender.join(10)
        assert seen == [f"{s.name} at {w}" for s, w in signals], seen
        assert code == 130, stdout + stderr
        time.sleep(0.2)
        for node, d in plant.drives.items():
            status = d.status()
            assert status.state.name == "SWITCH_ON_DISABLED" and status.applied_torque_nm == 0.0, (node, status)
        assert any(r.torque_nm[5] for r in plant.sync_log)  # the log saw the pulse ...
        never = [r for r in plant.sync_log if r.torque_nm[6] or r.torque_nm[7]]
        assert not never, "a drivetrain after the interrupted one was jogged"  # ... and nothing after it
    finally:
        plant.stop()
